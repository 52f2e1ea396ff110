//! The drift pass's arithmetic: the half kicks and the drift of a chunk of
//! particles, over their components laid flat.
//!
//! Every component gets the operations of the vector form, on the same
//! operands in the same order: `v += (F·(1/m) + g)·(Δt/2)` (twice when the
//! previous step's second half kick is pending), `ω += T·((1/I)·(Δt/2))`,
//! `x += v Δt`, and d² = Σ_e (x_e − x_ref,e)² summed in component order. So
//! the bits are those of the per-particle vector loop. Laid flat, four
//! particles' components fill whole registers (three AVX2 registers for
//! four 3D positions) where the vector form used a pair and a single per
//! vector, and the loop keeps no bounds checks or loop-invariant branches
//! inside it. Measured in BENCHMARKS.md ("The drift over flat components").

use crate::math::Vector;

/// Particles per group of the flat loop.
const GROUP: usize = 4;

/// The step's constants of the drift.
pub(super) struct Drift {
    pub dt: f64,
    /// Δt/2.
    pub half: f64,
    /// Gravity, by component, repeated for each particle of a group
    /// (component e of particle k at k·D + e).
    pub g: [f64; 3 * GROUP],
    /// A periodic cell's velocity gradient (diagonal), and its stretch
    /// since the list build, repeated as `g`: `x += (v + G x) Δt`, and the
    /// displacement is measured from the reference position stretched
    /// with the cell.
    pub grad: [f64; 3 * GROUP],
    pub scale: [f64; 3 * GROUP],
}

impl Drift {
    /// The constants of a step of `dt` in `dim` dimensions (`grad`,
    /// `scale`: by axis).
    pub fn new(dt: f64, dim: usize, g: [f64; 3], grad: [f64; 3], scale: [f64; 3]) -> Self {
        let spread = |a: [f64; 3]| std::array::from_fn(|q| a[q % dim]);
        Drift {
            dt,
            half: 0.5 * dt,
            g: spread(g),
            grad: spread(grad),
            scale: spread(scale),
        }
    }
}

/// Kick and drift the particles of one chunk (`PENDING`: the previous
/// step's second half kick first; `AFFINE`: a deforming periodic cell).
/// Returns the largest squared displacement since the list build and the
/// first particle (offset in the chunk) whose position is not finite.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn drift_chunk<V: Vector, A: Vector, const PENDING: bool, const AFFINE: bool>(
    c: &Drift,
    x: &mut [V],
    v: &mut [V],
    w: &mut [A],
    f: &[V],
    t: &[A],
    inv_m: &[f64],
    inv_i: &[f64],
    x_ref: &[V],
) -> (f64, Option<usize>) {
    let n = x.len();
    let (x, v, f, x_ref) = (V::flat_mut(x), V::flat_mut(v), V::flat(f), V::flat(x_ref));
    let (w, t) = (A::flat_mut(w), A::flat(t));
    assert!(
        v.len() == n * V::N
            && f.len() == n * V::N
            && x_ref.len() == n * V::N
            && w.len() == n * A::N
            && t.len() == n * A::N
            && inv_m.len() == n
            && inv_i.len() == n
    );
    let mut out = (0.0f64, None);
    // groups of GROUP particles, then the rest one by one
    let mut p = 0;
    while p + GROUP <= n {
        group::<V, A, PENDING, AFFINE, GROUP>(c, x, v, w, f, t, inv_m, inv_i, x_ref, p, &mut out);
        p += GROUP;
    }
    while p < n {
        group::<V, A, PENDING, AFFINE, 1>(c, x, v, w, f, t, inv_m, inv_i, x_ref, p, &mut out);
        p += 1;
    }
    out
}

/// [`drift_chunk`] with its switches chosen at run time (inlined into the
/// caller's frame, so into its AVX2 build: see `crate::isa::best`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn drift_chunk_with<V: Vector, A: Vector>(
    pending: bool,
    affine: bool,
    c: &Drift,
    x: &mut [V],
    v: &mut [V],
    w: &mut [A],
    f: &[V],
    t: &[A],
    inv_m: &[f64],
    inv_i: &[f64],
    x_ref: &[V],
) -> (f64, Option<usize>) {
    match (pending, affine) {
        (true, false) => drift_chunk::<V, A, true, false>(c, x, v, w, f, t, inv_m, inv_i, x_ref),
        (false, false) => drift_chunk::<V, A, false, false>(c, x, v, w, f, t, inv_m, inv_i, x_ref),
        (true, true) => drift_chunk::<V, A, true, true>(c, x, v, w, f, t, inv_m, inv_i, x_ref),
        (false, true) => drift_chunk::<V, A, false, true>(c, x, v, w, f, t, inv_m, inv_i, x_ref),
    }
}

/// `P` particles from `p0` (`P` ≤ [`GROUP`]) of the chunk's flat arrays;
/// `out`: the chunk's largest d² so far and its first non-finite particle.
/// The arrays come as separate arguments, so the compiler knows they do
/// not overlap and packs the components (held in a struct, they stayed
/// scalar).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn group<V: Vector, A: Vector, const PENDING: bool, const AFFINE: bool, const P: usize>(
    c: &Drift,
    x: &mut [f64],
    v: &mut [f64],
    w: &mut [f64],
    f: &[f64],
    t: &[f64],
    inv_m: &[f64],
    inv_i: &[f64],
    x_ref: &[f64],
    p0: usize,
    out: &mut (f64, Option<usize>),
) {
    let (nv, na) = (V::N, A::N);
    // the group's slices, of constant length: the loops below index them
    // unchecked
    let (x, v) = (&mut x[p0 * nv..][..P * nv], &mut v[p0 * nv..][..P * nv]);
    let (f, x_ref) = (&f[p0 * nv..][..P * nv], &x_ref[p0 * nv..][..P * nv]);
    let (w, t) = (&mut w[p0 * na..][..P * na], &t[p0 * na..][..P * na]);
    let (inv_m, inv_i) = (&inv_m[p0..][..P], &inv_i[p0..][..P]);
    // the per-particle factors and the per-component constants spread
    // over the group's components, so that the loops below are plain
    // element-wise loops over whole registers
    let (mut m, mut turn) = ([0.0f64; 3 * GROUP], [0.0f64; 3 * GROUP]);
    for k in 0..P {
        for e in 0..nv {
            m[k * nv + e] = inv_m[k];
        }
        let h = inv_i[k] * c.half;
        for e in 0..na {
            turn[k * na + e] = h;
        }
    }
    let mut sq = [0.0f64; 3 * GROUP];
    for q in 0..P * nv {
        let kick = (f[q] * m[q] + c.g[q]) * c.half;
        if PENDING {
            v[q] += kick;
        }
        v[q] += kick;
        let d = if AFFINE {
            x[q] += (v[q] + c.grad[q] * x[q]) * c.dt;
            x[q] - x_ref[q] * c.scale[q]
        } else {
            x[q] += v[q] * c.dt;
            x[q] - x_ref[q]
        };
        sq[q] = d * d;
    }
    for q in 0..P * na {
        let dw = t[q] * turn[q];
        if PENDING {
            w[q] += dw;
        }
        w[q] += dw;
    }
    for k in 0..P {
        let mut d2 = sq[k * nv];
        for e in 1..nv {
            d2 += sq[k * nv + e];
        }
        if !d2.is_finite() {
            out.1.get_or_insert(p0 + k);
        } else if d2 > out.0 {
            out.0 = d2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use nalgebra::{Vector2, Vector3};

    /// The per-particle vector form the flat loop replaces (the drift pass
    /// as it was written before, 2026-12-24).
    #[allow(clippy::too_many_arguments)]
    fn vector_form<V: Vector, A: Vector>(
        pending: bool,
        affine: Option<([f64; 3], [f64; 3])>,
        dt: f64,
        g: V,
        x: &mut [V],
        v: &mut [V],
        w: &mut [A],
        f: &[V],
        t: &[A],
        inv_m: &[f64],
        inv_i: &[f64],
        x_ref: &[V],
    ) -> (f64, Option<usize>) {
        let half = 0.5 * dt;
        let (mut worst, mut bad) = (0.0f64, None);
        for o in 0..x.len() {
            if pending {
                v[o] += (f[o] * inv_m[o] + g) * half;
                w[o] += t[o] * (inv_i[o] * half);
            }
            v[o] += (f[o] * inv_m[o] + g) * half;
            w[o] += t[o] * (inv_i[o] * half);
            let d2 = match affine {
                None => {
                    x[o] += v[o] * dt;
                    (x[o] - x_ref[o]).norm2()
                }
                Some((grad, scale)) => {
                    let a = V::from_fn(|q| grad[q] * x[o].get(q));
                    x[o] += (v[o] + a) * dt;
                    (x[o] - V::from_fn(|q| x_ref[o].get(q) * scale[q])).norm2()
                }
            };
            if !d2.is_finite() {
                bad.get_or_insert(o);
            } else if d2 > worst {
                worst = d2;
            }
        }
        (worst, bad)
    }

    fn bits<V: Vector>(s: &[V]) -> Vec<u64> {
        V::flat(s).iter().map(|c| c.to_bits()).collect()
    }

    /// Random state of `n` particles (one of them not finite when `nan`).
    fn check<V: Vector, A: Vector>(n: usize, seed: u64, nan: Option<usize>) {
        let mut rng = Rng::new(seed);
        let mut vecs = |scale: f64| -> Vec<V> {
            (0..n)
                .map(|_| V::from_fn(|_| scale * rng.range(-1.0, 1.0)))
                .collect()
        };
        let (mut x, v, f, x_ref) = (vecs(0.05), vecs(0.3), vecs(1e-3), vecs(0.05));
        let mut angular = |scale: f64| -> Vec<A> {
            (0..n)
                .map(|_| A::from_fn(|_| scale * rng.range(-1.0, 1.0)))
                .collect()
        };
        let (w, t) = (angular(20.0), angular(1e-7));
        let inv_m: Vec<f64> = (0..n).map(|k| 1e5 * (1.0 + 0.1 * k as f64)).collect();
        let inv_i: Vec<f64> = (0..n).map(|k| 1e10 / (1.0 + 0.3 * k as f64)).collect();
        if let Some(k) = nan {
            x[k] = V::from_fn(|_| f64::NAN);
        }
        let (dt, g) = (1e-5, [0.0, 0.5, -9.81]);
        let gv = V::from_fn(|q| g[q]);
        for (pending, affine) in [
            (false, None),
            (true, None),
            (true, Some(([0.3, -0.2, 0.1], [1.001, 0.998, 1.0]))),
            (false, Some(([-1.0, 0.5, 0.0], [0.99, 1.02, 1.0]))),
        ] {
            let (mut x1, mut v1, mut w1) = (x.clone(), v.clone(), w.clone());
            let want = vector_form(
                pending, affine, dt, gv, &mut x1, &mut v1, &mut w1, &f, &t, &inv_m, &inv_i, &x_ref,
            );
            let (grad, scale) = affine.unwrap_or(([0.0; 3], [1.0; 3]));
            let c = Drift::new(dt, V::N, g, grad, scale);
            // the baseline build, then the AVX2 one where the CPU has it
            for avx2 in [false, true] {
                let (mut x2, mut v2, mut w2) = (x.clone(), v.clone(), w.clone());
                let (xs, vs, ws) = (&mut x2, &mut v2, &mut w2);
                let on = affine.is_some();
                let got = if avx2 {
                    crate::isa::best(
                        #[inline(always)]
                        || {
                            drift_chunk_with(
                                pending, on, &c, xs, vs, ws, &f, &t, &inv_m, &inv_i, &x_ref,
                            )
                        },
                    )
                } else {
                    drift_chunk_with(pending, on, &c, xs, vs, ws, &f, &t, &inv_m, &inv_i, &x_ref)
                };
                let case = format!("n={n} pending={pending} affine={affine:?} avx2={avx2}");
                assert_eq!(got.0.to_bits(), want.0.to_bits(), "{case}: largest d²");
                assert_eq!(got.1, want.1, "{case}: first non-finite");
                assert_eq!(bits(&x2), bits(&x1), "{case}: positions");
                assert_eq!(bits(&v2), bits(&v1), "{case}: velocities");
                assert_eq!(bits(&w2), bits(&w1), "{case}: angular velocities");
            }
        }
    }

    #[test]
    fn flat_drift_gives_the_bits_of_the_vector_form() {
        // whole groups, a tail of each length, and a single particle
        for n in [1, 3, 4, 7, 64, 255, 256] {
            check::<Vector3<f64>, Vector3<f64>>(n, n as u64, None);
            check::<Vector2<f64>, f64>(n, 100 + n as u64, None);
        }
        // the first non-finite particle, in a group and in the tail
        check::<Vector3<f64>, Vector3<f64>>(11, 7, Some(5));
        check::<Vector3<f64>, Vector3<f64>>(11, 8, Some(9));
        check::<Vector2<f64>, f64>(11, 9, Some(10));
    }
}
