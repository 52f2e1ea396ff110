//! Time-step rules (spec §1.4).

use crate::contact::Material;

/// Undamped critical step of the linear spring–mass oscillator, 2/ω with
/// ω = √(kn/m*). Velocity Verlet is stable below it for one contact.
pub fn linear_critical_dt(kn: f64, mstar: f64) -> f64 {
    2.0 * (mstar / kn).sqrt()
}

/// Damped stability limit (2/ω)(√(1+ζ²) − ζ) of the linear spring–dashpot.
pub fn linear_stability_limit(kn: f64, mstar: f64, zeta: f64) -> f64 {
    linear_critical_dt(kn, mstar) * ((1.0 + zeta * zeta).sqrt() - zeta)
}

/// Rayleigh time π r √(ρ/G)/(0.1631 ν + 0.8766) (LIGGGHTS `check/timestep/gran`).
pub fn rayleigh_time(radius: f64, m: &Material) -> f64 {
    let g = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio));
    std::f64::consts::PI * radius * (m.density / g).sqrt() / (0.1631 * m.poisson_ratio + 0.8766)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kiln_paper_step_of_spec() {
        // spec A.2: m̄ = 1.636e-4 kg, m_min = 0.604 m̄, kn = 1.28e4 → Δt_crit = 1.24e-4 s
        let mmin = 0.604 * 1.636e-4;
        let dt = linear_critical_dt(1.28e4, mmin / 2.0);
        assert!((dt / 1.24e-4 - 1.0).abs() < 0.01, "{dt}");
    }

    #[test]
    fn rayleigh_of_spec_stirrer() {
        // spec B.2: d = 12 mm, Y = 5e8, ν = 0.2, ρ = 3600 → Δt_R = 8.62e-5 s
        let m = Material {
            density: 3600.0,
            youngs_modulus: 5e8,
            poisson_ratio: 0.2,
        };
        let t = rayleigh_time(0.006, &m);
        assert!((t / 8.62e-5 - 1.0).abs() < 0.005, "{t}");
    }
}
