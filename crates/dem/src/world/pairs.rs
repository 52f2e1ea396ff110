//! The deterministic pair pass.
//!
//! Invariant: the forces and torques it produces are bitwise equal to those of
//! the plain serial loop "for each row i in storage order, for each pair (i, j)
//! of the half list in pair order: f[i] += F, f[j] −= F", whatever the thread
//! count and block size; that is, the serial floating-point order is
//! reproduced for any thread count. Every change here must keep it (tests:
//! `bitwise_identical_for_1_2_4_threads`, equal `repro bench drum` state
//! hashes for 1 and 2 threads).

use super::{PairEnergy, World};
use crate::contact::{ContactInput, PairParams, ParamLanes, contact_force};
use crate::math::{Dim, Vector};
use crate::neighbor::VerletList;
use crate::shape::{Body, segment_contacts};
use rayon::prelude::*;

/// Smallest block of the parallel pair pass.
pub const MIN_BLOCK: usize = 1024;

/// Force of a pair that crosses blocks of the parallel pair pass (force on i,
/// torques on i and j), kept from pass A for the gathers.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct PairForce<D: Dim> {
    pub force: D::V,
    pub tq_i: D::A,
    pub tq_j: D::A,
    pub touching: bool,
    /// Shaped worlds: the forces on i of the first and second contact
    /// point (for the recorded contacts).
    pub first: D::V,
    pub second: D::V,
}

/// A touching pair's kernel result.
pub(crate) struct Hit<D: Dim> {
    /// Force on i.
    pub force: D::V,
    /// Torques on i and j.
    pub tq_i: D::A,
    pub tq_j: D::A,
    /// Shaped pairs: the forces on i of the first and second point.
    pub first: D::V,
    pub second: D::V,
    /// Its share of a periodic world's ledger (unused, and optimised away,
    /// in open worlds).
    pub energy: PairEnergy<D>,
}

/// How the pair pass is split into blocks of consecutive particles, with the
/// pairs that cross blocks listed once per list build.
#[derive(Clone, Debug, Default)]
pub(crate) struct BlockPlan {
    /// The block count it was made for.
    pub blocks: usize,
    /// First particle of each block (nblocks + 1 entries).
    pub pb: Vec<usize>,
    /// First pair index of each block's rows (nblocks + 1 entries).
    pub kb: Vec<usize>,
    /// (row i, pair k) of pairs whose partner lies in a later block, by block.
    pub remote: Vec<(u32, u32)>,
    pub remote_start: Vec<usize>,
    /// (particle offset in its block, index into `remote`) of the same pairs
    /// seen from the partner's side, by block, then particle, then pair index.
    pub incoming: Vec<(u32, u32)>,
    pub incoming_start: Vec<usize>,
    /// Pass A's work items: `remote[chunk_start[c]..chunk_start[c + 1]]`,
    /// of about equal length (the blocks' own shares are not: the last
    /// block has none).
    pub chunk_start: Vec<usize>,
    /// Where each chunk's pairs lie in the pair arrays: 0, then the first
    /// pair index of each chunk, then one past the last chunk's last pair
    /// (pair indices ascend along `remote`, so the chunks' ranges are
    /// disjoint: the pair arrays split at these bounds, the first piece
    /// unused).
    pub chunk_pairs: Vec<usize>,
    /// Zeros, one per entry of `kb`: the block bounds of an empty ledger
    /// (open worlds), kept here so the pair pass allocates nothing per step.
    pub no_ledger: Vec<usize>,
    /// The same for `chunk_pairs`.
    pub no_chunk_ledger: Vec<usize>,
    /// The row (particle i) of every list pair, for the pair pass's flat
    /// screen over the block's pairs.
    pub row: Vec<u32>,
}

impl BlockPlan {
    /// The plan of `blocks` blocks of about equal work: the bounds split
    /// the particles so that each block holds about the same number of
    /// list pairs plus particles (a dense bed and its dilute surface cost
    /// alike per block, which equal particle counts do not), each block at
    /// least `MIN_BLOCK` particles.
    fn new(nl: &VerletList, n: usize, blocks: usize) -> Self {
        let nblocks = blocks.min(n / MIN_BLOCK).max(1);
        // work before particle i: its pairs and particles, 2 units each
        let work = |i: usize| nl.start[i] as usize + 2 * i;
        let total = work(n);
        let mut pb = vec![0usize];
        for b in 1..nblocks {
            let target = total * b / nblocks;
            // the first i with work(i) ≥ target (work grows with i), kept
            // MIN_BLOCK from the previous bound and from the room the
            // remaining blocks need
            let (mut lo, mut hi) = (pb[b - 1] + MIN_BLOCK, n - (nblocks - b) * MIN_BLOCK);
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if work(mid) < target {
                    lo = mid + 1;
                } else {
                    hi = mid;
                }
            }
            pb.push(lo);
        }
        pb.push(n);
        let kb: Vec<usize> = pb.iter().map(|&i| nl.start[i] as usize).collect();
        let mut remote = vec![];
        let mut remote_start = vec![0];
        let mut inc: Vec<(u32, u32, u32)> = vec![];
        for b in 0..nblocks {
            let i1 = pb[b + 1];
            // (the last block's rows have none: its bound is n)
            let rows = if b + 1 < nblocks { pb[b]..i1 } else { i1..i1 };
            for i in rows {
                let (k0, k1) = (nl.start[i] as usize, nl.start[i + 1] as usize);
                // a row's partners ascend: its remote ones (j in a later
                // block) are its tail, empty for most rows and for every
                // row of the last block
                let first = k0 + nl.j[k0..k1].partition_point(|&j| (j as usize) < i1);
                for k in first..k1 {
                    inc.push((nl.j[k], k as u32, remote.len() as u32));
                    remote.push((i as u32, k as u32));
                }
            }
            remote_start.push(remote.len());
        }
        inc.sort_unstable();
        let mut incoming = Vec::with_capacity(inc.len());
        let mut incoming_start = vec![0];
        let mut q = 0;
        for b in 0..nblocks {
            let end = pb[b + 1] as u32;
            while q < inc.len() && inc[q].0 < end {
                incoming.push((inc[q].0 - pb[b] as u32, inc[q].2));
                q += 1;
            }
            incoming_start.push(incoming.len());
        }
        let chunks = nblocks.min(remote.len());
        let chunk_start: Vec<usize> = (0..=chunks)
            .map(|c| remote.len() * c / chunks.max(1))
            .collect();
        let mut chunk_pairs = vec![0];
        chunk_pairs.extend(chunk_start[..chunks].iter().map(|&r| remote[r].1 as usize));
        if let Some(&(_, k)) = remote.last() {
            chunk_pairs.push(k as usize + 1);
        }
        let mut row = Vec::with_capacity(nl.pairs());
        for (i, w) in nl.start.windows(2).enumerate() {
            row.extend(std::iter::repeat_n(i as u32, (w[1] - w[0]) as usize));
        }
        BlockPlan {
            blocks,
            row,
            pb,
            no_ledger: vec![0; kb.len()],
            no_chunk_ledger: vec![0; chunk_pairs.len()],
            chunk_start,
            chunk_pairs,
            kb,
            remote,
            remote_start,
            incoming,
            incoming_start,
        }
    }
}

/// What the round pair kernel reads of the world, taken once per pass:
/// the arrays as slices and the constants as values held in locals. Read
/// through `&World` inside the pair loop, each slice's pointer and the row's
/// own position were loaded again for every pair (the compiler cannot tell
/// that the pass's stores to springs and forces leave them alone), which
/// put two dependent loads before every pair's distance test.
#[derive(Clone, Copy)]
pub(super) struct RoundView<'a, D: Dim> {
    pub(super) x: &'a [D::V],
    pub(super) r: &'a [f64],
    pub(super) v: &'a [D::V],
    pub(super) w: &'a [D::A],
    pub(super) inv_m: &'a [f64],
    pub(super) species: &'a [u32],
    pub(super) table: &'a crate::contact::PairTable,
    pub(super) contact: crate::contact::ContactOptions,
    pub(super) dt: f64,
    pub(super) max_overlap_fraction: f64,
    /// The pair parameters when every particle has the same species (each
    /// pair's `table.get(s, s)`, looked up once per pass), else `None`.
    pub(super) uniform: Option<&'a crate::contact::PairParams>,
}

impl<'a, D: Dim> RoundView<'a, D> {
    #[inline(always)]
    pub(super) fn of(w: &'a World<D>) -> Self {
        RoundView {
            x: &w.x,
            r: &w.r,
            v: &w.v,
            w: &w.w,
            inv_m: &w.inv_m,
            species: &w.species,
            table: &w.table,
            contact: w.cfg.contact,
            dt: w.cfg.dt,
            max_overlap_fraction: w.cfg.max_overlap_fraction,
            uniform: w
                .uniform_species
                .map(|s| w.table.get(s as usize, s as usize)),
        }
    }

    /// Position and radius of particle `i` (a row's own, read once per row).
    #[inline(always)]
    pub(super) fn row(&self, i: usize) -> (D::V, f64) {
        (self.x[i], self.r[i])
    }

    /// [`RoundView::row`] without the bounds checks (the flat screen reads
    /// it for every listed pair).
    ///
    /// # Safety
    /// `i < x.len()` (= `r.len()`).
    #[inline(always)]
    pub(super) unsafe fn row_unchecked(&self, i: usize) -> (D::V, f64) {
        debug_assert!(i < self.x.len() && i < self.r.len());
        unsafe { (*self.x.get_unchecked(i), *self.r.get_unchecked(i)) }
    }
}

impl<D: Dim> World<D> {
    /// The pair kernel for pair (i, j) with its spring `hist` and `flags`;
    /// `None` when apart. `(xi, ri)` is `view.row(i)`, read by the caller
    /// once for the whole row. `PERIODIC`: the separation is the minimum
    /// image and the relative velocity includes the cell's affine part G·ℓ.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn pair_kernel<const HERTZ: bool, const PERIODIC: bool, const SHAPED: bool>(
        &self,
        view: &RoundView<'_, D>,
        i: usize,
        (xi, ri): (D::V, f64),
        j: usize,
        hist: &mut D::V,
        hist2: &mut D::V,
        flags: &mut u8,
        bad: &mut Option<(usize, f64)>,
        opened: &mut f64,
    ) -> Option<Hit<D>> {
        // SAFETY: i and j come from the Verlet list, which only holds indices
        // below len(); every per-particle array has len() entries.
        debug_assert!(i < self.len() && j < self.len());
        if SHAPED && (self.half[i] > 0.0 || self.half[j] > 0.0) {
            return self.shaped_kernel::<HERTZ>(i, j, hist, hist2, flags, bad);
        }
        // A pair that did not touch at the last evaluation (flags 0) is
        // left after the distance test alone. The branch on the flags is
        // the one whose outcome follows no pattern, and the flags arrive
        // with the list's own stream, so it resolves a few cycles after it
        // is met; the distance tests behind it almost always go the way
        // the flags say (a contact opens or closes rarely), where a branch
        // on the distance alone waited for the partner's position and the
        // sum of squares before a misprediction showed.
        // (the separation x_i − x_j, r_j and r_i + r_j; computed on both
        // sides of the branch, once after inlining)
        let separation = || self.separation::<PERIODIC>(view, (xi, ri), j);
        if *flags == 0 {
            let (d, _, rs) = separation();
            if d.norm2() >= rs * rs {
                return None;
            }
        }
        let (d, rj, rs) = separation();
        let d2 = d.norm2();
        if d2 >= rs * rs {
            if *flags != 0 {
                if PERIODIC && !HERTZ {
                    // the ledger: a contact that opens sheds its spring's
                    // energy (the slip its vanishing normal force would
                    // cause); Hertz springs vanish with the overlap
                    // SAFETY: as above.
                    let (si, sj) = unsafe {
                        (
                            *view.species.get_unchecked(i) as usize,
                            *view.species.get_unchecked(j) as usize,
                        )
                    };
                    *opened = 0.5 * view.table.get(si, sj).kt * hist.norm2();
                }
                *flags = 0;
                *hist = D::V::zero();
            }
            return None;
        }
        let dist = d2.sqrt();
        let nrm = d * (1.0 / dist);
        let delta = rs - dist;
        // δ > f·min(r_i, r_j) written as two tests (the same outcome for
        // f ≥ 0, NaN radii included), without the NaN-aware `min`
        let limit = view.max_overlap_fraction;
        if (delta > limit * ri || delta > limit * rj) && bad.is_none() {
            *bad = Some((i, delta / ri.min(rj)));
        }
        let ai = ri - 0.5 * delta;
        let aj = rj - 0.5 * delta;
        // SAFETY: as above.
        let (vi, vj, wi, wj, mi, mj) = unsafe {
            (
                *view.v.get_unchecked(i),
                *view.v.get_unchecked(j),
                *view.w.get_unchecked(i),
                *view.w.get_unchecked(j),
                *view.inv_m.get_unchecked(i),
                *view.inv_m.get_unchecked(j),
            )
        };
        let mut vc = (vi - vj) - D::cross_av(wi * ai + wj * aj, nrm);
        if PERIODIC && let Some(c) = &self.cell {
            vc += c.affine::<D>(d);
        }
        let p = match view.uniform {
            Some(p) => p,
            // SAFETY: as above.
            None => unsafe {
                view.table.get(
                    *view.species.get_unchecked(i) as usize,
                    *view.species.get_unchecked(j) as usize,
                )
            },
        };
        let input = ContactInput::<D> {
            n: nrm,
            delta,
            vc,
            mstar: 1.0 / (mi + mj),
            rstar: if HERTZ { ri * rj / rs } else { 0.0 },
            slid: *flags & 2 != 0,
        };
        let out = contact_force::<D, HERTZ>(p, &view.contact, view.dt, &input, hist);
        *flags = 1 | ((out.sliding as u8) << 1);
        let nxft = D::cross_vv(nrm, out.ft);
        Some(Hit {
            force: out.force,
            tq_i: nxft * (-ai),
            tq_j: nxft * (-aj),
            first: out.force,
            second: D::V::zero(),
            energy: PairEnergy {
                friction: out.friction,
                damping: out.damping,
                virial: D::V::from_fn(|k| d.get(k) * out.force.get(k)),
                stiffness: D::V::from_fn(|k| {
                    let l2 = d.get(k) * d.get(k);
                    out.stiffness * l2 * l2 / d2
                }),
            },
        })
    }

    /// x_i − x_j (the minimum image when `PERIODIC`), r_j and r_i + r_j of
    /// row `(xi, ri)` and partner `j`: what every distance test of a round
    /// pair starts from.
    #[inline(always)]
    fn separation<const PERIODIC: bool>(
        &self,
        view: &RoundView<'_, D>,
        (xi, ri): (D::V, f64),
        j: usize,
    ) -> (D::V, f64, f64) {
        // SAFETY: j comes from the Verlet list (below len()); every
        // per-particle array has len() entries.
        let (xj, rj) = unsafe { (*view.x.get_unchecked(j), *view.r.get_unchecked(j)) };
        let mut d = xi - xj;
        if PERIODIC && let Some(c) = &self.cell {
            d = c.image::<D>(d);
        }
        (d, rj, ri + rj)
    }

    /// The pair parameters of four pairs (i, j) = (`ii[q]`, `jj[q]`), one
    /// per lane, for the lanes kernels: looked up once when every particle
    /// has one species, else per lane.
    #[inline(always)]
    pub(super) fn lane_params(&self, ii: &[usize; 4], jj: &[usize; 4]) -> ParamLanes {
        let params: [PairParams; 4] = match self.uniform_species {
            Some(s) => [*self.table.get(s as usize, s as usize); 4],
            // SAFETY: i, j < len() (the Verlet list), and `species` has
            // len() entries.
            None => std::array::from_fn(|q| unsafe {
                *self.table.get(
                    *self.species.get_unchecked(ii[q]) as usize,
                    *self.species.get_unchecked(jj[q]) as usize,
                )
            }),
        };
        ParamLanes::of(&params)
    }

    /// Particle `k` as the narrow phase sees it (a shaped world: open, so
    /// its positions need no wrapping).
    #[inline(always)]
    pub(super) fn body(&self, k: usize) -> Body<D::V> {
        Body {
            center: self.x[k],
            axis: D::body_axis(self.orient[k]),
            half: self.half[k],
            cap: self.cap[k],
        }
    }

    /// The kernel of a pair where one particle at least is elongated
    /// ([`crate::shape`]): up to two contact points, each with its own
    /// spring (`hist` the first, `hist2` the second) and the force law at
    /// its point; normal forces off the centre line make torques. Open
    /// worlds only (a shaped particle in a periodic cell is refused).
    #[inline(always)]
    fn shaped_kernel<const HERTZ: bool>(
        &self,
        i: usize,
        j: usize,
        hist: &mut D::V,
        hist2: &mut D::V,
        flags: &mut u8,
        bad: &mut Option<(usize, f64)>,
    ) -> Option<Hit<D>> {
        let Some([bi, bj]) = self.shaped_screen(i, j) else {
            if *flags != 0 {
                *flags = 0;
                *hist = D::V::zero();
                *hist2 = D::V::zero();
            }
            return None;
        };
        // SAFETY: i and j come from the Verlet list (indices below len());
        // every per-particle array has len() entries.
        let (idi, idj, vi, vj, wi, wj, mi, mj, si, sj) = unsafe {
            (
                *self.id.get_unchecked(i),
                *self.id.get_unchecked(j),
                *self.v.get_unchecked(i),
                *self.v.get_unchecked(j),
                *self.w.get_unchecked(i),
                *self.w.get_unchecked(j),
                *self.inv_m.get_unchecked(i),
                *self.inv_m.get_unchecked(j),
                *self.species.get_unchecked(i) as usize,
                *self.species.get_unchecked(j) as usize,
            )
        };
        let points = segment_contacts::<D>(&bi, &bj, idi < idj);
        // the flags of the last evaluation (bit 1 + 2q: point q slid)
        let last = *flags;
        let mstar = 1.0 / (mi + mj);
        let rstar = bi.cap * bj.cap / (bi.cap + bj.cap);
        let p = self.table.get(si, sj);
        let rmin = bi.cap.min(bj.cap);
        // the sums in plain locals (the first point's force is taken as
        // it is, the second added to it)
        let (mut force, mut tq_i, mut tq_j) = (D::V::zero(), D::A::zero(), D::A::zero());
        let mut any = false;
        let mut fl = 0u8;
        let mut split = [D::V::zero(); 2];
        for (q, (cp, h)) in points.points.iter().zip([hist, hist2]).enumerate() {
            let Some(c) = cp else {
                *h = D::V::zero();
                continue;
            };
            if c.delta > self.cfg.max_overlap_fraction * rmin && bad.is_none() {
                *bad = Some((i, c.delta / rmin));
            }
            let (li, lj) = (c.point - bi.center, c.point - bj.center);
            let vc = (vi + D::cross_av(wi, li)) - (vj + D::cross_av(wj, lj));
            let input = ContactInput::<D> {
                n: c.normal,
                delta: c.delta,
                vc,
                mstar,
                rstar: if HERTZ { rstar } else { 0.0 },
                slid: last & (2 << (2 * q)) != 0,
            };
            let out = contact_force::<D, HERTZ>(p, &self.cfg.contact, self.cfg.dt, &input, h);
            fl |= (1 | ((out.sliding as u8) << 1)) << (2 * q);
            split[q] = out.force;
            let (ti, tj) = (D::cross_vv(li, out.force), D::cross_vv(lj, -out.force));
            if any {
                force += out.force;
                tq_i += ti;
                tq_j += tj;
            } else {
                (force, tq_i, tq_j) = (out.force, ti, tj);
                any = true;
            }
        }
        *flags = fl;
        any.then(|| Hit {
            force,
            tq_i,
            tq_j,
            first: split[0],
            second: split[1],
            energy: PairEnergy::default(),
        })
    }

    /// Rows `i0..i1` of the serial loop, for the particles `i0..i1` whose
    /// force and torque slices are `fb`, `tb`: local pairs are evaluated and
    /// accumulated on both sides; block-crossing ones (partner ≥ `i1`) are
    /// read back from `remote` (this block's pass-A results, in pair order).
    ///
    /// Each window of the block's pairs is done in two sweeps. First a
    /// screen without branches over the window's pairs, flat (each pair's
    /// row from the plan, so no row ends), keeps the pairs the kernel must
    /// see: touching now, or at their last evaluation (flags ≠ 0), or
    /// remote; every other pair the kernel would leave after the same
    /// distance test, so the bits are the kernel's. Then the kernel runs
    /// over the kept pairs in pair order; with `LANES` (an open 3D world of
    /// spheres) the kept local pairs go through it four at a time first
    /// (`World::round_lanes`, the same bits per pair), and the pass over
    /// the kept pairs reads their results back. In the drum 86 % of the listed
    /// pairs are apart; the row loop that passed over them one by one
    /// mispredicted at every touching pair and at most row ends, and each
    /// misprediction also emptied the window in which consecutive
    /// contacts' laws overlap (BENCHMARKS.md, session 25).
    ///
    /// A row's own sum is kept in `sums` and added to its particle after
    /// the block's pairs, where the serial loop adds it at the row's end:
    /// every other term of that particle's sum comes from an earlier row
    /// (a row's partners are later particles) or from the incoming remote
    /// pairs before every row, and the walls add theirs after the pass, so
    /// the particle's additions are the serial loop's, in its order.
    /// `sums` is zero on entry and left zero.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn rows_local<
        const HERTZ: bool,
        const PERIODIC: bool,
        const SHAPED: bool,
        const LANES: bool,
    >(
        &self,
        i0: usize,
        i1: usize,
        kbase: usize,
        hist: &mut [D::V],
        hist2: &mut [D::V],
        flags: &mut [u8],
        remote: &[PairForce<D>],
        rec: Option<(&mut [D::V], &mut [D::V])>,
        energy: &mut [PairEnergy<D>],
        fb: &mut [D::V],
        tb: &mut [D::A],
        tch: &mut [u8],
        sums: &mut [(D::V, D::A)],
        bad: &mut Option<(usize, f64)>,
    ) {
        const WINDOW: usize = 256;
        crate::isa::best(
            #[inline(always)]
            || {
                let (start, js) = (&self.nl.start[..], &self.nl.j[..]);
                let rows = &self.plan.row[..];
                let (k_begin, k_end) = (start[i0] as usize, start[i1] as usize);
                assert!(
                    k_end - kbase <= hist.len()
                        && k_end - kbase <= flags.len()
                        && k_end <= rows.len()
                        && k_begin >= kbase
                        && i1 - i0 <= fb.len()
                        && i1 - i0 <= tb.len()
                        && i1 - i0 <= tch.len()
                        && i1 - i0 <= sums.len()
                        && (!SHAPED || k_end - kbase <= hist2.len())
                );
                let mut spare = D::V::zero();
                let mut rcur = 0usize;
                let mut rec = rec;
                let view = RoundView::of(self);
                let mut kept = [0u32; WINDOW];
                // (the lanes: the kept local pairs' places in `kept`, with
                // room for the padding, and their results by place)
                let mut cand = [0u32; WINDOW + 4];
                let mut lane_out = vec![
                    super::round_lanes::RoundOut::<D>::default();
                    if LANES { WINDOW } else { 0 }
                ];
                let mut q = k_begin;
                while q < k_end {
                    let qe = (q + WINDOW).min(k_end);
                    let mut n = 0usize;
                    for k in q..qe {
                        // SAFETY: k < k_end ≤ rows.len(), js.len(); k − kbase <
                        // flags.len() (asserted); n ≤ k − q < WINDOW; the row
                        // i of a listed pair is below len() (list invariant).
                        unsafe {
                            let i = *rows.get_unchecked(k) as usize;
                            let j = *js.get_unchecked(k) as usize;
                            let was = *flags.get_unchecked(k - kbase);
                            let (d, _, rs) =
                                self.separation::<PERIODIC>(&view, view.row_unchecked(i), j);
                            // (the kernel's test: a NaN distance is evaluated)
                            let near = !(d.norm2() >= rs * rs);
                            // (a shaped world's rows, here only without the
                            // lanes, keep every pair: an elongated pair's
                            // first test is the shaped kernel's own screen)
                            let keep = SHAPED | (was != 0) | (j >= i1) | near;
                            *kept.get_unchecked_mut(n) = k as u32;
                            n += keep as usize;
                        }
                    }
                    if LANES {
                        // the kept local pairs four at a time (the last
                        // four filled up with copies of the last one), each
                        // result at its place in `kept`
                        let mut m = 0usize;
                        for (p, &k) in kept[..n].iter().enumerate() {
                            // SAFETY: k < js.len(); m ≤ p < WINDOW.
                            unsafe {
                                *cand.get_unchecked_mut(m) = p as u32;
                                m += ((*js.get_unchecked(k as usize) as usize) < i1) as usize;
                            }
                        }
                        if m > 0 {
                            let last = cand[m - 1];
                            cand[m..m.next_multiple_of(4)].fill(last);
                        }
                        for c in cand[..m.next_multiple_of(4)].chunks_exact(4) {
                            let ss: [usize; 4] = std::array::from_fn(|q| c[q] as usize);
                            let kk: [usize; 4] = std::array::from_fn(|q| kept[ss[q]] as usize);
                            // SAFETY: k < k_end ≤ rows.len(), js.len().
                            let (ii, jj) = unsafe {
                                (
                                    kk.map(|k| *rows.get_unchecked(k) as usize),
                                    kk.map(|k| *js.get_unchecked(k) as usize),
                                )
                            };
                            self.round_lanes::<HERTZ>(
                                &view,
                                ii,
                                jj,
                                kk.map(|k| k - kbase),
                                ss,
                                hist,
                                flags,
                                &mut lane_out,
                            );
                        }
                    }
                    for (p, &k) in kept[..n].iter().enumerate() {
                        let k = k as usize;
                        let o = k - kbase;
                        // SAFETY: o < hist.len(), flags.len() (asserted); i is
                        // the row of pair k, i0 ≤ i < i1 ≤ i0 + sums.len(), and
                        // j < n by the list invariant, j − i0 < i1 − i0 for
                        // local pairs.
                        unsafe {
                            let i = *rows.get_unchecked(k) as usize;
                            let j = *js.get_unchecked(k) as usize;
                            if j >= i1 {
                                let pf = &remote[rcur];
                                rcur += 1;
                                if pf.touching {
                                    let sum = sums.get_unchecked_mut(i - i0);
                                    sum.0 += pf.force;
                                    sum.1 += pf.tq_i;
                                    *tch.get_unchecked_mut(i - i0) = 1;
                                }
                                continue;
                            }
                            let mut opened = 0.0;
                            let touch = if LANES {
                                let e = lane_out.get_unchecked(p);
                                if let Some(ratio) = e.over
                                    && bad.is_none()
                                {
                                    *bad = Some((i, ratio));
                                }
                                e.touching.then(|| Hit {
                                    force: e.force,
                                    tq_i: e.tq_i,
                                    tq_j: e.tq_j,
                                    first: e.force,
                                    second: D::V::zero(),
                                    energy: PairEnergy::default(),
                                })
                            } else {
                                let h2 = if SHAPED {
                                    hist2.get_unchecked_mut(o)
                                } else {
                                    &mut spare
                                };
                                self.pair_kernel::<HERTZ, PERIODIC, SHAPED>(
                                    &view,
                                    i,
                                    view.row(i),
                                    j,
                                    hist.get_unchecked_mut(o),
                                    h2,
                                    flags.get_unchecked_mut(o),
                                    bad,
                                    &mut opened,
                                )
                            };
                            if PERIODIC && opened != 0.0 {
                                energy[o].friction = opened;
                            }
                            if let Some(Hit {
                                force,
                                tq_i,
                                tq_j,
                                first,
                                second,
                                energy: e,
                            }) = touch
                            {
                                if let Some((r, r2)) = rec.as_mut() {
                                    if SHAPED {
                                        r[o] = first;
                                        r2[o] = second;
                                    } else {
                                        r[o] = force;
                                    }
                                }
                                if PERIODIC {
                                    energy[o] = e;
                                }
                                let sum = sums.get_unchecked_mut(i - i0);
                                sum.0 += force;
                                sum.1 += tq_i;
                                *fb.get_unchecked_mut(j - i0) -= force;
                                *tb.get_unchecked_mut(j - i0) += tq_j;
                                *tch.get_unchecked_mut(j - i0) = 1;
                                *tch.get_unchecked_mut(i - i0) = 1;
                            }
                        }
                    }
                    q = qe;
                }
                for ((f, t), s) in fb.iter_mut().zip(tb.iter_mut()).zip(&mut sums[..i1 - i0]) {
                    let (sf, st) = std::mem::replace(s, (D::V::zero(), D::A::zero()));
                    *f += sf;
                    *t += st;
                }
            },
        )
    }

    /// Pair forces into `f` and `t`, in parallel over blocks of consecutive
    /// (spatially sorted) particles. How the module's invariant (the serial
    /// order) is kept:
    ///
    /// - the serial loop adds to particle p first every pair where p is `j`,
    ///   by increasing pair index, then (summed on its own) its own row;
    /// - pairs whose `j` lies in a later block ("remote") are evaluated first
    ///   (pass A) and stored; pass A' subtracts them, in pair order, from the
    ///   particles of the block they point into (they all precede that block's
    ///   own rows, so they come first in the serial order too);
    /// - pass B runs the serial loop inside each block, evaluating the local
    ///   pairs and reading back the stored remote ones for the row sums.
    ///
    /// Every pass mutates only its own block's slices, so no locks, atomics or
    /// shared mutable state are needed. One thread means one block.
    pub(super) fn pair_forces<const HERTZ: bool, const PERIODIC: bool, const SHAPED: bool>(
        &mut self,
    ) -> (Option<(usize, f64)>, Option<(usize, f64)>) {
        let n = self.len();
        // The block partition does not change the result (see above), so it
        // may follow the thread count: one block per thread keeps the remote
        // pairs, and pass A's share of the step, smallest (2 blocks per
        // thread, for rayon to balance, were 3-7 % slower with 2 threads:
        // BENCHMARKS.md, session 20).
        let threads = rayon::current_num_threads();
        let blocks = threads;
        if self.plan.blocks != blocks || self.plan.kb.is_empty() {
            self.plan = BlockPlan::new(&self.nl, n, blocks);
            self.remote_force = vec![PairForce::default(); self.plan.remote.len()];
        }
        let record = self.record;
        let mut hist = std::mem::take(&mut self.hist);
        let mut flags = std::mem::take(&mut self.pflags);
        let mut hist2 = std::mem::take(&mut self.hist2);
        let mut remote_force = std::mem::take(&mut self.remote_force);
        let mut rec_force = std::mem::take(&mut self.rec_force);
        if record && rec_force.len() != hist.len() {
            rec_force = vec![D::V::zero(); hist.len()];
        }
        let mut rec_force2 = std::mem::take(&mut self.rec_force2);
        if SHAPED && record && rec_force2.len() != hist.len() {
            rec_force2 = vec![D::V::zero(); hist.len()];
        }
        let mut f = std::mem::take(&mut self.f);
        let mut t = std::mem::take(&mut self.t);
        let mut touched = std::mem::take(&mut self.touched);
        let mut energy = std::mem::take(&mut self.pair_energy);
        if PERIODIC {
            energy.fill(PairEnergy::default());
        }
        let mut wall_slots = std::mem::take(&mut self.wall_slots);
        let mut wall_slots2 = std::mem::take(&mut self.wall_slots2);
        let mut wall_touch = std::mem::take(&mut self.wall_touch);
        let mut feat = std::mem::take(&mut self.feat);
        let mut row_sums = std::mem::take(&mut self.row_sums);
        if row_sums.len() != n {
            row_sums = vec![(D::V::zero(), D::A::zero()); n];
        }
        let this = &*self;
        let plan = &this.plan;
        let kb = &plan.kb;
        // open worlds keep no ledger, round ones no second springs: an
        // empty slice per block
        let energy_bounds: &[usize] = if PERIODIC { kb } else { &plan.no_ledger };
        let shaped_bounds: &[usize] = if SHAPED { kb } else { &plan.no_ledger };
        fn split_blocks<'a, T>(mut rest: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
            let mut out = Vec::with_capacity(bounds.len());
            for w in bounds.windows(2) {
                let (a, b) = rest.split_at_mut(w[1] - w[0]);
                out.push(a);
                rest = b;
            }
            out
        }
        // pass A: remote pairs, in chunks of about equal length (each
        // pair's evaluation is its own, so any split gives the same bits)
        let bad_a = if plan.remote.is_empty() {
            None
        } else {
            let cp = &plan.chunk_pairs;
            let energy_chunks: &[usize] = if PERIODIC { cp } else { &plan.no_chunk_ledger };
            let shaped_chunks: &[usize] = if SHAPED { cp } else { &plan.no_chunk_ledger };
            // (the first piece of each split lies before the first chunk)
            fn pieces<T>(mut v: Vec<T>) -> Vec<T> {
                v.remove(0);
                v
            }
            pieces(split_blocks(&mut hist, cp))
                .into_par_iter()
                .zip(pieces(split_blocks(&mut flags, cp)))
                .zip(split_blocks(&mut remote_force, &plan.chunk_start))
                .zip(pieces(split_blocks(&mut energy, energy_chunks)))
                .zip(pieces(split_blocks(&mut hist2, shaped_chunks)))
                .enumerate()
                .map(|(c, ((((hb, flb), rf), eb), h2b))| {
                    let mut bad = None;
                    let mut spare = D::V::zero();
                    let view = RoundView::of(this);
                    // compiled for AVX2 where the CPU has it (the same bits)
                    crate::isa::best(
                        #[inline(always)]
                        || {
                            for (slot, &(i, k)) in rf
                                .iter_mut()
                                .zip(&plan.remote[plan.chunk_start[c]..plan.chunk_start[c + 1]])
                            {
                                let o = k as usize - cp[c + 1];
                                let j = this.nl.j[k as usize] as usize;
                                let mut opened = 0.0;
                                let h2 = if SHAPED { &mut h2b[o] } else { &mut spare };
                                let hit = this.pair_kernel::<HERTZ, PERIODIC, SHAPED>(
                                    &view,
                                    i as usize,
                                    view.row(i as usize),
                                    j,
                                    &mut hb[o],
                                    h2,
                                    &mut flb[o],
                                    &mut bad,
                                    &mut opened,
                                );
                                if PERIODIC && opened != 0.0 {
                                    eb[o].friction = opened;
                                }
                                *slot = match hit {
                                    Some(h) => {
                                        if PERIODIC {
                                            eb[o] = h.energy;
                                        }
                                        PairForce {
                                            force: h.force,
                                            tq_i: h.tq_i,
                                            tq_j: h.tq_j,
                                            touching: true,
                                            first: h.first,
                                            second: h.second,
                                        }
                                    }
                                    None => PairForce::default(),
                                };
                            }
                        },
                    );
                    bad
                })
                .reduce(|| None, |a, b| a.or(b))
        };
        // pass B (one parallel region per step for the rest): per block, the
        // incoming remote pairs (by particle, then pair index), the serial loop
        // over local pairs, then the block's wall contacts
        let nw = this.walls.len();
        let pb = &plan.pb;
        let wb: Vec<usize> = pb.iter().map(|&i| i * nw).collect();
        let wb2: Vec<usize> = if SHAPED {
            wb.clone()
        } else {
            vec![0; wb.len()]
        };
        // per-particle feature contacts (multi-contact walls), else empty slices
        let multi = !feat.is_empty();
        let fbounds: Vec<usize> = (0..kb.len())
            .map(|b| if multi { pb[b] } else { 0 })
            .collect();
        let rf_r = &remote_force;
        let recs: Vec<Option<(&mut [D::V], &mut [D::V])>> = if record {
            split_blocks(&mut rec_force, kb)
                .into_iter()
                .zip(split_blocks(&mut rec_force2, shaped_bounds))
                .map(Some)
                .collect()
        } else {
            (0..kb.len() - 1).map(|_| None).collect()
        };
        let (bad_b, bad_w) = split_blocks(&mut hist, kb)
            .into_par_iter()
            .zip(split_blocks(&mut flags, kb))
            .zip(recs)
            .zip(split_blocks(&mut energy, energy_bounds))
            .zip(split_blocks(&mut hist2, shaped_bounds))
            .zip(
                split_blocks(&mut f, pb)
                    .into_par_iter()
                    .zip(split_blocks(&mut t, pb))
                    .zip(split_blocks(&mut touched, pb))
                    .zip(split_blocks(&mut row_sums, pb)),
            )
            .zip(
                split_blocks(&mut wall_slots, &wb)
                    .into_par_iter()
                    .zip(split_blocks(&mut wall_slots2, &wb2))
                    .zip(split_blocks(&mut wall_touch, &wb))
                    .zip(split_blocks(&mut feat, &fbounds)),
            )
            .enumerate()
            .map(
                |(
                    b,
                    (
                        (((((hb, flb), rec), eb), h2b), (((fb, tb), tch), sb)),
                        (((wsb, ws2b), wtb), fcb),
                    ),
                )| {
                    let mut bad = None;
                    let mut badw = None;
                    let (i0, i1) = (pb[b], pb[b + 1]);
                    fb.iter_mut().for_each(|v| *v = D::V::zero());
                    tb.iter_mut().for_each(|v| *v = D::A::zero());
                    for &(po, ri) in
                        &plan.incoming[plan.incoming_start[b]..plan.incoming_start[b + 1]]
                    {
                        let pf = &rf_r[ri as usize];
                        if pf.touching {
                            fb[po as usize] -= pf.force;
                            tb[po as usize] += pf.tq_j;
                            tch[po as usize] = 1;
                        }
                    }
                    let rem = &rf_r[plan.remote_start[b]..plan.remote_start[b + 1]];
                    if SHAPED && !PERIODIC && D::D == 2 && super::shaped::lanes_on() {
                        this.rows_local_shaped::<HERTZ>(
                            i0, i1, kb[b], hb, h2b, flb, rem, rec, fb, tb, tch, &mut bad,
                        );
                    } else if !PERIODIC && !SHAPED && D::D == 3 && super::round_lanes::lanes_on() {
                        this.rows_local::<HERTZ, PERIODIC, SHAPED, true>(
                            i0, i1, kb[b], hb, h2b, flb, rem, rec, eb, fb, tb, tch, sb, &mut bad,
                        );
                    } else {
                        this.rows_local::<HERTZ, PERIODIC, SHAPED, false>(
                            i0, i1, kb[b], hb, h2b, flb, rem, rec, eb, fb, tb, tch, sb, &mut bad,
                        );
                    }
                    if nw > 0 {
                        this.walls_range::<HERTZ>(i0, fb, tb, tch, wsb, ws2b, wtb, &mut badw);
                    }
                    if multi {
                        this.features_range::<HERTZ>(i0, fb, tb, tch, fcb, &mut badw);
                    }
                    (bad, badw)
                },
            )
            .reduce(|| (None, None), |a, b| (a.0.or(b.0), a.1.or(b.1)));
        if record {
            // block-crossing pairs: their forces are in remote_force
            for (r, &(_, k)) in plan.remote.iter().enumerate() {
                if SHAPED {
                    rec_force[k as usize] = remote_force[r].first;
                    rec_force2[k as usize] = remote_force[r].second;
                } else {
                    rec_force[k as usize] = remote_force[r].force;
                }
            }
        }
        self.hist = hist;
        self.pflags = flags;
        self.pair_energy = energy;
        self.remote_force = remote_force;
        self.rec_force = rec_force;
        self.rec_force2 = rec_force2;
        self.hist2 = hist2;
        self.rec_valid = record;
        self.f = f;
        self.t = t;
        self.touched = touched;
        self.wall_slots = wall_slots;
        self.wall_slots2 = wall_slots2;
        self.wall_touch = wall_touch;
        self.feat = feat;
        self.row_sums = row_sums;
        (bad_a.or(bad_b), bad_w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{LawKind, Material, PairParams, PairTable, TangentialDamping};
    use crate::math::{Dim2, Dim3};
    use crate::world::{MassModel, ParticleInit, WorldConfig};

    /// A dense jittered lattice of 17³ spheres or 70² disks (more than four
    /// blocks of `MIN_BLOCK`), nearest neighbours overlapping, with random
    /// velocities and spins, of two species at random or all of species 0.
    fn lattice<D: Dim>(law: LawKind, mixed: bool, rotate: bool) -> World<D> {
        let mat = Material {
            density: 2500.0,
            youngs_modulus: 1e8,
            poisson_ratio: 0.3,
        };
        let mut table = PairTable::new(2);
        let (p00, p11, p01) = match law {
            LawKind::Linear => (
                PairParams::linear(1e3, 290.0, 0.5, 0.5, TangentialDamping::FromKt),
                PairParams::linear(2e3, 400.0, 0.7, 0.3, TangentialDamping::FromKt),
                PairParams::linear(1.5e3, 350.0, 0.6, 0.9, TangentialDamping::EqualNormal),
            ),
            LawKind::HertzMindlin => (
                PairParams::hertz(&mat, &mat, 0.5, 0.5),
                PairParams::hertz(&mat, &mat, 0.7, 0.3),
                PairParams::hertz(&mat, &mat, 0.6, 0.9),
            ),
        };
        table.set(0, 0, p00);
        table.set(1, 1, p11);
        table.set(0, 1, p01);
        let mut cfg = WorldConfig::<D> {
            dt: 2e-6,
            mass_model: MassModel::Sphere,
            ..Default::default()
        };
        cfg.contact.law = law;
        if rotate {
            // the other spring rule, the normal force clipped at zero, and
            // an overlap limit the lattice's closest pairs pass
            cfg.contact.spring_rotation = crate::contact::SpringRotation::Rotate;
            cfg.contact.limit_force = true;
            cfg.max_overlap_fraction = if D::D == 3 { 0.05 } else { 0.02 };
        }
        let mut w = World::new(cfg, table, vec![mat, mat]);
        let mut rng = crate::rng::Rng::new(11);
        // (in 2D the spacing nearer the mean diameter: with four
        // neighbours, the 3D spacing leaves nearly every pair overlapping
        // and none sliding)
        let (m, a) = if D::D == 3 {
            (17usize, 0.00195)
        } else {
            (70, 0.00203)
        };
        for q in 0..m.pow(D::D as u32) {
            let c = [q % m, (q / m) % m, q / (m * m)];
            let x = D::V::from_fn(|k| c[k] as f64 * a + 0.00003 * rng.normal());
            let v = D::V::from_fn(|_| rng.normal()) * 0.05;
            let om = D::A::from_fn(|_| rng.normal()) * 20.0;
            let species = if mixed {
                (rng.uniform() < 0.5) as u32
            } else {
                0
            };
            w.add_particle(ParticleInit {
                id: q as u64,
                position: x,
                velocity: v,
                omega: om,
                radius: 0.001 * (1.0 + 0.05 * rng.uniform()),
                species,
                tag: 0,
            });
        }
        w
    }

    /// The serial loop of the module's invariant, written out plainly over
    /// the list, on copies of the springs and flags.
    #[allow(clippy::type_complexity)]
    fn serial<D: Dim, const HERTZ: bool>(
        w: &World<D>,
    ) -> (
        Vec<D::V>,
        Vec<D::A>,
        Vec<D::V>,
        Vec<u8>,
        Option<(usize, f64)>,
    ) {
        let n = w.len();
        let view = RoundView::of(w);
        let (mut hist, mut flags) = (w.hist.clone(), w.pflags.clone());
        let (mut f, mut t) = (vec![D::V::zero(); n], vec![D::A::zero(); n]);
        let (mut spare, mut bad, mut opened) = (D::V::zero(), None, 0.0);
        for i in 0..n {
            let (mut fo, mut to) = (D::V::zero(), D::A::zero());
            for k in w.nl.start[i] as usize..w.nl.start[i + 1] as usize {
                let j = w.nl.j[k] as usize;
                if let Some(h) = w.pair_kernel::<HERTZ, false, false>(
                    &view,
                    i,
                    view.row(i),
                    j,
                    &mut hist[k],
                    &mut spare,
                    &mut flags[k],
                    &mut bad,
                    &mut opened,
                ) {
                    fo += h.force;
                    to += h.tq_i;
                    f[j] -= h.force;
                    t[j] += h.tq_j;
                }
            }
            f[i] += fo;
            t[i] += to;
        }
        (f, t, hist, flags, bad)
    }

    fn bits<V: Vector>(v: &[V]) -> Vec<u64> {
        V::flat(v).iter().map(|c| c.to_bits()).collect()
    }

    /// The pair pass gives the serial loop's forces, torques, springs,
    /// flags and first overlap report bit for bit with 1, 2 and 4 threads
    /// (1, 2 and 4 blocks, so with pairs crossing blocks), for both laws,
    /// one species or two, projected springs or turned ones with the normal
    /// force clipped, in 3D with the kept pairs in lanes
    /// (`world::round_lanes`) and through the scalar kernel, in 2D (no
    /// lanes there) through the scalar kernel.
    #[test]
    fn pair_pass_is_the_serial_loop_for_any_thread_count() {
        fn check<D: Dim, const HERTZ: bool>(law: LawKind, mixed: bool, rotate: bool) {
            let state = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap()
                .install(|| {
                    let mut w = lattice::<D>(law, mixed, rotate);
                    w.cfg.max_overlap_fraction = 0.4;
                    // springs to carry, some sliding, some contacts opened
                    for _ in 0..40 {
                        w.step().unwrap();
                    }
                    w.save_state()
                });
            // the state, spread by 1 % so that some contacts open in the
            // pass (their springs to clear), as every run below sees it
            let spread = |w: &mut World<D>| {
                w.restore_state(&state).unwrap();
                w.x.iter_mut().for_each(|x| *x = *x * 1.01);
            };
            let mut reference = lattice::<D>(law, mixed, rotate);
            spread(&mut reference);
            let touching = reference.pflags.iter().filter(|&&f| f & 1 != 0).count();
            let sliding = reference.pflags.iter().filter(|&&f| f & 2 != 0).count();
            let pairs = reference.nl.pairs();
            assert!(
                touching > pairs / 10 && touching < pairs && sliding > 0,
                "{}D: {touching} touching, {sliding} sliding of {pairs} pairs",
                D::D
            );
            let (f, t, hist, flags, bad) = serial::<D, HERTZ>(&reference);
            let opened = (reference.pflags.iter().zip(&flags))
                .filter(|&(&a, &b)| a != 0 && b == 0)
                .count();
            assert!(opened > 0 && opened < touching, "{opened} contacts opened");
            assert_eq!(bad.is_some(), rotate, "the overlap limit's test");
            // (2D has the scalar kernel only: BENCHMARKS.md, session 27)
            let kernels: &[bool] = if D::D == 3 { &[false, true] } else { &[true] };
            for &scalar in kernels {
                for threads in [1, 2, 4] {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    let mut w = lattice::<D>(law, mixed, rotate);
                    spread(&mut w);
                    crate::world::force_scalar_round(scalar);
                    let (b, _) = pool.install(|| w.pair_forces::<HERTZ, false, false>());
                    crate::world::force_scalar_round(false);
                    assert_eq!(w.plan.pb.len(), threads + 1);
                    assert_eq!(w.plan.remote.is_empty(), threads == 1);
                    let what = format!(
                        "{}D, {law:?}, mixed {mixed}, rotate {rotate}, scalar {scalar}, {threads} threads",
                        D::D
                    );
                    assert!(bits(&w.f) == bits(&f), "forces, {what}");
                    assert!(bits(&w.t) == bits(&t), "torques, {what}");
                    assert!(bits(&w.hist) == bits(&hist), "springs, {what}");
                    assert!(w.pflags == flags, "flags, {what}");
                    // (with one block, the serial loop's first report;
                    // with more, each block reports its own first)
                    if threads == 1 {
                        assert_eq!(
                            b.map(|(i, r)| (i, r.to_bits())),
                            bad.map(|(i, r)| (i, r.to_bits())),
                            "overlap report, {what}"
                        );
                    } else {
                        assert_eq!(b.is_some(), bad.is_some(), "overlap report, {what}");
                    }
                }
            }
        }
        check::<Dim3, false>(LawKind::Linear, true, false);
        check::<Dim3, false>(LawKind::Linear, false, false);
        check::<Dim3, false>(LawKind::Linear, true, true);
        check::<Dim3, true>(LawKind::HertzMindlin, true, false);
        check::<Dim3, true>(LawKind::HertzMindlin, false, true);
        check::<Dim2, false>(LawKind::Linear, true, false);
        check::<Dim2, false>(LawKind::Linear, false, true);
        check::<Dim2, true>(LawKind::HertzMindlin, true, false);
        check::<Dim2, true>(LawKind::HertzMindlin, false, true);
    }
}
