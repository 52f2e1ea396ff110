//! Initial packings: size distributions, random non-overlapping insertion and
//! jittered lattices in a region, and settling under gravity.

use crate::checkpoint::Checkpointer;
use crate::driver::Driver;
use crate::error::DemError;
use crate::math::Dim;
use crate::rng::Rng;
use crate::world::World;

/// Particle radius distribution.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum SizeDistribution {
    Mono {
        radius: f64,
    },
    /// Lognormal in r with the given mean and std/mean, truncated to
    /// [r_min, r_max] by rejection.
    TruncatedLognormal {
        mean: f64,
        std_over_mean: f64,
        r_min: f64,
        r_max: f64,
    },
    /// Equal volume (3D) or area (2D) in every size class: number density
    /// ∝ r^−D on [r_min, r_max] (inverse-CDF sampling).
    UniformByVolume {
        r_min: f64,
        r_max: f64,
    },
}

impl SizeDistribution {
    /// Kiln distribution of spec A.1: std/mean = 0.04, r_max/r_min = 1.4,
    /// truncation symmetric in log about the median.
    pub fn kiln(mean: f64, std_over_mean: f64, ratio: f64) -> Self {
        let s2 = (1.0 + std_over_mean * std_over_mean).ln();
        let median = mean * (-0.5 * s2).exp();
        SizeDistribution::TruncatedLognormal {
            mean,
            std_over_mean,
            r_min: median / ratio.sqrt(),
            r_max: median * ratio.sqrt(),
        }
    }

    pub fn r_min(&self) -> f64 {
        match *self {
            SizeDistribution::Mono { radius } => radius,
            SizeDistribution::TruncatedLognormal { r_min, .. } => r_min,
            SizeDistribution::UniformByVolume { r_min, .. } => r_min,
        }
    }

    pub fn r_max(&self) -> f64 {
        match *self {
            SizeDistribution::Mono { radius } => radius,
            SizeDistribution::TruncatedLognormal { r_max, .. } => r_max,
            SizeDistribution::UniformByVolume { r_max, .. } => r_max,
        }
    }

    pub fn sample(&self, rng: &mut Rng, dim: usize) -> f64 {
        match *self {
            SizeDistribution::Mono { radius } => radius,
            SizeDistribution::TruncatedLognormal {
                mean,
                std_over_mean,
                r_min,
                r_max,
            } => {
                let s2 = (1.0 + std_over_mean * std_over_mean).ln();
                let mu = mean.ln() - 0.5 * s2;
                let s = s2.sqrt();
                loop {
                    let r = (mu + s * rng.normal()).exp();
                    if r >= r_min && r <= r_max {
                        return r;
                    }
                }
            }
            SizeDistribution::UniformByVolume { r_min, r_max } => {
                let u = rng.uniform();
                if dim == 2 {
                    // n(r) ∝ r^-2: r = 1/(1/rmin − u (1/rmin − 1/rmax))
                    1.0 / (1.0 / r_min - u * (1.0 / r_min - 1.0 / r_max))
                } else {
                    // n(r) ∝ r^-3: r^-2 uniform between rmin^-2 and rmax^-2
                    let a = r_min.powi(-2);
                    let b = r_max.powi(-2);
                    (a - u * (a - b)).powf(-0.5)
                }
            }
        }
    }
}

/// A region to fill.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Region {
    /// Axis-aligned box (2D: z ignored).
    Box { lo: [f64; 3], hi: [f64; 3] },
    /// Cylinder along a coordinate axis (`axis` = 0, 1, 2) with `center` on the
    /// axis, from `lo` to `hi` along it; optionally only the part with the
    /// vertical coordinate (z in 3D, y in 2D) below `max_height`. In 2D it is
    /// the disk of `radius` about `center` (axis ignored).
    Cylinder {
        center: [f64; 3],
        axis: usize,
        radius: f64,
        lo: f64,
        hi: f64,
        max_height: f64,
    },
}

impl Region {
    /// Does a particle of radius `r` at `p` lie inside with clearance `r`?
    pub fn contains(&self, p: [f64; 3], r: f64, dim: usize) -> bool {
        match *self {
            Region::Box { lo, hi } => (0..dim).all(|k| p[k] - r >= lo[k] && p[k] + r <= hi[k]),
            Region::Cylinder {
                center,
                axis,
                radius,
                lo,
                hi,
                max_height,
            } => {
                let vert = dim - 1;
                if p[vert] + r > max_height {
                    return false;
                }
                if dim == 2 {
                    let d2 = (p[0] - center[0]).powi(2) + (p[1] - center[1]).powi(2);
                    return d2.sqrt() + r <= radius;
                }
                let mut d2 = 0.0;
                for k in 0..3 {
                    if k != axis {
                        d2 += (p[k] - center[k]).powi(2);
                    }
                }
                d2.sqrt() + r <= radius && p[axis] - r >= lo && p[axis] + r <= hi
            }
        }
    }

    /// Bounding box (lo, hi).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match *self {
            Region::Box { lo, hi } => (lo, hi),
            Region::Cylinder {
                center,
                axis,
                radius,
                lo,
                hi,
                ..
            } => {
                let mut l = [center[0] - radius, center[1] - radius, center[2] - radius];
                let mut h = [center[0] + radius, center[1] + radius, center[2] + radius];
                // along the axis (3D); a 2D disk region leaves lo/hi infinite
                if lo.is_finite() && hi.is_finite() {
                    l[axis] = lo;
                    h[axis] = hi;
                }
                (l, h)
            }
        }
    }
}

/// Random sequential insertion of up to `count` non-overlapping spheres or
/// disks into `region`; gives up after `max_attempts` consecutive failures.
/// Returns (centre, radius) pairs; may return fewer than `count`.
pub fn random_insertion(
    region: &Region,
    dist: &SizeDistribution,
    count: usize,
    dim: usize,
    rng: &mut Rng,
    max_attempts: usize,
) -> Vec<([f64; 3], f64)> {
    let (lo, hi) = region.bounds();
    let cell = 2.0 * dist.r_max();
    let dims: Vec<usize> = (0..3)
        .map(|k| {
            if k < dim {
                (((hi[k] - lo[k]) / cell).ceil() as usize).max(1)
            } else {
                1
            }
        })
        .collect();
    let mut grid: Vec<Vec<u32>> = vec![vec![]; dims[0] * dims[1] * dims[2]];
    let cell_of = |p: &[f64; 3]| -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..dim {
            c[k] = (((p[k] - lo[k]) / cell).max(0.0) as usize).min(dims[k] - 1);
        }
        c
    };
    let mut out: Vec<([f64; 3], f64)> = Vec::with_capacity(count);
    let mut fails = 0;
    while out.len() < count && fails < max_attempts {
        let r = dist.sample(rng, dim);
        let mut p = [0.0; 3];
        for k in 0..dim {
            p[k] = rng.range(lo[k] + r, hi[k] - r);
        }
        if !region.contains(p, r, dim) {
            fails += 1;
            continue;
        }
        let c = cell_of(&p);
        let mut ok = true;
        'scan: for z in c[2].saturating_sub(1)..=(c[2] + 1).min(dims[2] - 1) {
            for y in c[1].saturating_sub(1)..=(c[1] + 1).min(dims[1] - 1) {
                for x in c[0].saturating_sub(1)..=(c[0] + 1).min(dims[0] - 1) {
                    for &q in &grid[(z * dims[1] + y) * dims[0] + x] {
                        let (pq, rq) = out[q as usize];
                        let d2: f64 = (0..dim).map(|k| (p[k] - pq[k]).powi(2)).sum();
                        if d2 < (r + rq) * (r + rq) {
                            ok = false;
                            break 'scan;
                        }
                    }
                }
            }
        }
        if !ok {
            fails += 1;
            continue;
        }
        fails = 0;
        grid[(c[2] * dims[1] + c[1]) * dims[0] + c[0]].push(out.len() as u32);
        out.push((p, r));
    }
    out
}

/// Jittered cubic (square in 2D) lattice of spacing `spacing` inside `region`,
/// filled bottom-up (lowest vertical coordinate first) until `count` sites are
/// taken. Each site is displaced by up to `jitter` per axis; radii are drawn
/// from `dist` (spacing must exceed 2 r_max + 2 jitter to stay overlap-free).
pub fn jittered_lattice(
    region: &Region,
    dist: &SizeDistribution,
    count: usize,
    dim: usize,
    spacing: f64,
    jitter: f64,
    rng: &mut Rng,
) -> Vec<([f64; 3], f64)> {
    let (lo, hi) = region.bounds();
    let n: Vec<usize> = (0..3)
        .map(|k| {
            if k < dim {
                ((hi[k] - lo[k]) / spacing).floor() as usize
            } else {
                1
            }
        })
        .collect();
    let vert = dim - 1;
    let rmax = dist.r_max();
    let mut sites = vec![];
    // vertical coordinate outermost: bottom layers first
    let order: Vec<usize> = if dim == 3 { vec![2, 1, 0] } else { vec![1, 0] };
    let _ = vert;
    let mut idx = [0usize; 3];
    let total: usize = n.iter().product();
    for flat in 0..total {
        let mut rest = flat;
        for &k in order.iter().rev() {
            idx[k] = rest % n[k].max(1);
            rest /= n[k].max(1);
        }
        let mut p = [0.0; 3];
        for k in 0..dim {
            p[k] = lo[k] + spacing * (idx[k] as f64 + 0.5);
        }
        if region.contains(p, rmax + jitter, dim) {
            sites.push(p);
        }
        if sites.len() >= count {
            break;
        }
    }
    sites
        .into_iter()
        .map(|mut p| {
            for c in p.iter_mut().take(dim) {
                *c += rng.range(-jitter, jitter);
            }
            (p, dist.sample(rng, dim))
        })
        .collect()
}

/// A gas for a periodic cell: `count` radii drawn from `dist`, placed on the
/// sites of a square (cubic) lattice in random order, each jittered inside
/// its site. The cell is a square (cube) sized so that the particles fill
/// the fraction `fraction` of it, or larger when the lattice needs more room
/// (sites at least 2 r_max + 10 % apart). Returns the cell's side lengths and
/// the (centre, radius) pairs, all inside `[0, L)`.
pub fn periodic_gas(
    dist: &SizeDistribution,
    count: usize,
    dim: usize,
    fraction: f64,
    rng: &mut Rng,
) -> ([f64; 3], Vec<([f64; 3], f64)>) {
    let radii: Vec<f64> = (0..count).map(|_| dist.sample(rng, dim)).collect();
    let volume: f64 = radii
        .iter()
        .map(|&r| {
            if dim == 2 {
                std::f64::consts::PI * r * r
            } else {
                4.0 / 3.0 * std::f64::consts::PI * r * r * r
            }
        })
        .sum();
    let per_axis = (count as f64).powf(1.0 / dim as f64).ceil().max(1.0) as usize;
    let side_for_fraction = (volume / fraction.clamp(1e-6, 1.0)).powf(1.0 / dim as f64);
    let rmax = radii.iter().cloned().fold(0.0, f64::max);
    let side = side_for_fraction.max(per_axis as f64 * 2.2 * rmax);
    let spacing = side / per_axis as f64;
    let sites = per_axis.pow(dim as u32);
    // a random choice of `count` sites (Fisher–Yates on the site indices)
    let mut order: Vec<usize> = (0..sites).collect();
    for k in (1..sites).rev() {
        let j = (rng.next_u64() % (k as u64 + 1)) as usize;
        order.swap(k, j);
    }
    let mut out = Vec::with_capacity(count);
    for (&site, &r) in order.iter().zip(&radii) {
        let mut p = [0.0; 3];
        let mut rest = site;
        for c in p.iter_mut().take(dim) {
            let i = rest % per_axis;
            rest /= per_axis;
            let room = 0.5 * spacing - r;
            *c = spacing * (i as f64 + 0.5) + rng.range(-0.9 * room, 0.9 * room);
        }
        out.push((p, r));
    }
    let mut lengths = [0.0; 3];
    for l in lengths.iter_mut().take(dim) {
        *l = side;
    }
    (lengths, out)
}

/// Settling criterion: stop when E_kin < `ke_per_particle` · N and every
/// speed < `max_speed`, checked every `check_every` steps, for at most `max_time`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Settle {
    pub ke_per_particle: f64,
    pub max_speed: f64,
    pub check_every: u64,
    pub max_time: f64,
}

/// Run until the settling criterion holds (through the driver's stop
/// condition). Returns the simulated time used and whether the criterion was
/// met (false: `max_time` ran out).
pub fn settle<D: Dim>(world: &mut World<D>, s: &Settle) -> Result<(f64, bool), DemError> {
    let t0 = world.time();
    settle_resumable(world, s, t0, None, None)
}

/// [`settle`] with checkpoints, or resumed from one: `t0` is the time the
/// settling began (recorded with the checkpoint, since `max_time` counts from
/// it) and `resume_after` the run step the checkpoint was taken after (the
/// world restored from it).
pub fn settle_resumable<D: Dim>(
    world: &mut World<D>,
    s: &Settle,
    t0: f64,
    checkpoints: Option<&mut dyn Checkpointer<D>>,
    resume_after: Option<u64>,
) -> Result<(f64, bool), DemError> {
    let n = world.len().max(1) as f64;
    let mut met = false;
    let mut d = Driver::new().stop_when(s.check_every, |w| {
        met = w.kinetic_energy() < s.ke_per_particle * n && w.max_speed() < s.max_speed;
        met || w.time() - t0 >= s.max_time
    });
    if let Some(c) = checkpoints {
        d = d.checkpoints(c);
    }
    if let Some(k) = resume_after {
        d = d.resume_after(k);
    }
    d.run(world, None)?;
    drop(d);
    Ok((world.time() - t0, met))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kiln_truncation_matches_spec() {
        // spec A.1: r_min = 0.845 r̄, r_max = 1.183 r̄
        match SizeDistribution::kiln(1.0, 0.04, 1.4) {
            SizeDistribution::TruncatedLognormal { r_min, r_max, .. } => {
                assert!(
                    (r_min - 0.845).abs() < 1e-3 && (r_max - 1.183).abs() < 1e-3,
                    "{r_min} {r_max}"
                );
            }
            _ => unreachable!(),
        }
    }

    #[test]
    fn lognormal_mean_and_std() {
        let d = SizeDistribution::kiln(2.0, 0.04, 1.4);
        let mut rng = Rng::new(1);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| d.sample(&mut rng, 3)).collect();
        let m = xs.iter().sum::<f64>() / n as f64;
        let sd = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((m / 2.0 - 1.0).abs() < 1e-3, "{m}");
        assert!((sd / m / 0.04 - 1.0).abs() < 0.02, "{}", sd / m);
    }

    #[test]
    fn uniform_by_volume_has_equal_volume_per_class() {
        // 2D: d in [dmin, 2 dmin] with equal area per class: <d> = 2 ln2 dmin (spec C.1)
        let d = SizeDistribution::UniformByVolume {
            r_min: 1.0,
            r_max: 2.0,
        };
        let mut rng = Rng::new(3);
        let n = 200_000;
        let mean = (0..n).map(|_| d.sample(&mut rng, 2)).sum::<f64>() / n as f64;
        assert!((mean - 2.0 * 2f64.ln()).abs() < 3e-3, "{mean}");
        // 3D: volume in the lower and upper half of the r range (by r^-2 quantiles) is equal
        let mut lo = 0.0;
        let mut hi = 0.0;
        for _ in 0..n {
            let r = d.sample(&mut rng, 3);
            if r < 1.5 {
                lo += r.powi(3)
            } else {
                hi += r.powi(3)
            }
        }
        // volume ∝ ∫ r^-3 r^3 dr: equal per unit r, so the halves are equal
        assert!((lo / hi - 1.0).abs() < 0.02, "{}", lo / hi);
    }

    #[test]
    fn insertion_is_overlap_free_and_inside() {
        let reg = Region::Cylinder {
            center: [0.0; 3],
            axis: 0,
            radius: 0.04,
            lo: 0.0,
            hi: 0.08,
            max_height: 0.0,
        };
        let d = SizeDistribution::Mono { radius: 0.002 };
        let mut rng = Rng::new(5);
        let ps = random_insertion(&reg, &d, 500, 3, &mut rng, 10_000);
        assert_eq!(ps.len(), 500);
        for (a, (pa, ra)) in ps.iter().enumerate() {
            assert!(reg.contains(*pa, *ra, 3));
            for (pb, rb) in &ps[a + 1..] {
                let d2: f64 = (0..3).map(|k| (pa[k] - pb[k]).powi(2)).sum();
                assert!(d2 >= (ra + rb).powi(2));
            }
        }
    }
}
