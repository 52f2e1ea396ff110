//! The round kernel on four pairs at once, for the pair pass's local rows
//! of an open 3D world of spheres (the drum).
//!
//! The pair pass's flat screen (`pairs::World::rows_local`) keeps, of a
//! window of listed pairs, those the kernel must see: about one in seven in
//! the drum, nearly all touching. The scalar kernel runs them one after
//! another, each a chain of dependent long operations (√d², 1/|d|, the law,
//! |F_s|², μF_n/|F_s|) of about 180 instructions; the next pair's chain can
//! only start as far as the out-of-order window reaches. Here the kept local
//! pairs go four at a time through the same operations in lanes
//! ([`crate::lanes`]): each lane does what `World::pair_kernel` does for an
//! open, round world, in its order, both sides of every branch (touching or
//! not, sliding or sticking) computed and one kept, so each pair's force,
//! torques, spring, flags and overlap report are bitwise the scalar kernel's
//! (test `pair_pass_is_the_serial_loop_for_any_thread_count`). The row sums are then
//! taken in pair order by `rows_local`, as the serial loop takes them.

use super::World;
use super::pairs::RoundView;
use crate::contact::contact_force_lanes;
use crate::lanes::{F4, LaneVector, M4, ScalarSwitch, V4x3};
use crate::math::{Dim, Vector};

static SCALAR: ScalarSwitch = ScalarSwitch::new();

/// Make the pair pass run a round 3D world's kept pairs through the scalar
/// kernel (`true`) or the lanes again (`false`): the same bits either way,
/// so this exists to compare the two (tests, benchmarks), as
/// `force_scalar_shaped` does for the rcr lanes.
pub fn force_scalar_round(on: bool) {
    SCALAR.force_scalar(on);
}

/// Whether the pair pass runs a round 3D world's kept pairs in lanes.
#[inline(always)]
pub fn lanes_on() -> bool {
    SCALAR.lanes_on()
}

/// A kept local pair's result from the lanes: what the scalar kernel's
/// `Hit` gives the row sums (meaningful only when `touching`), and the overlap ratio
/// δ / min(r_i, r_j) when the overlap is past the limit.
#[derive(Copy, Clone, Debug, Default)]
pub(super) struct RoundOut<D: Dim> {
    pub force: D::V,
    pub tq_i: D::A,
    pub tq_j: D::A,
    pub touching: bool,
    pub over: Option<f64>,
}

/// The 3D vectors `v[idx[k]]` in lanes.
///
/// # Safety
/// Every `idx[k] < v.len()`.
#[inline(always)]
unsafe fn gather<W: Vector>(v: &[W], idx: &[usize; 4]) -> V4x3 {
    let g: [W; 4] = std::array::from_fn(|k| unsafe { *v.get_unchecked(idx[k]) });
    V4x3 {
        x: F4::from_fn(|k| g[k].get(0)),
        y: F4::from_fn(|k| g[k].get(1)),
        z: F4::from_fn(|k| g[k].get(2)),
    }
}

/// The numbers `v[idx[k]]` in lanes.
///
/// # Safety
/// Every `idx[k] < v.len()`.
#[inline(always)]
unsafe fn gather1(v: &[f64], idx: &[usize; 4]) -> F4 {
    F4::from_fn(|k| unsafe { *v.get_unchecked(idx[k]) })
}

/// Lane `k` of `v` as a 3D vector.
#[inline(always)]
fn lane<W: Vector>(v: V4x3, k: usize) -> W {
    let c = [v.x.0[k], v.y.0[k], v.z.0[k]];
    W::from_fn(|e| c[e])
}

impl<D: Dim> World<D> {
    /// Four kept local pairs through the round kernel of an open 3D world
    /// in lanes: lane q is pair (i, j) = (`ii[q]`, `jj[q]`), its spring and
    /// flags at `oo[q]` in the block's slices (written back), its result
    /// into `out[ss[q]]`. Lanes may repeat a pair (the padding of the last
    /// four): a repeat reads what its original reads, before either
    /// writes, and writes what it writes.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn round_lanes<const HERTZ: bool>(
        &self,
        view: &RoundView<'_, D>,
        ii: [usize; 4],
        jj: [usize; 4],
        oo: [usize; 4],
        ss: [usize; 4],
        hist: &mut [D::V],
        flags: &mut [u8],
        out: &mut [RoundOut<D>],
    ) {
        debug_assert!(D::D == 3 && self.cell.is_none() && !self.shaped());
        // SAFETY: i, j < len() (the Verlet list), every per-particle array
        // has len() entries; o < hist.len(), flags.len() and s < out.len()
        // (the caller's window).
        let (xi, xj, ri, rj, vi, vj, wi, wj, mi, mj, h, was) = unsafe {
            (
                gather(view.x, &ii),
                gather(view.x, &jj),
                gather1(view.r, &ii),
                gather1(view.r, &jj),
                gather(view.v, &ii),
                gather(view.v, &jj),
                gather(view.w, &ii),
                gather(view.w, &jj),
                gather1(view.inv_m, &ii),
                gather1(view.inv_m, &jj),
                gather(hist, &oo),
                M4(std::array::from_fn(|q| {
                    M4::of(*flags.get_unchecked(oo[q]) != 0)
                })),
            )
        };
        let zero = F4::splat(0.0);
        // World::pair_kernel: the distance test, normal and overlap
        let d = xi - xj;
        let rs = ri + rj;
        let d2 = d.norm2();
        let touching = !d2.ge(rs * rs);
        let dist = d2.sqrt();
        let nrm = d.scale(F4::splat(1.0) / dist);
        let delta = rs - dist;
        let limit = F4::splat(view.max_overlap_fraction);
        let over = touching & (delta.gt(limit * ri) | delta.gt(limit * rj));
        let ratio = delta / ri.min(rj);
        let half = F4::splat(0.5);
        let (ai, aj) = (ri - half * delta, rj - half * delta);
        let vc = (vi - vj) - (wi.scale(ai) + wj.scale(aj)).cross(nrm);
        let law = contact_force_lanes::<HERTZ, V4x3>(
            &view.contact,
            view.dt,
            &self.lane_params(&ii, &jj),
            nrm,
            delta,
            vc,
            F4::splat(1.0) / (mi + mj),
            if HERTZ { ri * rj / rs } else { zero },
            h,
        );
        let nxft = nrm.cross(law.ft);
        // the spring each lane writes: apart, cleared where the pair touched
        // at its last evaluation, kept (zero) where it did not
        let none = V4x3::default();
        let (tq_i, tq_j) = (nxft.scale(-ai), nxft.scale(-aj));
        let spring = V4x3::select(touching, law.spring, V4x3::select(was, none, h));
        for q in 0..4 {
            let on = touching.at(q);
            let flag = on as u8 | (((on & law.sliding.at(q)) as u8) << 1);
            // SAFETY: as above.
            unsafe {
                *hist.get_unchecked_mut(oo[q]) = lane(spring, q);
                *flags.get_unchecked_mut(oo[q]) = flag;
                *out.get_unchecked_mut(ss[q]) = RoundOut {
                    force: lane(law.force, q),
                    tq_i: lane(tq_i, q),
                    tq_j: lane(tq_j, q),
                    touching: on,
                    over: over.at(q).then_some(ratio.0[q]),
                };
            }
        }
    }
}
