//! The screw-conveyor stirrer's measures (spec §3 B.4, seed 002), each a
//! pure function of frames:
//! - [`MixingIndex`]: Γ(t) = M(t)/M_max with
//!   M(t) = (1/N²) Σ_ij R^{g r_ij(0)} [1 − R^{g |r_ij(t) − r_ij(0)|}] and
//!   M_max = (1/N²) Σ_ij R^{g r_ij(0)} (R = 0.87; g a parameter: 1/L_c as
//!   written, 1/d the reading that can reach the paper's Γ_max ≈ 0.7);
//! - [`fit_saturation`]: Γ = a(1 − b e^{−t/τ}) by least squares (argmin's
//!   Brent on τ, a and b linear for each τ), with standard errors;
//! - [`msd_axes`] and [`msd_power_law`] (the spec's window rule);
//! - [`vacf`] and [`first_zero`] (τ_decorr by linear interpolation).
//!
//! Sums run in a fixed order (chunks of [`CHUNK`] rows, summed in chunk
//! order): the same bits for any thread count.

use crate::fit::{FitError, linear_fit, minimise};

/// Rows per chunk of the pair sums (fixed: it sets the summation order).
pub const CHUNK: usize = 64;

/// The mixing index of a run: the start positions and their weights.
pub struct MixingIndex {
    x0: Vec<[f64; 3]>,
    /// ln R · g
    k: f64,
    m_max: f64,
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Σ over rows i of `f(i)`, in chunks summed in order (parallel, same bits
/// for any thread count).
fn row_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    use rayon::prelude::*;
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| (c * CHUNK..((c + 1) * CHUNK).min(n)).map(&f).sum())
        .collect();
    parts.into_iter().sum()
}

impl MixingIndex {
    /// From the positions at t = 0 (the screw start), `r_base` = R and `g`.
    pub fn new(x0: &[[f64; 3]], r_base: f64, g: f64) -> Self {
        let k = r_base.ln() * g;
        let n = x0.len();
        // Σ_ij = the n diagonal terms (R⁰ = 1) + 2 Σ_{i<j}
        let upper = row_sum(n, |i| {
            (i + 1..n).map(|j| (k * dist(x0[i], x0[j])).exp()).sum()
        });
        let m_max = (n as f64 + 2.0 * upper) / (n * n).max(1) as f64;
        MixingIndex {
            x0: x0.to_vec(),
            k,
            m_max,
        }
    }

    pub fn m_max(&self) -> f64 {
        self.m_max
    }

    /// Γ of the positions `x` (same particles, same order as at t = 0).
    pub fn gamma(&self, x: &[[f64; 3]]) -> f64 {
        let n = self.x0.len();
        assert_eq!(x.len(), n, "the same particles as at t = 0");
        let (x0, k) = (&self.x0, self.k);
        // the diagonal terms are 0 (r_ii(t) = r_ii(0)); the sum is symmetric
        let upper = row_sum(n, |i| {
            (i + 1..n)
                .map(|j| {
                    let r0 = dist(x0[i], x0[j]);
                    let rt = dist(x[i], x[j]);
                    (k * r0).exp() * (1.0 - (k * (rt - r0).abs()).exp())
                })
                .sum()
        });
        2.0 * upper / (n * n).max(1) as f64 / self.m_max
    }
}

/// Γ(t) ≈ a (1 − b e^{−t/τ}) with standard errors.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SaturationFit {
    pub a: f64,
    pub b: f64,
    pub tau: f64,
    pub a_stderr: f64,
    pub b_stderr: f64,
    pub tau_stderr: f64,
    pub rms: f64,
}

/// For a fixed τ, the least-squares (a, c = a b) of y ≈ a − c e^{−t/τ}, and
/// the residual sum of squares.
fn linear_part(t: &[f64], y: &[f64], tau: f64) -> (f64, f64, f64) {
    let n = t.len() as f64;
    let e: Vec<f64> = t.iter().map(|&t| (-t / tau).exp()).collect();
    let (se, see) = (e.iter().sum::<f64>(), e.iter().map(|v| v * v).sum::<f64>());
    let sy: f64 = y.iter().sum();
    let sey: f64 = e.iter().zip(y).map(|(e, y)| e * y).sum();
    // normal equations of y = a·1 + c'·e (c' = −c)
    let det = n * see - se * se;
    if det.abs() < 1e-300 {
        return (f64::NAN, f64::NAN, f64::INFINITY);
    }
    let a = (sy * see - se * sey) / det;
    let cp = (n * sey - se * sy) / det;
    let rss = e.iter().zip(y).map(|(e, y)| (y - a - cp * e).powi(2)).sum();
    (a, -cp, rss)
}

/// Fit Γ(t) = a(1 − b e^{−t/τ}) over the points given, τ searched in
/// `[tau_lo, tau_hi]` (argmin's Brent on the residual of the linear
/// (a, b) solution for each τ). Standard errors from the Gauss–Newton
/// covariance σ² (JᵀJ)⁻¹ at the optimum (σ² = RSS/(n − 3)).
pub fn fit_saturation(
    t: &[f64],
    y: &[f64],
    tau_lo: f64,
    tau_hi: f64,
) -> Result<SaturationFit, FitError> {
    let n = t.len().min(y.len());
    if n < 4 {
        return Err(FitError::TooFewPoints(n));
    }
    let (t, y) = (&t[..n], &y[..n]);
    // Brent on ln τ: τ spans decades
    let lt = minimise(|lt| linear_part(t, y, lt.exp()).2, tau_lo.ln(), tau_hi.ln())?;
    let tau = lt.exp();
    let (a, c, rss) = linear_part(t, y, tau);
    let b = c / a;
    // Jacobian of f = a − a b e^{−t/τ}
    let mut jtj = [[0.0; 3]; 3];
    for &tk in t {
        let e = (-tk / tau).exp();
        let j = [1.0 - b * e, -a * e, -a * b * e * tk / (tau * tau)];
        for p in 0..3 {
            for q in 0..3 {
                jtj[p][q] += j[p] * j[q];
            }
        }
    }
    let s2 = rss / (n as f64 - 3.0).max(1.0);
    let cov = invert3(jtj);
    let se = |k: usize| cov.map_or(f64::NAN, |c| (s2 * c[k][k]).max(0.0).sqrt());
    Ok(SaturationFit {
        a,
        b,
        tau,
        a_stderr: se(0),
        b_stderr: se(1),
        tau_stderr: se(2),
        rms: (rss / n as f64).sqrt(),
    })
}

fn invert3(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |i: usize, j: usize| {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
        m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    if !(det.abs() > 0.0) || !det.is_finite() {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inv[j][i] = c(i, j) / det;
        }
    }
    Some(inv)
}

/// MSD per axis from one time origin: (1/N) Σ_i (x_{i,α}(t) − x_{i,α}(0))².
pub fn msd_axes(x0: &[[f64; 3]], x: &[[f64; 3]]) -> [f64; 3] {
    let n = x0.len().min(x.len());
    let mut s = [0.0; 3];
    for i in 0..n {
        for (a, sa) in s.iter_mut().enumerate() {
            *sa += (x[i][a] - x0[i][a]).powi(2);
        }
    }
    s.map(|v| v / n.max(1) as f64)
}

/// The power law MSD = b t^a on the spec's window (CHOICE): from the first
/// point with t > 0 to the earlier of `t_max` (1 s) or the first point
/// where the local slope d ln MSD / d ln t (between neighbouring points)
/// drops below 1. Returns (a, ln b, the last time used).
pub fn msd_power_law(t: &[f64], msd: &[f64], t_max: f64) -> Result<(f64, f64, f64), FitError> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(msd)
        .filter(|(t, m)| **t > 0.0 && **m > 0.0)
        .map(|(&t, &m)| (t.ln(), m.ln()))
        .collect();
    let mut end = 0;
    while end + 1 < pts.len() && pts[end + 1].0 <= t_max.ln() {
        let slope = (pts[end + 1].1 - pts[end].1) / (pts[end + 1].0 - pts[end].0);
        if slope < 1.0 {
            break;
        }
        end += 1;
    }
    let used = &pts[..=end.min(pts.len().saturating_sub(1))];
    if used.len() < 3 {
        return Err(FitError::TooFewPoints(used.len()));
    }
    let (lx, ly): (Vec<f64>, Vec<f64>) = used.iter().copied().unzip();
    let f = linear_fit(&lx, &ly)?;
    Ok((f.slope, f.intercept, used.last().unwrap().0.exp()))
}

/// Velocity autocorrelation per axis between velocities `v0` (at t₀) and
/// `v` (at t₀ + τ): Σ_i v_{i,α}(t₀) v_{i,α}(t₀+τ) / Σ_i v_{i,α}(t₀)².
pub fn vacf(v0: &[[f64; 3]], v: &[[f64; 3]]) -> [f64; 3] {
    let mut num = [0.0; 3];
    let mut den = [0.0; 3];
    for (a, b) in v0.iter().zip(v) {
        for k in 0..3 {
            num[k] += a[k] * b[k];
            den[k] += a[k] * a[k];
        }
    }
    [0, 1, 2].map(|k| {
        if den[k] > 0.0 {
            num[k] / den[k]
        } else {
            f64::NAN
        }
    })
}

/// The stationary VACF: C_α(τ) = Σ_{t₀} Σ_i v_{i,α}(t₀) v_{i,α}(t₀+τ) /
/// Σ_{t₀} Σ_i v_{i,α}(t₀)² over the time origins `origins` (frame indices)
/// of the frames `v` (velocities per frame, the same particles in the same
/// order), for the lags 0..=`max_lag` frames that every origin has. Origins
/// are summed in order (the same bits for any thread count).
pub fn vacf_stationary(
    v: &[Vec<[f64; 3]>],
    origins: std::ops::Range<usize>,
    max_lag: usize,
) -> Vec<[f64; 3]> {
    let last = origins.end.min(v.len());
    let origins = origins.start..last;
    if origins.is_empty() {
        return vec![];
    }
    let lags = max_lag.min(v.len() - last);
    let mut num = vec![[0.0; 3]; lags + 1];
    let mut den = [0.0; 3];
    for o in origins {
        for a in &v[o] {
            for k in 0..3 {
                den[k] += a[k] * a[k];
            }
        }
        for (lag, nl) in num.iter_mut().enumerate() {
            for (a, b) in v[o].iter().zip(&v[o + lag]) {
                for k in 0..3 {
                    nl[k] += a[k] * b[k];
                }
            }
        }
    }
    num.into_iter()
        .map(|nl| {
            [0, 1, 2].map(|k| {
                if den[k] > 0.0 {
                    nl[k] / den[k]
                } else {
                    f64::NAN
                }
            })
        })
        .collect()
}

/// The first τ where `c` crosses zero (from positive), by linear
/// interpolation between the two points around it; `None` if it never does.
pub fn first_zero(tau: &[f64], c: &[f64]) -> Option<f64> {
    for k in 1..tau.len().min(c.len()) {
        if c[k - 1] > 0.0 && c[k] <= 0.0 {
            return Some(tau[k - 1] + (tau[k] - tau[k - 1]) * c[k - 1] / (c[k - 1] - c[k]));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stationary_vacf_of_oscillators_with_random_phases_is_the_cosine() {
        // v_i(t) = cos(ω t + φ_i) along each axis with uniform phases: the
        // average over particles and origins is cos(ω τ), to O(1/√N)
        let (n, frames, dt, w) = (4000, 300, 0.01, 7.0);
        let mut seed = 12345u64;
        let mut uni = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let ph: Vec<[f64; 3]> = (0..n)
            .map(|_| [uni(), uni(), uni()].map(|u| std::f64::consts::TAU * u))
            .collect();
        let v: Vec<Vec<[f64; 3]>> = (0..frames)
            .map(|f| {
                let t = f as f64 * dt;
                ph.iter().map(|p| p.map(|q| (w * t + q).cos())).collect()
            })
            .collect();
        let c = vacf_stationary(&v, 50..150, 100);
        assert_eq!(c.len(), 101);
        for (lag, ck) in c.iter().enumerate() {
            let want = (w * lag as f64 * dt).cos();
            for a in ck {
                assert!((a - want).abs() < 0.03, "lag {lag}: {a} vs {want}");
            }
        }
        // the first zero is at π/(2ω)
        let tau: Vec<f64> = (0..c.len()).map(|k| k as f64 * dt).collect();
        let cx: Vec<f64> = c.iter().map(|a| a[0]).collect();
        let z = first_zero(&tau, &cx).unwrap();
        assert!((z - std::f64::consts::FRAC_PI_2 / w).abs() < 0.005, "{z}");
        // lags stop where the last origin runs out of frames
        assert_eq!(vacf_stationary(&v, 250..290, 100).len(), 11);
    }

    fn lattice(n: usize, h: f64) -> Vec<[f64; 3]> {
        let mut v = vec![];
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    v.push([i as f64 * h, j as f64 * h, k as f64 * h]);
                }
            }
        }
        v
    }

    #[test]
    fn gamma_is_zero_unmoved_and_invariant_under_rigid_motion() {
        let x0 = lattice(5, 0.012);
        let m = MixingIndex::new(&x0, 0.87, 1.0 / 0.012);
        assert_eq!(m.gamma(&x0), 0.0);
        // a rotation + translation keeps every pair distance
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let moved: Vec<[f64; 3]> = x0
            .iter()
            .map(|p| [c * p[0] - s * p[2] + 1.0, p[1] + 0.5, s * p[0] + c * p[2]])
            .collect();
        assert!(m.gamma(&moved).abs() < 1e-12);
    }

    #[test]
    fn gamma_of_two_particles_is_the_formula() {
        // N = 2 at distance r0 moved to r1: M = 2 R^{g r0}(1 − R^{g|r1 − r0|})/4,
        // M_max = (2 + 2 R^{g r0})/4
        let (r0, r1, rb, g) = (0.02, 0.05, 0.87, 1.0 / 0.012);
        let m = MixingIndex::new(&[[0.0; 3], [r0, 0.0, 0.0]], rb, g);
        let got = m.gamma(&[[0.0; 3], [0.0, r1, 0.0]]);
        let w = rb.powf(g * r0);
        let want = 2.0 * w * (1.0 - rb.powf(g * (r1 - r0))) / (2.0 + 2.0 * w);
        assert!((got - want).abs() < 1e-14, "{got} vs {want}");
    }

    #[test]
    fn gamma_sums_are_bitwise_the_same_for_any_thread_count() {
        let x0 = lattice(7, 0.01);
        let x: Vec<[f64; 3]> = x0
            .iter()
            .enumerate()
            .map(|(i, p)| {
                [
                    p[0] + 1e-3 * (i % 7) as f64,
                    p[1],
                    p[2] - 2e-3 * (i % 3) as f64,
                ]
            })
            .collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| MixingIndex::new(&x0, 0.87, 100.0).gamma(&x))
        };
        assert_eq!(run(1).to_bits(), run(2).to_bits());
        assert_eq!(run(1).to_bits(), run(3).to_bits());
    }

    #[test]
    fn saturation_fit_recovers_its_parameters_and_errors_scale_with_noise() {
        let t: Vec<f64> = (0..400).map(|k| k as f64 * 0.025).collect();
        let (a, b, tau) = (0.62, 0.97, 1.3);
        let exact: Vec<f64> = t.iter().map(|t| a * (1.0 - b * (-t / tau).exp())).collect();
        let f = fit_saturation(&t, &exact, 0.01, 100.0).unwrap();
        assert!(
            (f.a - a).abs() < 1e-9 && (f.b - b).abs() < 1e-9 && (f.tau - tau).abs() < 1e-7,
            "{f:?}"
        );
        // deterministic "noise" of amplitude 0.01
        let mut s = 12345u64;
        let noisy: Vec<f64> = exact
            .iter()
            .map(|y| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                y + 0.01 * ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
            })
            .collect();
        let g = fit_saturation(&t, &noisy, 0.01, 100.0).unwrap();
        for (est, se, truth) in [
            (g.a, g.a_stderr, a),
            (g.b, g.b_stderr, b),
            (g.tau, g.tau_stderr, tau),
        ] {
            assert!(se > 0.0 && se < 0.05 * truth, "{g:?}");
            assert!((est - truth).abs() < 4.0 * se, "{g:?}");
        }
    }

    #[test]
    fn msd_window_stops_where_the_slope_falls_below_one() {
        // MSD = 3 t² up to 0.4 s, then flat: the fit sees only the ballistic part
        let t: Vec<f64> = (0..=200).map(|k| k as f64 * 0.01).collect();
        let msd: Vec<f64> = t
            .iter()
            .map(|&t| 3.0 * t.min(0.4).powi(2) + 1e-9 * t)
            .collect();
        let (a, lnb, end) = msd_power_law(&t, &msd, 1.0).unwrap();
        assert!((a - 2.0).abs() < 1e-6, "{a}");
        assert!((lnb - 3f64.ln()).abs() < 1e-5, "{lnb}");
        assert!((end - 0.4).abs() < 1e-12, "{end}");
        // a pure power law runs to t_max
        let msd: Vec<f64> = t.iter().map(|&t| 0.5 * t.powf(1.7)).collect();
        let (a, _, end) = msd_power_law(&t, &msd, 1.0).unwrap();
        assert!((a - 1.7).abs() < 1e-9 && (end - 1.0).abs() < 1e-9);
        assert_eq!(
            msd_axes(&[[0.0; 3], [1.0; 3]], &[[1.0, 0.0, 2.0], [1.0, 3.0, 1.0]]),
            [0.5, 2.0, 2.0]
        );
    }

    #[test]
    fn vacf_of_a_damped_oscillation_crosses_zero_at_a_quarter_period() {
        // v(t) = v0 cos(ω t) e^{−t/T} for every particle: C(τ) = cos(ωτ) e^{−τ/T}
        let (w, tt) = (2.0 * std::f64::consts::PI / 0.8, 3.0);
        let v0: Vec<[f64; 3]> = (0..50)
            .map(|i| [1.0 + i as f64, -2.0, 0.5 * i as f64])
            .collect();
        let taus: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
        let cx: Vec<f64> = taus
            .iter()
            .map(|&tau| {
                let f = (w * tau).cos() * (-tau / tt).exp();
                let v: Vec<[f64; 3]> = v0.iter().map(|v| v.map(|c| c * f)).collect();
                vacf(&v0, &v)[0]
            })
            .collect();
        assert!((cx[0] - 1.0).abs() < 1e-15);
        let z = first_zero(&taus, &cx).unwrap();
        // the zero is at 0.2 s; linear interpolation on a 0.01 s grid is
        // within the grid's curvature error
        assert!((z - 0.2).abs() < 1e-3, "{z}");
        assert_eq!(first_zero(&[0.0, 1.0], &[1.0, 0.5]), None);
    }
}
