//! Biaxial tests of 2D packings (Kruyt, spec §5 D.2–D.3): the summary of
//! one test's stress–strain–energy series, the micro–macro friction
//! correlations of Horne and Bishop, and the strength–dilatancy fit.
//!
//! Conventions: compression positive; q/p = (σ₁−σ₂)/(σ₁+σ₂), which in 2D is
//! sin φ of the mobilised friction angle; ε_V = ε₁ + ε₂ (> 0 compaction),
//! ε_S = ε₁ − ε₂, dilatancy rate −dε_V/dε_S (plastic ≈ total strains, the
//! spec's default without unloading probes).
//!
//! CHOICEs (ours, arguments with the study's defaults): the peak is the
//! maximum of a centred running mean of `peak_window` outputs (the raw
//! maximum of a noisy curve is biased upwards); the dilatancy rate at the
//! peak is the slope of ε_V against ε_S by least squares over the
//! `slope_window` outputs centred there; the steady ("∞") state is every
//! output with ε_S ≥ `steady_from`; its mean's standard error is that of
//! five consecutive block means (outputs are correlated).

use crate::fit::linear_fit;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BiaxialError {
    #[error("the series has {0} outputs; at least 3 are needed")]
    TooShort(usize),
    #[error("the columns of the series have different lengths")]
    Ragged,
    #[error(
        "the test ends at ε_S = {end:.4}, before the steady window starts at ε_S = {steady_from}: run it further or start the window earlier"
    )]
    NoSteadyWindow { end: f64, steady_from: f64 },
}

/// One test's outputs, in strain order. Energies are densities in one unit
/// (e.g. per initial cell area); `work` and `dissipation` count from the
/// start of the test.
pub struct BiaxialSeries<'a> {
    pub eps_s: &'a [f64],
    pub eps_v: &'a [f64],
    /// q/p from the contact stress.
    pub qp: &'a [f64],
    pub phi: &'a [f64],
    pub z: &'a [f64],
    /// ½(a_c + a_n + a_t).
    pub half_sum_a: &'a [f64],
    pub u_n: &'a [f64],
    pub u_t: &'a [f64],
    pub work: &'a [f64],
    /// D_fric + D_damp.
    pub dissipation: &'a [f64],
    pub e_kin: &'a [f64],
}

/// The summary of one test (spec §5 D.3 and the `kruyt_summary` table).
#[derive(Clone, Debug, PartialEq)]
pub struct BiaxialSummary {
    pub qp_peak: f64,
    pub eps_s_peak: f64,
    pub qp_inf: f64,
    pub qp_inf_stderr: f64,
    pub phi_inf: f64,
    pub z_inf: f64,
    pub dilatancy_peak: f64,
    pub sfa_lhs: f64,
    pub sfa_rhs: f64,
    /// NaN where U_n vanishes.
    pub ut_over_un_mean: f64,
    pub ut_over_un_cv: f64,
    pub du_dw_late: f64,
    pub d_over_w_late: f64,
    pub energy_closure: f64,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Centred running mean over `w` points (shrinking at the ends).
pub fn running_mean(v: &[f64], w: usize) -> Vec<f64> {
    let h = w.max(1) / 2;
    (0..v.len())
        .map(|k| {
            let (a, b) = (k.saturating_sub(h), (k + h + 1).min(v.len()));
            mean(&v[a..b])
        })
        .collect()
}

/// Standard error of the mean of `v` from `blocks` consecutive block means.
pub fn block_stderr(v: &[f64], blocks: usize) -> f64 {
    let b = blocks.min(v.len()).max(2);
    let size = v.len() / b;
    if size == 0 {
        return f64::NAN;
    }
    let means: Vec<f64> = (0..b).map(|k| mean(&v[k * size..(k + 1) * size])).collect();
    let m = mean(&means);
    let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (b as f64 - 1.0);
    (var / b as f64).sqrt()
}

/// Summarise one test; see the module notes for the CHOICEs.
pub fn summarise(
    s: &BiaxialSeries,
    steady_from: f64,
    peak_window: usize,
    slope_window: usize,
) -> Result<BiaxialSummary, BiaxialError> {
    let n = s.eps_s.len();
    let cols = [
        s.eps_v,
        s.qp,
        s.phi,
        s.z,
        s.half_sum_a,
        s.u_n,
        s.u_t,
        s.work,
        s.dissipation,
        s.e_kin,
    ];
    if cols.iter().any(|c| c.len() != n) {
        return Err(BiaxialError::Ragged);
    }
    if n < 3 {
        return Err(BiaxialError::TooShort(n));
    }
    let smooth = running_mean(s.qp, peak_window);
    let (kp, qp_peak) =
        smooth.iter().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |b, (k, &q)| if q > b.1 { (k, q) } else { b },
        );
    let h = slope_window.max(3) / 2;
    let (a, b) = (kp.saturating_sub(h), (kp + h + 1).min(n));
    let (a, b) = if b - a < 3 { (0, n.min(3)) } else { (a, b) };
    let dilatancy_peak = linear_fit(&s.eps_s[a..b], &s.eps_v[a..b])
        .map(|f| -f.slope)
        .unwrap_or(f64::NAN);
    let steady: Vec<usize> = (0..n).filter(|&k| s.eps_s[k] >= steady_from).collect();
    if steady.len() < 3 {
        return Err(BiaxialError::NoSteadyWindow {
            end: s.eps_s[n - 1],
            steady_from,
        });
    }
    let pick = |c: &[f64]| -> Vec<f64> { steady.iter().map(|&k| c[k]).collect() };
    let qp_w = pick(s.qp);
    let ratio: Vec<f64> = steady
        .iter()
        .map(|&k| {
            if s.u_n[k] > 0.0 {
                s.u_t[k] / s.u_n[k]
            } else {
                f64::NAN
            }
        })
        .collect();
    let rm = mean(&ratio);
    let rsd = (ratio.iter().map(|x| (x - rm).powi(2)).sum::<f64>() / ratio.len() as f64).sqrt();
    let u: Vec<f64> = steady.iter().map(|&k| s.u_n[k] + s.u_t[k]).collect();
    let w = pick(s.work);
    let du_dw_late = linear_fit(&w, &u).map(|f| f.slope).unwrap_or(f64::NAN);
    let (k0, k1) = (steady[0], steady[steady.len() - 1]);
    let d_over_w_late = (s.dissipation[k1] - s.dissipation[k0]) / (s.work[k1] - s.work[k0]);
    let last = n - 1;
    let balance = s.work[last]
        - (s.u_n[last] + s.u_t[last] - s.u_n[0] - s.u_t[0])
        - (s.e_kin[last] - s.e_kin[0]);
    let energy_closure = (balance - s.dissipation[last]).abs() / s.dissipation[last].abs();
    Ok(BiaxialSummary {
        qp_peak,
        eps_s_peak: s.eps_s[kp],
        qp_inf: mean(&qp_w),
        qp_inf_stderr: block_stderr(&qp_w, 5),
        phi_inf: mean(&pick(s.phi)),
        z_inf: mean(&pick(s.z)),
        dilatancy_peak,
        sfa_lhs: mean(&qp_w),
        sfa_rhs: mean(&pick(s.half_sum_a)),
        ut_over_un_mean: rm,
        ut_over_un_cv: rsd / rm,
        du_dw_late,
        d_over_w_late,
        energy_closure,
    })
}

/// Horne (1965) as printed in S0: tan²(π/4 + φ_peak/2) = 2 tan(π/4 + φ_μ),
/// as sin φ_peak = (R−1)/(R+1); `None` where it is invalid (φ_μ ≥ 45°, μ ≥ 1).
pub fn horne_sin_phi_peak(mu: f64) -> Option<f64> {
    let phi_mu = mu.atan();
    if !(0.0..std::f64::consts::FRAC_PI_4).contains(&phi_mu) {
        return None;
    }
    let r = 2.0 * (std::f64::consts::FRAC_PI_4 + phi_mu).tan();
    Some((r - 1.0) / (r + 1.0))
}

/// Bishop (1954): sin φ_∞ = 15 tan φ_μ /(10 + 3 tan φ_μ); `None` where it
/// exceeds 1 (μ > 0.833), a 3D random-assembly result.
pub fn bishop_sin_phi_inf(mu: f64) -> Option<f64> {
    if mu < 0.0 {
        return None;
    }
    let s = 15.0 * mu / (10.0 + 3.0 * mu);
    (s <= 1.0).then_some(s)
}

/// y = α x through the origin by least squares: (α, its standard error,
/// R² = 1 − SS_res/SS_tot about the mean of y).
pub fn fit_through_origin(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let n = x.len().min(y.len());
    if n < 2 {
        return None;
    }
    let sxx: f64 = x[..n].iter().map(|a| a * a).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = x[..n].iter().zip(y).map(|(a, b)| a * b).sum();
    let alpha = sxy / sxx;
    let rss: f64 = x[..n]
        .iter()
        .zip(y)
        .map(|(a, b)| (b - alpha * a).powi(2))
        .sum();
    let my = mean(&y[..n]);
    let tss: f64 = y[..n].iter().map(|b| (b - my).powi(2)).sum();
    let r2 = if tss > 0.0 { 1.0 - rss / tss } else { f64::NAN };
    Some((alpha, (rss / (n as f64 - 1.0) / sxx).sqrt(), r2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friction_correlations_match_the_spec_table() {
        // spec §5 D.2 table [calc]: Horne (S0 form) and Bishop
        for (mu, horne, bishop) in [
            (0.0, Some(0.333), Some(0.0)),
            (0.1, Some(0.419), Some(0.146)),
            (0.25, Some(0.538), Some(0.349)),
            (0.5, Some(0.714), Some(0.652)),
            (1.0, None, None),
        ] {
            let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
                (Some(a), Some(b)) => (a - b).abs() < 6e-4,
                (None, None) => true,
                _ => false,
            };
            assert!(
                close(horne_sin_phi_peak(mu), horne),
                "Horne μ={mu}: {:?}",
                horne_sin_phi_peak(mu)
            );
            assert!(close(bishop_sin_phi_inf(mu), bishop), "Bishop μ={mu}");
        }
        assert!(horne_sin_phi_peak(10.0).is_none());
    }

    #[test]
    fn summary_of_a_synthetic_test() {
        // q/p rises to a peak of 0.4 at ε_S = 0.05 and settles at 0.25;
        // ε_V dilates at rate 0.3 around the peak; U constant late, so
        // dU/dW = 0 and all late work is dissipated
        let n = 301;
        let es: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
        let qp: Vec<f64> = es
            .iter()
            .map(|&e| {
                0.25 + 0.15 * (-(e - 0.05f64).powi(2) / (2.0 * 0.01f64.powi(2))).exp()
                    + if e < 0.05 {
                        -0.25 * (1.0 - e / 0.05).powi(2)
                    } else {
                        0.0
                    }
            })
            .collect();
        let ev: Vec<f64> = es.iter().map(|&e| -0.3 * e).collect();
        let u_n: Vec<f64> = es.iter().map(|&e| 1.0 + 0.5 * (-e / 0.01).exp()).collect();
        let u_t: Vec<f64> = u_n.iter().map(|u| 0.2 * u).collect();
        let work: Vec<f64> = es.iter().map(|&e| 10.0 * e).collect();
        let e_kin = vec![0.0; n];
        let diss: Vec<f64> = (0..n)
            .map(|k| work[k] - (u_n[k] + u_t[k] - u_n[0] - u_t[0]))
            .collect();
        let half: Vec<f64> = qp.iter().map(|q| 1.05 * q).collect();
        let phi = vec![0.8; n];
        let z = vec![3.5; n];
        let s = BiaxialSeries {
            eps_s: &es,
            eps_v: &ev,
            qp: &qp,
            phi: &phi,
            z: &z,
            half_sum_a: &half,
            u_n: &u_n,
            u_t: &u_t,
            work: &work,
            dissipation: &diss,
            e_kin: &e_kin,
        };
        let r = summarise(&s, 0.1, 5, 9).unwrap();
        assert!((r.qp_peak - 0.4).abs() < 2e-3, "{}", r.qp_peak);
        assert!((r.eps_s_peak - 0.05).abs() < 1.5e-3);
        assert!((r.qp_inf - 0.25).abs() < 1e-4, "{}", r.qp_inf);
        assert!((r.dilatancy_peak - 0.3).abs() < 1e-9);
        assert!((r.sfa_rhs / r.sfa_lhs - 1.05).abs() < 1e-9);
        assert!((r.ut_over_un_mean - 0.2).abs() < 1e-12 && r.ut_over_un_cv < 1e-9);
        assert!(r.du_dw_late.abs() < 1e-4, "{}", r.du_dw_late);
        assert!((r.d_over_w_late - 1.0).abs() < 1e-4);
        assert!(r.energy_closure < 1e-12);
        assert_eq!(
            summarise(&s, 0.5, 5, 9),
            Err(BiaxialError::NoSteadyWindow {
                end: 0.3,
                steady_from: 0.5
            })
        );
    }

    #[test]
    fn origin_fit() {
        let x = [0.1, 0.2, 0.3];
        let y = [0.2, 0.4, 0.6];
        let (a, e, r2) = fit_through_origin(&x, &y).unwrap();
        assert!((a - 2.0).abs() < 1e-12 && e < 1e-12 && (r2 - 1.0).abs() < 1e-12);
    }
}
