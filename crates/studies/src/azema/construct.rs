//! The homogeneity construction of spec C.1 (eqs 1–2): which disks of a
//! dense packing become rounded-cap rectangles, for a fraction α and a
//! target Lacey parameter M*.
//!
//! - *Homogeneous* (M = 0): `n_b` horizontal bands of thickness H/n_b, with
//!   N_α/n_b hosts drawn at random among the disks of each band.
//! - *Segregated* (M = 1): the N_α disks nearest the mid-height, i.e. one
//!   central band of thickness ε ≈ α_A H holding only rcr (CHOICE).
//! - *Intermediate*: a central band of thickness H′ split into n_b
//!   sub-bands with N_α/n_b hosts each. Eq (2) (H′ = H − M*(H − ε)) gives
//!   H′ only to first order: the band's variance is ∝ H′², not H′. We start
//!   from H′² = H² − M*(H² − ε²) (uniform bands) and bisect H′ on the sign
//!   of M − M* after every draw, redrawing until |M − M*| < tolerance.
//!
//! M = (S_r² − S²)/(S_r² − S₀²) with S² the variance of the hosts' heights,
//! S_r² the mean over realisations of the homogeneous construction and S₀²
//! that of the segregated one (M = 0 homogeneous, 1 segregated; spec C.1).

use dem::rng::Rng;

/// What the construction chose.
#[derive(Clone, Debug, PartialEq)]
pub struct Chosen {
    /// Indices (into the given heights) of the rcr hosts, sorted.
    pub hosts: Vec<usize>,
    /// The Lacey parameter of the hosts' heights.
    pub m: f64,
    /// Draws it took.
    pub draws: u64,
}

/// Why the construction failed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConstructError {
    #[error(
        "M* = {m_star} was not reached for α = {alpha} within {draws} draws (closest M = {closest:.4}, tolerance {tolerance})"
    )]
    Unreached {
        m_star: f64,
        alpha: f64,
        draws: u64,
        closest: f64,
        tolerance: f64,
    },
    #[error("M* = {m_star} is not reachable for α = {alpha}: {why}")]
    Unreachable {
        m_star: f64,
        alpha: f64,
        why: &'static str,
    },
}

fn variance(y: &[f64], hosts: &[usize]) -> f64 {
    let n = hosts.len() as f64;
    let mean = hosts.iter().map(|&k| y[k]).sum::<f64>() / n;
    hosts.iter().map(|&k| (y[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)
}

/// `count` hosts in `n_b` bands of [lo, hi) (heights `y`), drawn at random
/// in each band; a band short of disks gives all it has and the rest come
/// from the unchosen disks nearest to it.
fn banded(y: &[f64], count: usize, n_b: usize, lo: f64, hi: f64, rng: &mut Rng) -> Vec<usize> {
    let width = (hi - lo) / n_b as f64;
    let mut chosen = vec![false; y.len()];
    let mut hosts = Vec::with_capacity(count);
    for b in 0..n_b {
        // quotas differ by at most one; the larger ones go to the first bands
        let quota = count / n_b + usize::from(b < count % n_b);
        let (b0, b1) = (lo + width * b as f64, lo + width * (b + 1) as f64);
        let mut pool: Vec<usize> = (0..y.len())
            .filter(|&k| !chosen[k] && y[k] >= b0 && (y[k] < b1 || (b == n_b - 1 && y[k] <= b1)))
            .collect();
        // partial Fisher–Yates: `quota` random members of the band
        let take = quota.min(pool.len());
        for a in 0..take {
            let r = a + (rng.uniform() * (pool.len() - a) as f64) as usize;
            let last = pool.len() - 1;
            pool.swap(a, r.min(last));
            chosen[pool[a]] = true;
            hosts.push(pool[a]);
        }
        if take < quota {
            let mid = 0.5 * (b0 + b1);
            let mut rest: Vec<usize> = (0..y.len()).filter(|&k| !chosen[k]).collect();
            rest.sort_by(|&a, &c| (y[a] - mid).abs().total_cmp(&(y[c] - mid).abs()));
            for &k in rest.iter().take(quota - take) {
                chosen[k] = true;
                hosts.push(k);
            }
        }
    }
    hosts.sort_unstable();
    hosts
}

/// The segregated construction: the `count` disks nearest the mid-height.
fn segregated(y: &[f64], count: usize, mid: f64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..y.len()).collect();
    order.sort_by(|&a, &c| {
        (y[a] - mid)
            .abs()
            .total_cmp(&(y[c] - mid).abs())
            .then(a.cmp(&c))
    });
    let mut hosts: Vec<usize> = order.into_iter().take(count).collect();
    hosts.sort_unstable();
    hosts
}

/// Settings of [`choose_hosts`].
#[derive(Copy, Clone, Debug)]
pub struct Construction {
    pub alpha: f64,
    pub m_star: f64,
    pub n_bands: usize,
    pub tolerance: f64,
    pub max_draws: u64,
    pub realisations: u64,
}

/// The rcr hosts among disks at heights `y` in a box of height `h` (from
/// y = 0), per spec C.1. α = 0 or 1 needs M* = 0 (no mixture to arrange);
/// M is then reported as NaN.
pub fn choose_hosts(
    y: &[f64],
    h: f64,
    c: &Construction,
    rng: &mut Rng,
) -> Result<Chosen, ConstructError> {
    let n = y.len();
    let count = (c.alpha * n as f64).round() as usize;
    if count == 0 || count == n {
        if c.m_star != 0.0 {
            return Err(ConstructError::Unreachable {
                m_star: c.m_star,
                alpha: c.alpha,
                why: "with only one kind of particle there is no mixture to arrange (use M* = 0)",
            });
        }
        return Ok(Chosen {
            hosts: (0..count).collect(),
            m: f64::NAN,
            draws: 0,
        });
    }
    if count < 2 || n - count < 2 {
        return Err(ConstructError::Unreachable {
            m_star: c.m_star,
            alpha: c.alpha,
            why: "fewer than two particles of one kind: their height variance is undefined",
        });
    }
    let n_b = c.n_bands.max(1);
    let seg = segregated(y, count, 0.5 * h);
    let s0 = variance(y, &seg);
    let sr = (0..c.realisations)
        .map(|_| variance(y, &banded(y, count, n_b, 0.0, h, rng)))
        .sum::<f64>()
        / c.realisations as f64;
    if sr - s0 <= 0.0 {
        return Err(ConstructError::Unreachable {
            m_star: c.m_star,
            alpha: c.alpha,
            why: "the segregated and homogeneous constructions have the same height variance",
        });
    }
    let lacey = |hosts: &[usize]| (sr - variance(y, hosts)) / (sr - s0);
    // the segregated band's thickness ε: the hosts' extent
    let eps = seg.iter().map(|&k| y[k]).fold(f64::NEG_INFINITY, f64::max)
        - seg.iter().map(|&k| y[k]).fold(f64::INFINITY, f64::min);
    let mut band = (h * h - c.m_star * (h * h - eps * eps))
        .max(eps * eps)
        .sqrt();
    let (mut lo, mut hi) = (eps, h);
    let mut closest = f64::NAN;
    for draw in 1..=c.max_draws {
        let hosts = if c.m_star >= 1.0 {
            seg.clone()
        } else {
            let (lo, hi) = (0.5 * (h - band), 0.5 * (h + band));
            banded(y, count, n_b, lo, hi, rng)
        };
        let m = lacey(&hosts);
        if closest.is_nan() || (m - c.m_star).abs() < (closest - c.m_star).abs() {
            closest = m;
        }
        if (m - c.m_star).abs() < c.tolerance {
            return Ok(Chosen {
                hosts,
                m,
                draws: draw,
            });
        }
        // too segregated (M > M*): widen the band, and the reverse, by
        // bisection (M falls as the band widens, up to the draws' noise);
        // a bracket that has closed opens again around the last band
        if m > c.m_star {
            lo = band;
        } else {
            hi = band;
        }
        if hi - lo < 1e-9 * h {
            (lo, hi) = ((band - 0.05 * h).max(eps), (band + 0.05 * h).min(h));
        }
        band = 0.5 * (lo + hi);
    }
    Err(ConstructError::Unreached {
        m_star: c.m_star,
        alpha: c.alpha,
        draws: c.max_draws,
        closest,
        tolerance: c.tolerance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn heights(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Rng::new(seed);
        (0..n).map(|_| rng.uniform()).collect()
    }

    fn settings(alpha: f64, m_star: f64) -> Construction {
        Construction {
            alpha,
            m_star,
            n_bands: 10,
            tolerance: 0.01,
            max_draws: 20000,
            realisations: 200,
        }
    }

    #[test]
    fn reaches_every_target_within_the_tolerance() {
        let y = heights(1500, 1);
        for alpha in [0.1, 0.5, 0.9] {
            for m_star in [0.0, 0.3, 0.6, 0.9, 0.97, 1.0] {
                let mut rng = Rng::new(2);
                let c = choose_hosts(&y, 1.0, &settings(alpha, m_star), &mut rng).unwrap();
                assert!(
                    (c.m - m_star).abs() < 0.01,
                    "α {alpha} M* {m_star}: M {}",
                    c.m
                );
                assert_eq!(c.hosts.len(), (alpha * 1500.0).round() as usize);
                let mut h = c.hosts.clone();
                h.dedup();
                assert_eq!(h.len(), c.hosts.len(), "a host chosen twice");
            }
        }
    }

    #[test]
    fn segregated_hosts_fill_one_central_band() {
        let y = heights(1000, 3);
        let mut rng = Rng::new(4);
        let c = choose_hosts(&y, 1.0, &settings(0.5, 1.0), &mut rng).unwrap();
        assert_eq!(c.m, 1.0);
        let band: Vec<f64> = c.hosts.iter().map(|&k| y[k]).collect();
        let (lo, hi) = (
            band.iter().cloned().fold(f64::INFINITY, f64::min),
            band.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        );
        // only hosts inside the band, about α of the height thick
        assert!(
            y.iter()
                .enumerate()
                .all(|(k, &v)| v < lo || v > hi || c.hosts.contains(&k))
        );
        assert!((hi - lo - 0.5).abs() < 0.05, "band {lo}..{hi}");
    }

    #[test]
    fn one_kind_only_needs_m_star_zero() {
        let y = heights(100, 5);
        let mut rng = Rng::new(6);
        let all = choose_hosts(&y, 1.0, &settings(1.0, 0.0), &mut rng).unwrap();
        assert_eq!(all.hosts.len(), 100);
        assert!(all.m.is_nan());
        let e = choose_hosts(&y, 1.0, &settings(0.0, 0.5), &mut rng).unwrap_err();
        assert!(matches!(e, ConstructError::Unreachable { .. }), "{e}");
        // too few draws to hit a tight tolerance: the closest M is named
        let mut s = settings(0.5, 0.5);
        s.tolerance = 1e-9;
        s.max_draws = 3;
        let e = choose_hosts(&y, 1.0, &s, &mut rng).unwrap_err();
        assert!(e.to_string().contains("closest M"), "{e}");
    }
}
