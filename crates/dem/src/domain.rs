//! The space the particles live in: open, or a periodic cell that deforms
//! homogeneously, with its stress controller and energy ledger.
//!
//! **Periodic cell (decision).** The cell is the box `[0, L₁) × [0, L₂) (× [0, L₃))`
//! with its lower corner at the origin, periodic along every axis; its shape is
//! orthorhombic (a diagonal cell matrix diag(L)), which is what biaxial and
//! triaxial tests need. A sheared cell (full cell matrix, Lees–Edwards) would
//! add off-diagonal terms to [`PeriodicCell`] and to the image rule; nothing
//! else in the engine assumes the diagonal form. Kinematics follow spec §5 D.1
//! (Yade `Cell.velGrad`, LAMMPS `fix deform remap v`):
//!
//! - the stored velocity of a particle is its *fluctuating* velocity ṽ;
//!   positions advance as `x ← x + (ṽ + G·x) Δt` and the cell as
//!   `L ← L (1 + G Δt)`, with the velocity gradient G = diag(L̇/L), so the
//!   affine part keeps fractional coordinates fixed;
//! - branch vectors are minimum images, and the relative velocity at a
//!   contact gains the affine term `G·ℓ`;
//! - positions are wrapped into the cell at every neighbour-list build (in
//!   between they may stray outside by less than the skin, which the minimum
//!   image absorbs); [`crate::World::particles`] reports wrapped positions;
//! - the list stays valid while `2 max|u| + e (2 r_max + skin) < skin`, with u
//!   the displacement from the affinely mapped reference position and e the
//!   largest cell stretch since the build;
//! - every cell side must stay longer than twice the list cutoff
//!   `2 r_max + skin`, so that one image at most is in range (checked each step).
//!
//! A periodic cell has no walls (a wall is never responsible for periodicity,
//! and a wall across a periodic axis is a set-up error).
//!
//! **Energy ledger.** A periodic world keeps, summed in a fixed order (so
//! bitwise independent of the thread count): the boundary work
//! W = ∫ σ:dε V (trapezoidal in time), the frictional dissipation (per step
//! of a sliding contact μF_n |Δs_slip|, the slip being what the Coulomb cap
//! cuts from the trial spring, (|F_s| − μF_n)/k_t, and, when a contact of the
//! linear law opens, the energy left in its spring, ½k_t|ξ|², which the slip
//! of its vanishing normal force would shed) and the viscous dissipation (the dashpots' power, −(F_n − F_n^el) v_n Δt
//! plus γ_t |v_t|² Δt while sticking), and the contact virial Σ ℓ⊗F of the last
//! evaluation, from which the stress controller reads the stress. Then
//! W − ΔU − ΔE_kin = D_fric + D_damp up to the time discretisation (engine test).

use crate::error::DemError;

/// Where the particles live.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub enum Domain {
    /// Unbounded space (walls bound it).
    #[default]
    Open,
    /// A periodic cell with its lower corner at the origin.
    Periodic(PeriodicCell),
}

/// An orthorhombic periodic cell (see the module notes).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PeriodicCell {
    /// Side lengths (m); entries past the dimension are ignored.
    pub lengths: [f64; 3],
    /// How the cell deforms, read at every step.
    pub control: CellControl,
}

impl PeriodicCell {
    /// A cell of the given sides that does not deform.
    pub fn fixed(lengths: [f64; 3]) -> Self {
        PeriodicCell {
            lengths,
            control: CellControl::Rate([0.0; 3]),
        }
    }
}

/// How a periodic cell deforms. Rates are strain rates, **compression
/// positive** (ε̇ = −L̇/L), in 1/s; stresses are compression positive, in Pa
/// (2D: N/m).
///
/// **Servo design (decision).** A stress servo acts through the cell, and
/// its action reaches the far side of the cell only after a stress wave has
/// crossed it; a loop faster than that oscillates (seen: gains in strain
/// units that were stable for 400 disks at I = 10⁻³ rang at 1,000 disks and
/// I = 5·10⁻³). So the servos here are written in the cell's own measured
/// units: the stress error is turned into a strain rate through the cell's
/// affine stiffness S_kk = (1/V) Σ_c k_c ℓ_k⁴/ℓ² (k_c the contact's normal
/// tangent stiffness; the ledger sums it every step) and a response time
/// `response` × the wave-transit time t_w = L √(ρ/S) of the cell (ρ the mass
/// per volume), i.e. ε̇ = (σ_target − σ)/(S τ), τ = response · t_w: the same
/// loop behaviour for any size, stiffness and loading rate.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum CellControl {
    /// Fixed strain rates per axis.
    Rate([f64; 3]),
    /// Every axis is servo-controlled on its own stress towards `p0`:
    /// ε̇_k = clamp((p0 − σ_k)/(S_kk τ), ±`max_rate`) (isotropic compaction:
    /// at `max_rate` while the cell is a gas, S = 0).
    Isotropic {
        p0: f64,
        max_rate: f64,
        response: f64,
    },
    /// Axis `axis` at the strain rate `rate`; the other axes share one strain
    /// rate that holds the mean stress p = tr σ / D at `p0`: the volume-keeping
    /// rate −rate/(D−1) as feed-forward, plus a correction
    /// (p0 − p)/(S_p τ) (S_p = dp/dε of the other axes) and its integral over
    /// `integral` × τ (0: none), the correction clamped to ±2|rate| (the
    /// integral does not wind up while clamped).
    ConstantMean {
        axis: usize,
        rate: f64,
        p0: f64,
        response: f64,
        integral: f64,
    },
    /// As `ConstantMean`, but holding the mean stress of the other axes at
    /// `sigma` (a constant lateral stress), without feed-forward.
    ConstantLateral {
        axis: usize,
        rate: f64,
        sigma: f64,
        response: f64,
        integral: f64,
    },
}

/// What a cell controller reads each step (compression positive).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct CellReading {
    pub stress: [f64; 3],
    /// Affine stiffness S_kk (Pa per unit strain).
    pub stiffness: [f64; 3],
    /// Wave-transit time of each axis, L_k √(ρ/S_kk) (∞ for a gas).
    pub wave_time: [f64; 3],
}

impl CellControl {
    /// A clear error for controls no cell can follow: a non-finite or
    /// negative target stress, an axis the cell does not have, response
    /// times that are not positive.
    pub fn validate(&self, dim: usize) -> Result<(), DemError> {
        let bad = |m: String| Err(DemError::Setup(m));
        let finite = |x: f64| x.is_finite();
        match *self {
            CellControl::Rate(r) => {
                if !r[..dim].iter().all(|&x| finite(x)) {
                    return bad(format!("cell strain rates must be finite, got {r:?}"));
                }
            }
            CellControl::Isotropic {
                p0,
                max_rate,
                response,
            } => {
                if !(p0 > 0.0 && finite(p0)) {
                    return bad(format!("the target pressure must be positive, got {p0}"));
                }
                if !(max_rate > 0.0 && finite(max_rate) && response > 0.0 && finite(response)) {
                    return bad(format!(
                        "isotropic servo: max_rate and response must be positive, got {max_rate} and {response}"
                    ));
                }
            }
            CellControl::ConstantMean {
                axis,
                rate,
                p0: s,
                response,
                integral,
            }
            | CellControl::ConstantLateral {
                axis,
                rate,
                sigma: s,
                response,
                integral,
            } => {
                if axis >= dim {
                    return bad(format!(
                        "the loading axis {axis} is not an axis of a {dim}D cell"
                    ));
                }
                if !(s > 0.0 && finite(s)) {
                    return bad(format!("the target stress must be positive, got {s}"));
                }
                if !(finite(rate)
                    && response > 0.0
                    && finite(response)
                    && integral >= 0.0
                    && finite(integral))
                {
                    return bad(format!(
                        "servo: rate must be finite, response positive and integral ≥ 0, got {rate}, {response}, {integral}"
                    ));
                }
            }
        }
        Ok(())
    }

    /// The strain rates (compression positive) for the next step, from the
    /// cell's reading and the integral state.
    pub(crate) fn strain_rates(
        &self,
        dim: usize,
        r: &CellReading,
        integral_state: &mut f64,
        dt: f64,
    ) -> [f64; 3] {
        let mut out = [0.0; 3];
        match *self {
            CellControl::Rate(rates) => out[..dim].copy_from_slice(&rates[..dim]),
            CellControl::Isotropic {
                p0,
                max_rate,
                response,
            } => {
                for k in 0..dim {
                    let tau = response * r.wave_time[k];
                    let e = p0 - r.stress[k];
                    let rate = e / (r.stiffness[k] * tau);
                    out[k] = if rate.is_finite() {
                        rate.clamp(-max_rate, max_rate)
                    } else {
                        max_rate * e.signum()
                    };
                }
            }
            CellControl::ConstantMean {
                axis,
                rate,
                p0: target,
                response,
                integral,
            }
            | CellControl::ConstantLateral {
                axis,
                rate,
                sigma: target,
                response,
                integral,
            } => {
                let lateral = matches!(self, CellControl::ConstantLateral { .. });
                let others = (0..dim).filter(|&k| k != axis);
                let (mut sum, mut count) = (0.0, 0.0);
                for k in 0..dim {
                    if !lateral || k != axis {
                        sum += r.stress[k];
                        count += 1.0;
                    }
                }
                let stiff: f64 = others.clone().map(|k| r.stiffness[k]).sum::<f64>() / count;
                let tw = (0..dim).map(|k| r.wave_time[k]).fold(0.0, f64::max);
                let tau = response * tw;
                let limit = 2.0 * rate.abs();
                let mut corr = (target - sum / count) / (stiff * tau);
                if !corr.is_finite() {
                    corr = limit * (target - sum / count).signum();
                }
                let total = corr + *integral_state;
                if integral > 0.0 && total.abs() < limit && tau.is_finite() {
                    *integral_state += corr * dt / (integral * tau);
                }
                let ff = if lateral {
                    0.0
                } else {
                    -rate / (dim as f64 - 1.0).max(1.0)
                };
                let lat = ff + (corr + *integral_state).clamp(-limit, limit);
                for k in 0..dim {
                    out[k] = if k == axis { rate } else { lat };
                }
            }
        }
        out
    }
}

/// Cumulative energies of a periodic world (J; 2D: J/m) and the contact
/// virial of the last force evaluation (see the module notes).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    /// Work done on the particles by the cell's deformation.
    pub work: f64,
    /// Frictional dissipation in sliding contacts.
    pub friction: f64,
    /// Viscous dissipation in the contact dashpots.
    pub damping: f64,
    /// Σ_c ℓ_k F_k per axis (ℓ from j to i, F on i): the contact stress times
    /// the volume, compression positive.
    pub virial: [f64; 3],
    /// Σ_c k_c ℓ_k⁴/ℓ² per axis (the affine stiffness times the volume).
    pub stiffness: [f64; 3],
}

/// The minimum image of a separation, component by component: valid while
/// |d_k| < 1.5 L_k, which wrapping at every list build guarantees.
#[inline(always)]
pub(crate) fn image_component(d: f64, len: f64, inv: f64) -> f64 {
    let s = d * inv;
    d - len * (((s > 0.5) as i32 - (s < -0.5) as i32) as f64)
}

/// Wrap a coordinate into `[0, len)`.
#[inline]
pub(crate) fn wrap_component(x: f64, len: f64) -> f64 {
    let w = x - len * (x / len).floor();
    if w >= len || w < 0.0 { 0.0 } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_and_wrap() {
        let (l, inv) = (2.0, 0.5);
        assert_eq!(image_component(0.9, l, inv), 0.9);
        assert_eq!(image_component(1.1, l, inv), 1.1 - 2.0);
        assert_eq!(image_component(-1.1, l, inv), -1.1 + 2.0);
        assert_eq!(image_component(2.9, l, inv), 2.9 - 2.0);
        assert_eq!(wrap_component(-0.25, l), 1.75);
        assert_eq!(wrap_component(2.5, l), 0.5);
        assert_eq!(wrap_component(2.0, l), 0.0);
        assert_eq!(wrap_component(-1e-18, l), 0.0);
    }

    #[test]
    fn constant_mean_servo_removes_the_offset_of_a_dilating_plant() {
        // a plant whose p follows the volume and dilates at 0.3 of the axial
        // rate: the feed-forward alone would leave p rising; the correction and
        // its integral bring it back to p0
        let c = CellControl::ConstantMean {
            axis: 0,
            rate: 1.0,
            p0: 1.0,
            response: 2.0,
            integral: 10.0,
        };
        let mut state = 0.0;
        let (mut e1, mut e2) = (0.0f64, 0.0f64);
        let dt = 1e-4;
        let modulus = 100.0;
        let mut last = 0.0;
        for k in 0..100_000 {
            // p = 1 + M (ε₁ + ε₂ + 0.3 ε₁)
            let p = 1.0 + 0.5 * modulus * (1.3 * e1 + e2);
            let reading = CellReading {
                stress: [p, p, 0.0],
                stiffness: [modulus, modulus, 0.0],
                wave_time: [1e-3, 1e-3, 0.0],
            };
            let r = c.strain_rates(2, &reading, &mut state, dt);
            e1 += r[0] * dt;
            e2 += r[1] * dt;
            if k > 90_000 {
                last = f64::max(last, (p - 1.0).abs());
            }
        }
        assert!(last < 1e-6, "offset {last}");
    }
}
