//! The pair pass's local rows in a shaped 2D world, four pairs at a time.
//!
//! The rcr narrow phase and its contact law are scalar code of a few hundred
//! instructions per pair with little to overlap (`BENCHMARKS.md`, #13), so
//! here they run on four pairs at once ([`crate::lanes`]): both sides of
//! every branch (side–side or not, which point comes first, sliding or
//! sticking) are computed in every lane and selected. Each lane does the
//! scalar kernel's operations (`World::shaped_kernel`, `shape::
//! segment_contacts`, `contact::contact_force`) in the same order, so each
//! pair's force, torques, springs and flags are bitwise those of the scalar
//! kernel (test `lanes_and_scalar_shaped_kernels_give_the_same_bits`), and
//! the block's sums are then taken in the serial pair order, which keeps the
//! pair pass's invariant (module `pairs`).
//!
//! A window of rows is done in three sweeps: (1) the cheap screen (bounding
//! circles, then the segment-to-line bound) of every shaped local pair, the
//! survivors collected as candidates; (2) the candidates four at a time;
//! (3) the rows again in pair order: remote pairs read back from pass A,
//! round pairs (disk–disk in a mixture) through the scalar kernel, shaped
//! ones from (2), everything summed as the serial loop sums it.

use super::{PairForce, World};
use crate::contact::{ContactOptions, LawLanes, ParamLanes, contact_force_lanes};
use crate::lanes::{F4, M4, ScalarSwitch, V4};
use crate::math::{Dim, Vector};
use crate::shape::{Body, side_side_cos};

static SCALAR: ScalarSwitch = ScalarSwitch::new();

/// Make the pair pass use the scalar shaped kernel instead of the lanes
/// (`true`) or the lanes again (`false`): the same bits either way, so this
/// exists to compare the two (tests, benchmarks), as `isa::force_baseline`.
pub fn force_scalar_shaped(on: bool) {
    SCALAR.force_scalar(on);
}

/// Whether the pair pass runs shaped rows through the lanes.
#[inline(always)]
pub fn lanes_on() -> bool {
    SCALAR.lanes_on()
}

/// Whether `shape::segment_contacts` may find a side–side contact of i and
/// j: its own test of two rcr near parallel (their interval may still be
/// empty).
#[inline(always)]
fn maybe_side_side<V: Vector>(i: &Body<V>, j: &Body<V>) -> bool {
    i.half > 0.0 && j.half > 0.0 && i.axis.dot(j.axis).abs() > side_side_cos()
}

/// Candidates per window: enough to keep the lanes full, few enough that
/// the window's results stay in L1.
const WINDOW: usize = 64;

/// What the screen made of a pair of the window.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Kind {
    /// Its partner lies in a later block (pass A has it).
    Remote,
    /// Two round particles: the scalar kernel, in sweep (3).
    Round,
    /// Shaped: a candidate of one contact point or of maybe two, or
    /// screened out (apart); its result in the window's results either way.
    Shaped,
}

/// A local shaped pair that passed the screen: row i, partner j, offset o
/// of its pair in the block's slices, and s in the window's.
#[derive(Copy, Clone, Debug, Default)]
struct Candidate {
    i: u32,
    j: u32,
    o: u32,
    s: u32,
}

/// A candidate's result: its pair force (`touching` false when apart, and
/// then every force and torque +0) and the overlap ratio of its first point
/// over the overlap limit, if any.
#[derive(Copy, Clone, Debug, Default)]
struct Evaluated<D: Dim> {
    pair: PairForce<D>,
    bad: Option<f64>,
}

#[inline(always)]
fn v4<D: Dim>(f: impl Fn(usize) -> D::V) -> V4 {
    let v: [D::V; 4] = std::array::from_fn(f);
    V4 {
        x: F4::from_fn(|k| v[k].get(0)),
        y: F4::from_fn(|k| v[k].get(1)),
    }
}

#[inline(always)]
fn lane_v<D: Dim>(v: V4, k: usize) -> D::V {
    D::V::from_fn(|c| if c == 0 { v.x.0[k] } else { v.y.0[k] })
}

#[inline(always)]
fn lane_a<D: Dim>(a: F4, k: usize) -> D::A {
    D::A::from_fn(|_| a.0[k])
}

/// What the contact law needs of a pair's two bodies, per lane.
struct PairLanes {
    ci: V4,
    cj: V4,
    vi: V4,
    vj: V4,
    wi: F4,
    wj: F4,
    params: ParamLanes,
    mstar: F4,
    rstar: F4,
}

/// The law at one contact point of each lane (`World::shaped_kernel`'s
/// loop body): the law, and the torques on i and j.
#[inline(always)]
fn law_at<const HERTZ: bool>(
    opts: &ContactOptions,
    dt: f64,
    b: &PairLanes,
    pt: &PointLanes,
    h: V4,
) -> (LawLanes<V4>, F4, F4) {
    let (li, lj) = (pt.point - b.ci, pt.point - b.cj);
    let vc = (b.vi + li.turned_by(b.wi)) - (b.vj + lj.turned_by(b.wj));
    let law = contact_force_lanes::<HERTZ, V4>(
        opts, dt, &b.params, pt.normal, pt.delta, vc, b.mstar, b.rstar, h,
    );
    let (ti, tj) = (li.cross(law.force), lj.cross(-law.force));
    (law, ti, tj)
}

/// One contact point per lane: `shape::point_on_segment` (point `p` of body
/// i, of cap `ci`, against body j's segment).
#[derive(Copy, Clone)]
struct PointLanes {
    valid: M4,
    normal: V4,
    delta: F4,
    point: V4,
}

#[inline(always)]
fn point_lanes(p: V4, ci: F4, cj: V4, aj: V4, hj: F4, capj: F4) -> PointLanes {
    let u = (p - cj).dot(aj).clamp_sym(hj);
    let q = cj + aj.scale(u);
    let d = p - q;
    let rs = ci + capj;
    let d2 = d.norm2();
    let valid = !(d2.ge(rs * rs) | d2.eq(F4::splat(0.0)));
    let dist = d2.sqrt();
    let normal = d.scale(F4::splat(1.0) / dist);
    let delta = rs - dist;
    PointLanes {
        valid,
        normal,
        delta,
        point: p - normal.scale(ci - F4::splat(0.5) * delta),
    }
}

impl<D: Dim> World<D> {
    /// The screen of a shaped pair before its narrow phase: `None` when the
    /// bounding circles are apart, or a lower bound of the segments'
    /// distance exceeds the caps (thin rcr's bounding circles overlap a lot
    /// without touching: one segment's distance from the other's line is at
    /// least the centre's minus the half length times the sine between the
    /// axes); else both bodies.
    #[inline(always)]
    pub(super) fn shaped_screen(&self, i: usize, j: usize) -> Option<[Body<D::V>; 2]> {
        let (pass, bodies) = self.screen_bits(i, j);
        pass.then_some(bodies)
    }

    /// [`World::shaped_screen`] as a flag beside both bodies, every test
    /// taken (`&`, not `&&`): in a bed a quarter of the listed pairs fail
    /// the line gap, in no order a branch predictor could learn.
    #[inline(always)]
    fn screen_bits(&self, i: usize, j: usize) -> (bool, [Body<D::V>; 2]) {
        // SAFETY: i and j come from the Verlet list (indices below len());
        // every per-particle array, the shape ones included in a shaped
        // world, has len() entries.
        let body = |k: usize| unsafe {
            Body {
                center: *self.x.get_unchecked(k),
                axis: D::body_axis(*self.orient.get_unchecked(k)),
                half: *self.half.get_unchecked(k),
                cap: *self.cap.get_unchecked(k),
            }
        };
        let (ri, rj) = unsafe { (*self.r.get_unchecked(i), *self.r.get_unchecked(j)) };
        let (bi, bj) = (body(i), body(j));
        let d = bj.center - bi.center;
        let rs = ri + rj;
        // (written as the test it replaces: a NaN distance passes)
        let circles = !(d.norm2() >= rs * rs);
        let caps = bi.cap + bj.cap;
        let sin = D::cross_vv(bj.axis, bi.axis).norm();
        let line_gap = |a: &Body<D::V>, b: &Body<D::V>| {
            let perp = D::cross_vv(d, a.axis).norm2();
            let reach = caps + b.half * sin;
            perp > reach * reach
        };
        (
            circles & !line_gap(&bi, &bj) & !line_gap(&bj, &bi),
            [bi, bj],
        )
    }

    /// Four screened candidates `c` through the narrow phase and the
    /// contact law; their springs and flags written back, their results into
    /// `out`. `TWO`: some may make a side–side contact (two points); else
    /// none can (no lane is of two rcr within `shape::SIDE_SIDE_DEGREES` of
    /// parallel), and the second point is not computed.
    #[inline(always)]
    fn candidates_lanes<const HERTZ: bool, const TWO: bool>(
        &self,
        c: &[Candidate],
        hist: &mut [D::V],
        hist2: &mut [D::V],
        flags: &mut [u8],
        res: &mut [Evaluated<D>],
    ) {
        let c: &[Candidate; 4] = c.try_into().unwrap();
        let (ii, jj, oo): ([usize; 4], [usize; 4], [usize; 4]) = (
            std::array::from_fn(|k| c[k].i as usize),
            std::array::from_fn(|k| c[k].j as usize),
            std::array::from_fn(|k| c[k].o as usize),
        );
        // SAFETY: i, j < len() (the Verlet list) and o < hist.len(),
        // hist2.len() (the block's pairs), as for the scalar kernel.
        let g = |v: &[f64], idx: &[usize; 4]| unsafe { F4::from_fn(|k| *v.get_unchecked(idx[k])) };
        let gv = |v: &[D::V], idx: &[usize; 4]| unsafe { v4::<D>(|k| *v.get_unchecked(idx[k])) };
        let axis = |idx: &[usize; 4]| unsafe {
            v4::<D>(|k| D::body_axis(*self.orient.get_unchecked(idx[k])))
        };
        let ga = |v: &[D::A], idx: &[usize; 4]| unsafe {
            F4::from_fn(|k| v.get_unchecked(idx[k]).get(0))
        };
        let (ci, cj) = (gv(&self.x, &ii), gv(&self.x, &jj));
        let (ai, aj) = (axis(&ii), axis(&jj));
        let (hi, hj) = (g(&self.half, &ii), g(&self.half, &jj));
        let (capi, capj) = (g(&self.cap, &ii), g(&self.cap, &jj));
        let (vi, vj) = (gv(&self.v, &ii), gv(&self.v, &jj));
        let (wi, wj) = (ga(&self.w, &ii), ga(&self.w, &jj));
        let (mi, mj) = (g(&self.inv_m, &ii), g(&self.inv_m, &jj));
        let h1 = gv(hist, &oo);
        let h2 = gv(hist2, &oo);
        let order_by_i = unsafe {
            M4(std::array::from_fn(|k| {
                M4::of(*self.id.get_unchecked(ii[k]) < *self.id.get_unchecked(jj[k]))
            }))
        };
        let params = self.lane_params(&ii, &jj);
        let zero = F4::splat(0.0);

        // shape::segment_contacts: the side–side test and its interval
        // (TWO: some lane may have two points; else none has, see
        // `near_parallel`)
        let b = ai.dot(aj);
        let (lo, up, side_side) = if TWO {
            let both = hi.gt(zero) & hj.gt(zero);
            let near_parallel = both & b.abs().gt(F4::splat(side_side_cos()));
            let p0 = ((cj - aj.scale(hj)) - ci).dot(ai);
            let p1 = ((cj + aj.scale(hj)) - ci).dot(ai);
            let lo = p0.min(p1).max(-hi);
            let up = p0.max(p1).min(hi);
            (lo, up, near_parallel & up.gt(lo))
        } else {
            (zero, zero, M4::default())
        };
        // shape::closest_params: the closest point's parameter on i
        let r = ci - cj;
        let (cc, f) = (ai.dot(r), aj.dot(r));
        let denom = F4::splat(1.0) - b * b;
        let s = F4::select(
            denom.gt(F4::splat(1e-12)) & hi.gt(zero),
            ((b * f - cc) / denom).clamp_sym(hi),
            zero,
        );
        let u = (b * s + f).clamp_sym(hj);
        let s = (b * u - cc).clamp_sym(hi);
        // point A: the closest point, or the interval's low end; point B
        // its high end (side–side only)
        let sa = if TWO { F4::select(side_side, lo, s) } else { s };
        let pa = ci + ai.scale(sa);
        let a = point_lanes(pa, capi, cj, aj, hj, capj);
        let (first, second) = if TWO {
            let pb = ci + ai.scale(up);
            let key = |s: F4, p: V4| F4::select(order_by_i, s, (p - cj).dot(aj));
            let swap = side_side & key(up, pb).lt(key(sa, pa));
            let bb = point_lanes(pb, capi, cj, aj, hj, capj);
            let pick = |m: M4, x: &PointLanes, y: &PointLanes| PointLanes {
                valid: M4::select(m, x.valid, y.valid),
                normal: V4::select(m, x.normal, y.normal),
                delta: F4::select(m, x.delta, y.delta),
                point: V4::select(m, x.point, y.point),
            };
            let mut second = pick(swap, &a, &bb);
            second.valid = second.valid & side_side;
            (pick(swap, &bb, &a), second)
        } else {
            let none = PointLanes {
                valid: M4::default(),
                ..a
            };
            (a, none)
        };

        // the contact law at each point (World::shaped_kernel)
        let mstar = F4::splat(1.0) / (mi + mj);
        let rstar = capi * capj / (capi + capj);
        let opts = &self.cfg.contact;
        let dt = self.cfg.dt;
        let bodies = PairLanes {
            ci,
            cj,
            vi,
            vj,
            wi,
            wj,
            params,
            mstar,
            rstar: if HERTZ { rstar } else { zero },
        };
        // (plain calls of an always-inlined function: a closure here was
        // compiled apart, outside the AVX2 frame)
        let (l1, ti1, tj1) = law_at::<HERTZ>(opts, dt, &bodies, &first, h1);
        let (l2, ti2, tj2) = if TWO {
            law_at::<HERTZ>(opts, dt, &bodies, &second, h2)
        } else {
            (l1, ti1, tj1)
        };
        let (v1, v2) = (first.valid, second.valid);
        // the first point's sums taken as they are, the second added
        // (+0 where neither point touches: the walk adds it unasked)
        let sum = |x: F4, y: F4| F4::select(v1, F4::select(v2, x + y, x), F4::select(v2, y, zero));
        let force = V4 {
            x: sum(l1.force.x, l2.force.x),
            y: sum(l1.force.y, l2.force.y),
        };
        let (tq_i, tq_j) = (sum(ti1, ti2), sum(tj1, tj2));
        let rmin = capi.min(capj);
        let limit = F4::splat(self.cfg.max_overlap_fraction) * rmin;
        // what each lane writes, chosen in the lanes (+0 where its point
        // does not touch): no branch per lane on touching or sliding
        let none = V4::default();
        let (spring1, spring2) = (
            V4::select(v1, l1.spring, none),
            V4::select(v2, l2.spring, none),
        );
        let (first1, second1) = (
            V4::select(v1, l1.force, none),
            V4::select(v2, l2.force, none),
        );
        let bits = |m: M4, k: usize| (m.0[k] & 1) as u8;
        for k in 0..4 {
            let o = oo[k];
            let (p1, p2) = (bits(v1, k), bits(v2, k));
            let flag = p1
                | ((p1 & bits(l1.sliding, k)) << 1)
                | (p2 << 2)
                | ((p2 & bits(l2.sliding, k)) << 3);
            // SAFETY: as above.
            unsafe {
                *hist.get_unchecked_mut(o) = lane_v::<D>(spring1, k);
                *hist2.get_unchecked_mut(o) = lane_v::<D>(spring2, k);
                *flags.get_unchecked_mut(o) = flag;
            }
            let over = |on: u8, delta: F4| {
                (on != 0 && delta.0[k] > limit.0[k]).then(|| delta.0[k] / rmin.0[k])
            };
            // SAFETY: s < res.len() (the window's pairs, sized in (1)).
            *unsafe { res.get_unchecked_mut(c[k].s as usize) } = Evaluated {
                pair: PairForce {
                    force: lane_v::<D>(force, k),
                    tq_i: lane_a::<D>(tq_i, k),
                    tq_j: lane_a::<D>(tq_j, k),
                    touching: (p1 | p2) != 0,
                    first: lane_v::<D>(first1, k),
                    second: lane_v::<D>(second1, k),
                },
                bad: over(p1, first.delta).or_else(|| over(p2, second.delta)),
            };
        }
    }

    /// Rows `i0..i1` of the serial loop in a shaped 2D open world: what
    /// `rows_local` does, with the shaped pairs four at a time (module doc).
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    pub(super) fn rows_local_shaped<const HERTZ: bool>(
        &self,
        i0: usize,
        i1: usize,
        kbase: usize,
        hist: &mut [D::V],
        hist2: &mut [D::V],
        flags: &mut [u8],
        remote: &[PairForce<D>],
        rec: Option<(&mut [D::V], &mut [D::V])>,
        fb: &mut [D::V],
        tb: &mut [D::A],
        tch: &mut [u8],
        bad: &mut Option<(usize, f64)>,
    ) {
        debug_assert!(D::D == 2 && self.cell.is_none());
        // compiled for AVX2 where the CPU has it (the same bits)
        crate::isa::best(
            #[inline(always)]
            || {
                let nl = &self.nl;
                let k_end = nl.start[i1] as usize;
                assert!(
                    k_end - kbase <= hist.len()
                        && k_end - kbase <= hist2.len()
                        && k_end - kbase <= flags.len()
                        && i1 - i0 <= fb.len()
                        && i1 - i0 <= tb.len()
                        && i1 - i0 <= tch.len()
                );
                let mut rec = rec;
                // what the round pairs' kernel reads, taken once
                let view = super::pairs::RoundView::of(self);
                // candidates of one contact point, of maybe two (written
                // ahead of their counts n1, n2: the push is branch-free)
                let mut ones: Vec<Candidate> = Vec::with_capacity(2 * WINDOW);
                let mut twos: Vec<Candidate> = Vec::with_capacity(2 * WINDOW);
                // what (1) found of each pair of the window, and each
                // shaped pair's result, in pair order
                let mut kinds: Vec<Kind> = Vec::with_capacity(2 * WINDOW);
                let mut res: Vec<Evaluated<D>> = Vec::with_capacity(2 * WINDOW);
                let mut spare = D::V::zero();
                let mut rcur = 0usize;
                let mut i = i0;
                while i < i1 {
                    // (1) screen a window of rows
                    let w0 = i;
                    let kw = nl.start[w0] as usize;
                    let (mut n1, mut n2) = (0usize, 0usize);
                    kinds.clear();
                    res.clear();
                    while i < i1 && n1 + n2 < WINDOW {
                        let (k0, k1) = (nl.start[i] as usize, nl.start[i + 1] as usize);
                        // room for every pair of the row, and the padding
                        let room = n1.max(n2) + (k1 - k0) + 4;
                        if ones.len() < room {
                            ones.resize(room, Candidate::default());
                            twos.resize(room, Candidate::default());
                        }
                        res.resize(k1 - kw, Evaluated::default());
                        for k in k0..k1 {
                            let o = k - kbase;
                            // SAFETY: j < len() (list invariant); o < flags.len(),
                            // hist.len(), hist2.len() (asserted above); n1, n2
                            // < ones.len() = twos.len() (the room above).
                            unsafe {
                                let j = *nl.j.get_unchecked(k) as usize;
                                let kind = if j >= i1 {
                                    Kind::Remote
                                } else if !(*self.half.get_unchecked(i) > 0.0
                                    || *self.half.get_unchecked(j) > 0.0)
                                {
                                    Kind::Round
                                } else {
                                    let (pass, [bi, bj]) = self.screen_bits(i, j);
                                    let two = pass & maybe_side_side(&bi, &bj);
                                    let c = Candidate {
                                        i: i as u32,
                                        j: j as u32,
                                        o: o as u32,
                                        s: (k - kw) as u32,
                                    };
                                    *ones.get_unchecked_mut(n1) = c;
                                    *twos.get_unchecked_mut(n2) = c;
                                    n1 += (pass & !two) as usize;
                                    n2 += two as usize;
                                    if !pass && *flags.get_unchecked(o) != 0 {
                                        *flags.get_unchecked_mut(o) = 0;
                                        *hist.get_unchecked_mut(o) = D::V::zero();
                                        *hist2.get_unchecked_mut(o) = D::V::zero();
                                    }
                                    // (Apart's result is the default: +0)
                                    Kind::Shaped
                                };
                                kinds.push(kind);
                            }
                        }
                        i += 1;
                    }
                    // (2) the candidates, four at a time; the last four
                    // filled up with copies of the last candidate (a copy
                    // reads the springs its original reads and writes what
                    // it writes, its result into its original's place)
                    for (c, n) in [(&mut ones, n1), (&mut twos, n2)] {
                        if n > 0 {
                            let last = c[n - 1];
                            c[n..n.next_multiple_of(4)].fill(last);
                        }
                    }
                    for c in ones[..n1.next_multiple_of(4)].chunks_exact(4) {
                        self.candidates_lanes::<HERTZ, false>(c, hist, hist2, flags, &mut res);
                    }
                    for c in twos[..n2.next_multiple_of(4)].chunks_exact(4) {
                        self.candidates_lanes::<HERTZ, true>(c, hist, hist2, flags, &mut res);
                    }
                    // (3) the rows in pair order
                    for ii in w0..i {
                        let mut fo = D::V::zero();
                        let mut to = D::A::zero();
                        let mut hit = false;
                        for k in nl.start[ii] as usize..nl.start[ii + 1] as usize {
                            let o = k - kbase;
                            // SAFETY: as in (1); j − i0 < i1 − i0 ≤ fb.len(),
                            // tb.len(), tch.len() for local pairs; k − kw <
                            // kinds.len() = res.len().
                            unsafe {
                                let j = *nl.j.get_unchecked(k) as usize;
                                match *kinds.get_unchecked(k - kw) {
                                    Kind::Remote => {
                                        let pf = &remote[rcur];
                                        rcur += 1;
                                        if pf.touching {
                                            fo += pf.force;
                                            to += pf.tq_i;
                                            hit = true;
                                        }
                                    }
                                    Kind::Shaped => {
                                        // Every pair is summed, touching or
                                        // not, without a branch: an apart
                                        // pair's +0 leaves each sum's bits
                                        // as they are, since no sum that
                                        // starts at +0 and only adds and
                                        // subtracts is ever −0.
                                        let e = res.get_unchecked(k - kw);
                                        if let Some(ratio) = e.bad
                                            && bad.is_none()
                                        {
                                            *bad = Some((ii, ratio));
                                        }
                                        let p = &e.pair;
                                        if let Some((r, r2)) = rec.as_mut()
                                            && p.touching
                                        {
                                            r[o] = p.first;
                                            r2[o] = p.second;
                                        }
                                        fo += p.force;
                                        to += p.tq_i;
                                        *fb.get_unchecked_mut(j - i0) -= p.force;
                                        *tb.get_unchecked_mut(j - i0) += p.tq_j;
                                        *tch.get_unchecked_mut(j - i0) |= p.touching as u8;
                                        hit |= p.touching;
                                    }
                                    Kind::Round => {
                                        let mut opened = 0.0;
                                        let touch = self.pair_kernel::<HERTZ, false, true>(
                                            &view,
                                            ii,
                                            view.row(ii),
                                            j,
                                            hist.get_unchecked_mut(o),
                                            &mut spare,
                                            flags.get_unchecked_mut(o),
                                            bad,
                                            &mut opened,
                                        );
                                        if let Some(h) = touch {
                                            if let Some((r, r2)) = rec.as_mut() {
                                                r[o] = h.first;
                                                r2[o] = h.second;
                                            }
                                            fo += h.force;
                                            to += h.tq_i;
                                            *fb.get_unchecked_mut(j - i0) -= h.force;
                                            *tb.get_unchecked_mut(j - i0) += h.tq_j;
                                            *tch.get_unchecked_mut(j - i0) = 1;
                                            hit = true;
                                        }
                                    }
                                }
                            }
                        }
                        fb[ii - i0] += fo;
                        tb[ii - i0] += to;
                        if hit {
                            tch[ii - i0] = 1;
                        }
                    }
                }
            },
        )
    }
}
