//! Mixing measures of the rotary-kiln study (spec §1.6 and A.5): fractional
//! volumes of particles in slices and cells, longitudinal concentration
//! profiles and their diffusion theory, and the transverse entropy mixing index.

use crate::fit::{Fit1, FitError, LineFit, fit_one_parameter, linear_fit, minimise};
use std::f64::consts::PI;

/// Fraction of a sphere's volume beyond the plane at signed distance `h`
/// from its centre (`h ∈ [−r, r]`): (r − h)²(2r + h)/(4r³).
pub fn sphere_fraction_beyond(h: f64, r: f64) -> f64 {
    if h >= r {
        0.0
    } else if h <= -r {
        1.0
    } else {
        (r - h).powi(2) * (2.0 * r + h) / (4.0 * r.powi(3))
    }
}

/// Fraction of a disk's area beyond the line at signed distance `h`:
/// [r² acos(h/r) − h√(r² − h²)]/(π r²).
pub fn disk_fraction_beyond(h: f64, r: f64) -> f64 {
    if h >= r {
        0.0
    } else if h <= -r {
        1.0
    } else {
        (r * r * (h / r).acos() - h * (r * r - h * h).sqrt()) / (PI * r * r)
    }
}

/// Which shape a particle's volume is measured as.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Shape {
    Sphere,
    Disk,
}

impl Shape {
    fn beyond(self, h: f64, r: f64) -> f64 {
        match self {
            Shape::Sphere => sphere_fraction_beyond(h, r),
            Shape::Disk => disk_fraction_beyond(h, r),
        }
    }
    /// Volume (sphere) or area (disk).
    pub fn measure(self, r: f64) -> f64 {
        match self {
            Shape::Sphere => 4.0 / 3.0 * PI * r.powi(3),
            Shape::Disk => PI * r * r,
        }
    }
}

/// A regular 1D grid of `n` intervals of width `dx` starting at `x0`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Grid1 {
    pub x0: f64,
    pub dx: f64,
    pub n: usize,
}

impl Grid1 {
    pub fn centre(&self, k: usize) -> f64 {
        self.x0 + (k as f64 + 0.5) * self.dx
    }
    /// The interval holding the point `x`, if it lies inside the grid.
    pub fn cell_of(&self, x: f64) -> Option<usize> {
        let rel = (x - self.x0) / self.dx;
        (rel >= 0.0 && rel < self.n as f64).then(|| (rel as usize).min(self.n - 1))
    }
    /// (interval, fraction) pairs of a particle at `x` with radius `r`; with
    /// dx ≥ 2r a particle touches at most two intervals. Parts outside the grid
    /// are folded into the end intervals, so the fractions always sum to 1.
    pub fn fractions(&self, x: f64, r: f64, shape: Shape) -> [(usize, f64); 2] {
        let rel = (x - self.x0) / self.dx;
        let k = (rel.floor().max(0.0) as usize).min(self.n - 1);
        let lo = self.x0 + k as f64 * self.dx;
        let hi = lo + self.dx;
        if x + r > hi && k + 1 < self.n {
            let f = shape.beyond(hi - x, r);
            [(k, 1.0 - f), (k + 1, f)]
        } else if x - r < lo && k > 0 {
            let f = 1.0 - shape.beyond(lo - x, r);
            [(k, 1.0 - f), (k - 1, f)]
        } else {
            [(k, 1.0), (k, 0.0)]
        }
    }
}

/// Concentration of "red" particles per slice, c_k = V_red,k/(V_red,k + V_blue,k),
/// from fractional volumes (NaN for an empty slice).
pub fn concentration_profile(
    x: &[f64],
    r: &[f64],
    red: &[bool],
    grid: &Grid1,
    shape: Shape,
) -> Vec<f64> {
    let mut vr = vec![0.0; grid.n];
    let mut vt = vec![0.0; grid.n];
    for k in 0..x.len() {
        let v = shape.measure(r[k]);
        for (cell, f) in grid.fractions(x[k], r[k], shape) {
            vt[cell] += f * v;
            if red[k] {
                vr[cell] += f * v;
            }
        }
    }
    vr.iter()
        .zip(&vt)
        .map(|(a, b)| if *b > 0.0 { a / b } else { f64::NAN })
        .collect()
}

/// ⟨c⟩ = (2/L²) Σ x_k c_k Δx over the slices (x measured from the drum centre),
/// empty slices skipped.
pub fn mean_concentration(profile: &[f64], grid: &Grid1, length: f64) -> f64 {
    let mut s = 0.0;
    for (k, c) in profile.iter().enumerate() {
        if c.is_finite() {
            s += grid.centre(k) * c * grid.dx;
        }
    }
    2.0 / (length * length) * s
}

/// Eq. (5): c(x, n) for the step initial condition in [−L/2, L/2] with no-flux ends.
pub fn theory_profile(x: f64, n: f64, d: f64, length: f64) -> f64 {
    let mut c = 0.5;
    for j in 1..200 {
        let m = (2 * j - 1) as f64;
        let term = (-m * m * PI * PI * d * n / (length * length)).exp();
        if term < 1e-16 {
            break;
        }
        c += 2.0 / PI / m * term * (m * PI * x / length).sin();
    }
    c
}

/// Eq. (7): ⟨c⟩(n) = (8/π³) Σ (−1)^{j+1}/(2j−1)³ exp(−(2j−1)²π² D n/L²).
pub fn theory_mean(n: f64, d: f64, length: f64) -> f64 {
    let mut s = 0.0;
    for j in 1..400 {
        let m = (2 * j - 1) as f64;
        let sign = if j % 2 == 1 { 1.0 } else { -1.0 };
        s += sign / (m * m * m) * (-m * m * PI * PI * d * n / (length * length)).exp();
    }
    8.0 / PI.powi(3) * s
}

/// D from the linear small-Fourier-number law (eq. 8), ⟨c⟩ ≈ ¼ − 2Dn/L²:
/// D = −(L²/2) × slope of ⟨c⟩ against n (intercept free).
pub fn diffusion_linear(
    n: &[f64],
    mean_c: &[f64],
    length: f64,
) -> Result<(f64, f64, LineFit), FitError> {
    let f = linear_fit(n, mean_c)?;
    let k = -length * length / 2.0;
    Ok((k * f.slope, (k * f.slope_stderr).abs(), f))
}

/// D from a one-parameter fit of the full series to eq. (7) (argmin).
pub fn diffusion_eq7(n: &[f64], mean_c: &[f64], length: f64, d_max: f64) -> Result<Fit1, FitError> {
    fit_one_parameter(|n, d| theory_mean(n, d, length), n, mean_c, 0.0, d_max)
}

/// D and a free time origin n₀ from eq. (7), ⟨c⟩(n) = eq7(D, max(n − n₀, 0)),
/// over the points with n ≥ `n_from` (spec A.5: the spin-up revolution
/// distorts a fit pinned at ¼ at n = 0). The best D for a given n₀ is a
/// one-parameter fit; n₀ ∈ [`n0_lo`, `n0_hi`] minimises the residual of that
/// fit (both argmin Brent). The standard error of D is the one of the inner
/// fit at the optimum n₀ (conditional on n₀); n₀ is returned as found.
pub fn diffusion_eq7_free_origin(
    n: &[f64],
    mean_c: &[f64],
    length: f64,
    d_max: f64,
    n_from: f64,
    (n0_lo, n0_hi): (f64, f64),
) -> Result<(Fit1, f64), FitError> {
    let (x, y): (Vec<f64>, Vec<f64>) = n
        .iter()
        .zip(mean_c)
        .filter(|(n, c)| **n >= n_from && c.is_finite())
        .map(|(n, c)| (*n, *c))
        .unzip();
    let inner = |n0: f64| {
        fit_one_parameter(
            |n, d| theory_mean((n - n0).max(0.0), d, length),
            &x,
            &y,
            0.0,
            d_max,
        )
    };
    // the outer problem: n₀ ↦ rms of the best D at that n₀
    let n0 = minimise(
        |n0| inner(n0).map_or(f64::INFINITY, |f| f.rms),
        n0_lo,
        n0_hi,
    )?;
    Ok((inner(n0)?, n0))
}

/// Cells of size ≥ `cell` that fit in `extent`: ⌊extent/cell⌋, except that a
/// quotient within 10⁻⁹ (relative) of an integer counts as that integer — so
/// 2R/Δ = 11.999999999999998 (R/r̄ = 15, Δ = 2.5 r̄) gives 12 cells, not 11.
pub fn cell_count(extent: f64, cell: f64) -> usize {
    let q = extent / cell;
    let r = q.round();
    let n = if (q - r).abs() <= 1e-9 * r.abs().max(1.0) {
        r
    } else {
        q.floor()
    };
    n.max(1.0) as usize
}

/// A regular 2D grid (transverse plane), cells of `dx` starting at (`y0`, `z0`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Grid2 {
    pub a: Grid1,
    pub b: Grid1,
}

/// Entropy mixing index M (eqs. 11–12): Σ_ij S_ij / S_∞ with
/// S_ij = −V_ij [p ln p + q ln q] (p = black fraction in the cell, 0 ln 0 = 0)
/// and S_∞ = −V [p₀ ln p₀ + q₀ ln q₀]; cell volumes from separable fractional
/// volumes f_a·f_b (exact unless a particle covers a cell corner, always
/// summing to 1). M = 0 for a clean split, → 1 when every cell has p = p₀.
pub fn entropy_mixing_index(
    a: &[f64],
    b: &[f64],
    r: &[f64],
    black: &[bool],
    grid: &Grid2,
    shape: Shape,
) -> f64 {
    let (na, nb) = (grid.a.n, grid.b.n);
    let mut vb = vec![0.0; na * nb];
    let mut vt = vec![0.0; na * nb];
    let (mut total, mut total_black) = (0.0, 0.0);
    for k in 0..a.len() {
        let v = shape.measure(r[k]);
        total += v;
        if black[k] {
            total_black += v;
        }
        for (ia, fa) in grid.a.fractions(a[k], r[k], shape) {
            for (ib, fb) in grid.b.fractions(b[k], r[k], shape) {
                let w = fa * fb * v;
                if w == 0.0 {
                    continue;
                }
                vt[ia * nb + ib] += w;
                if black[k] {
                    vb[ia * nb + ib] += w;
                }
            }
        }
    }
    let h = |p: f64| {
        if p <= 0.0 || p >= 1.0 {
            0.0
        } else {
            -(p * p.ln() + (1.0 - p) * (1.0 - p).ln())
        }
    };
    let s: f64 = vt
        .iter()
        .zip(&vb)
        .map(|(t, bl)| if *t > 0.0 { t * h(bl / t) } else { 0.0 })
        .sum();
    let s_inf = total * h(total_black / total);
    if s_inf > 0.0 { s / s_inf } else { 0.0 }
}

/// S from M(n) ≈ 1 − exp(−S n) (argmin least squares over all points).
pub fn mixing_speed(n: &[f64], m: &[f64], s_max: f64) -> Result<Fit1, FitError> {
    fit_one_parameter(|n, s| 1.0 - (-s * n).exp(), n, m, 0.0, s_max)
}

/// S from M(n) = 1 − (1 − M₀) exp(−S n) with the measured M₀ = M(0) (spec
/// A.7: particles straddling the colour interface make M(0) > 0 on any grid).
pub fn mixing_speed_from(n: &[f64], m: &[f64], m0: f64, s_max: f64) -> Result<Fit1, FitError> {
    fit_one_parameter(|n, s| 1.0 - (1.0 - m0) * (-s * n).exp(), n, m, 0.0, s_max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_counts_round_near_integers_and_floor_otherwise() {
        // R/r̄ = 15 with Δ = 2.5 r̄: 2R/Δ is 11.999999999999998 in floating point
        let (r_mean, big_r) = (0.0025, 15.0 * 0.0025);
        assert!(2.0 * big_r / (2.5 * r_mean) < 12.0);
        assert_eq!(cell_count(2.0 * big_r, 2.5 * r_mean), 12);
        assert_eq!(cell_count(1.0, 0.3), 3);
        assert_eq!(cell_count(1.0, 0.26), 3);
        assert_eq!(cell_count(0.1, 1.0), 1);
    }

    #[test]
    fn eq7_with_a_free_origin_recovers_d_and_the_delay() {
        // a bed that starts mixing half a revolution late
        let (l, d, n0) = (1.0, 2e-3, 0.5);
        let n: Vec<f64> = (0..=40).map(|k| k as f64).collect();
        let c: Vec<f64> = n
            .iter()
            .map(|&n| theory_mean((n - n0).max(0.0), d, l))
            .collect();
        let (f, n0_fit) = diffusion_eq7_free_origin(&n, &c, l, 0.1, 1.0, (-2.0, 2.0)).unwrap();
        assert!((f.value - d).abs() < 1e-3 * d, "{f:?}");
        assert!((n0_fit - n0).abs() < 1e-3, "{n0_fit}");
        // the pinned fit over all n is biased by the delay
        let pinned = diffusion_eq7(&n, &c, l, 0.1).unwrap();
        assert!((pinned.value - d).abs() > 5e-3 * d, "{pinned:?}");
    }

    #[test]
    fn mixing_speed_with_the_measured_start() {
        let n: Vec<f64> = (0..=40).map(|k| k as f64).collect();
        let m: Vec<f64> = n.iter().map(|&n| 1.0 - 0.9 * (-0.2 * n).exp()).collect();
        let f = mixing_speed_from(&n, &m, m[0], 5.0).unwrap();
        assert!((f.value - 0.2).abs() < 1e-6 && f.rms < 1e-9, "{f:?}");
        // pinned at M(0) = 0 it is not
        assert!((mixing_speed(&n, &m, 5.0).unwrap().value - 0.2).abs() > 1e-3);
    }

    #[test]
    fn cell_of_finds_the_interval_and_rejects_outside_points() {
        let g = Grid1 {
            x0: -1.0,
            dx: 0.5,
            n: 4,
        };
        assert_eq!(g.cell_of(-1.0), Some(0));
        assert_eq!(g.cell_of(-0.51), Some(0));
        assert_eq!(g.cell_of(-0.5), Some(1));
        assert_eq!(g.cell_of(0.99), Some(3));
        assert_eq!(g.cell_of(1.0), None);
        assert_eq!(g.cell_of(-1.01), None);
        assert_eq!(g.cell_of(f64::NAN), None);
    }

    #[test]
    fn fractional_volumes_sum_to_one_and_match_limits() {
        assert_eq!(sphere_fraction_beyond(0.0, 1.0), 0.5);
        assert_eq!(disk_fraction_beyond(0.0, 2.0), 0.5);
        assert!(
            (sphere_fraction_beyond(1.0, 1.0)).abs() < 1e-15
                && (sphere_fraction_beyond(-1.0, 1.0) - 1.0).abs() < 1e-15
        );
        // cap of height H = r/2: π H²(3r − H)/3 over 4/3 π r³ = 5/32
        assert!((sphere_fraction_beyond(0.5, 1.0) - 5.0 / 32.0).abs() < 1e-15);
        let g = Grid1 {
            x0: -1.0,
            dx: 0.25,
            n: 8,
        };
        for shape in [Shape::Sphere, Shape::Disk] {
            for k in 0..200 {
                let x = -1.1 + k as f64 * 0.011;
                let f = g.fractions(x, 0.1, shape);
                assert!((f[0].1 + f[1].1 - 1.0).abs() < 1e-14, "{x} {f:?}");
            }
        }
        // a particle centred on a boundary is split in half
        let f = g.fractions(-0.5, 0.1, Shape::Sphere);
        assert!(
            (f[0].1 - 0.5).abs() < 1e-14 && (f[1].1 - 0.5).abs() < 1e-14,
            "{f:?}"
        );
    }

    #[test]
    fn theory_mean_is_a_quarter_at_start_and_matches_the_profile_moment() {
        assert!((theory_mean(0.0, 1.0, 1.0) - 0.25).abs() < 1e-6);
        // ⟨c⟩ = (2/L²) ∫ x c dx of eq (5) by quadrature
        let (d, n, l) = (2e-3, 30.0, 0.2);
        let m = 4000;
        let s: f64 = (0..m)
            .map(|k| {
                let x = -l / 2.0 + (k as f64 + 0.5) * l / m as f64;
                x * theory_profile(x, n, d, l) * l / m as f64
            })
            .sum();
        assert!((2.0 / (l * l) * s - theory_mean(n, d, l)).abs() < 1e-6);
        // small Fourier number: ¼ − 2Dn/L²
        assert!((theory_mean(1.0, 1e-6, 1.0) - (0.25 - 2e-6)).abs() < 1e-9);
    }

    /// 1D walkers in [−L/2, L/2] with reflecting ends, red on the right at n = 0.
    fn walkers(d: f64, l: f64, count: usize, revs: usize) -> (Vec<f64>, Vec<f64>, Grid1) {
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut uni = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut x: Vec<f64> = (0..count)
            .map(|k| -l / 2.0 + l * (k as f64 + 0.5) / count as f64)
            .collect();
        let red: Vec<bool> = x.iter().map(|&x| x >= 0.0).collect();
        let r = vec![1e-9; count];
        let grid = Grid1 {
            x0: -l / 2.0,
            dx: l / 32.0,
            n: 32,
        };
        let sub = 20; // sub-steps per revolution
        let sigma = (2.0 * d / sub as f64).sqrt();
        let (mut ns, mut cs) = (vec![], vec![]);
        for n in 0..=revs {
            if n > 0 {
                for _ in 0..sub {
                    for xi in x.iter_mut() {
                        let g = (-2.0 * uni().ln()).sqrt() * (2.0 * PI * uni()).cos();
                        *xi += sigma * g;
                        if *xi > l / 2.0 {
                            *xi = l - *xi;
                        }
                        if *xi < -l / 2.0 {
                            *xi = -l - *xi;
                        }
                    }
                }
            }
            let prof = concentration_profile(&x, &r, &red, &grid, Shape::Sphere);
            ns.push(n as f64);
            cs.push(mean_concentration(&prof, &grid, l));
        }
        (ns, cs, grid)
    }

    #[test]
    fn walkers_with_known_d_recover_d_by_both_estimators() {
        // spec §1.7: ±3 % with ≥ 10⁴ walkers
        let (d, l) = (2e-5, 0.2);
        let (n, c, _) = walkers(d, l, 20_000, 40);
        let (dl, _, lf) = diffusion_linear(&n[1..], &c[1..], l).unwrap();
        assert!((dl / d - 1.0).abs() < 0.03, "linear D {dl} vs {d}");
        assert!(lf.r2 > 0.98);
        let f = diffusion_eq7(&n, &c, l, 1e-2).unwrap();
        assert!((f.value / d - 1.0).abs() < 0.03, "eq7 D {} vs {d}", f.value);
        // at a large Fourier number only eq (7) still works
        let d2 = 2e-4;
        let (n, c, _) = walkers(d2, l, 20_000, 40);
        let f = diffusion_eq7(&n, &c, l, 1e-2).unwrap();
        assert!(
            (f.value / d2 - 1.0).abs() < 0.03,
            "eq7 D {} vs {d2}",
            f.value
        );
    }

    #[test]
    fn entropy_index_zero_for_split_and_near_one_for_random() {
        let mut state = 99u64;
        let mut uni = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 20_000;
        let r = vec![0.004; n];
        let a: Vec<f64> = (0..n).map(|_| -0.1 + 0.2 * uni()).collect();
        let b: Vec<f64> = (0..n).map(|_| -0.1 + 0.2 * uni()).collect();
        let g = Grid1 {
            x0: -0.1,
            dx: 0.025,
            n: 8,
        };
        let grid = Grid2 { a: g, b: g };
        // split at a cell boundary: every cell pure, except that particles straddling
        // the boundary are shared; use the boundary at 0 with no particle across it
        let keep: Vec<usize> = (0..n).filter(|&k| a[k].abs() > 0.004).collect();
        let (a2, b2, r2): (Vec<f64>, Vec<f64>, Vec<f64>) = (
            keep.iter().map(|&k| a[k]).collect(),
            keep.iter().map(|&k| b[k]).collect(),
            keep.iter().map(|&k| r[k]).collect(),
        );
        let split: Vec<bool> = a2.iter().map(|&y| y >= 0.0).collect();
        let m0 = entropy_mixing_index(&a2, &b2, &r2, &split, &grid, Shape::Sphere);
        assert!(m0.abs() < 1e-12, "split M = {m0}");
        let random: Vec<bool> = (0..n).map(|_| uni() < 0.5).collect();
        let m1 = entropy_mixing_index(&a, &b, &r, &random, &grid, Shape::Sphere);
        assert!(m1 > 0.99 && m1 <= 1.0 + 1e-12, "random M = {m1}");
    }

    #[test]
    fn mixing_speed_fit() {
        let n: Vec<f64> = (0..=40).map(|k| k as f64 * 0.25).collect();
        let m: Vec<f64> = n.iter().map(|n| 1.0 - (-0.35 * n).exp()).collect();
        let f = mixing_speed(&n, &m, 10.0).unwrap();
        assert!((f.value - 0.35).abs() < 1e-6, "{f:?}");
    }
}
