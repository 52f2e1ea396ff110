//! Neighbour-list rebuild and the spatial (Morton) re-sort of the particles,
//! with the tangential histories carried across both.

use super::{BlockPlan, PairEnergy, World};
use crate::math::{Dim, Vector};
use crate::neighbor::{CHUNK, CellGrid, VerletList};
use crate::shape::segment_distance2;
use rayon::prelude::*;

impl<D: Dim> World<D> {
    pub(super) fn effective_skin(&self) -> f64 {
        if let Some(s) = self.cfg.skin {
            return s;
        }
        // default: 10 % of the largest diameter
        0.2 * self.r.iter().cloned().fold(0.0, f64::max)
    }

    pub(super) fn r_max(&self) -> f64 {
        self.r.iter().cloned().fold(0.0, f64::max)
    }

    /// x_i − x_j as the contacts see it: the minimum image in a periodic cell.
    #[inline]
    pub(super) fn image(&self, d: D::V) -> D::V {
        match &self.cell {
            Some(c) => c.image::<D>(d),
            None => d,
        }
    }

    /// The positions, wrapped into the periodic cell.
    pub(super) fn wrapped_positions(&self) -> Vec<D::V> {
        match &self.cell {
            Some(c) => self
                .x
                .iter()
                .map(|p| D::V::from_fn(|k| crate::domain::wrap_component(p.get(k), c.lengths[k])))
                .collect(),
            None => self.x.clone(),
        }
    }

    /// The cell grid of positions `x` (wrapped, in a periodic world).
    pub(super) fn grid_of(&self, x: &[D::V], cell: f64) -> CellGrid {
        match &self.cell {
            Some(c) => CellGrid::build_periodic::<D>(x, c.lengths, cell),
            None => CellGrid::build::<D>(x, cell),
        }
    }

    /// The Verlet list of positions `x` binned in `grid`. In a shaped world
    /// a pair with an elongated particle is listed only while the cores are
    /// within the caps plus the skin: an rcr fills a third of its bounding
    /// circle, and the bounding circles alone would list five times the
    /// pairs (BENCHMARKS.md). (Shaped worlds are open: no periodic image.)
    pub(super) fn list_of(&self, x: &[D::V], skin: f64, grid: &CellGrid) -> VerletList {
        match &self.cell {
            Some(c) => VerletList::build_with::<D>(x, &self.r, skin, grid, |d| c.image::<D>(d)),
            // (an open world: `x` are the particles' own positions)
            None if self.shaped() => VerletList::build_filtered::<D>(
                x,
                &self.r,
                skin,
                grid,
                |d| d,
                |i, j| {
                    if self.half[i] == 0.0 && self.half[j] == 0.0 {
                        return true;
                    }
                    let reach = self.cap[i] + self.cap[j] + skin;
                    segment_distance2(&self.body(i), &self.body(j)) < reach * reach
                },
            ),
            None => VerletList::build::<D>(x, &self.r, skin, grid),
        }
    }

    /// Reorder every per-particle array: new index k takes old index `sel[k]`
    /// (`sel` may drop particles). Pair state must be rebuilt afterwards.
    pub(super) fn permute(&mut self, sel: &[usize]) {
        fn take<T: Copy + Send + Sync>(v: &mut Vec<T>, sel: &[usize]) {
            let nv: Vec<T> = sel.par_iter().with_min_len(CHUNK).map(|&k| v[k]).collect();
            *v = nv;
        }
        // the `nw` slots of each particle: an indexed collect, written in
        // place into one allocation (a flattening collect would gather
        // pieces first and hold the slots twice over on top of the old ones)
        fn take_slots<T: Copy + Send + Sync>(old: &[T], sel: &[usize], nw: usize) -> Vec<T> {
            (0..sel.len() * nw)
                .into_par_iter()
                .with_min_len(CHUNK * nw)
                .map(|q| old[sel[q / nw] * nw + q % nw])
                .collect()
        }
        take(&mut self.id, sel);
        take(&mut self.x, sel);
        take(&mut self.v, sel);
        take(&mut self.w, sel);
        take(&mut self.f, sel);
        take(&mut self.t, sel);
        take(&mut self.r, sel);
        take(&mut self.inv_m, sel);
        take(&mut self.inv_i, sel);
        take(&mut self.species, sel);
        self.note_species();
        take(&mut self.tag, sel);
        take(&mut self.touched, sel);
        take(&mut self.x_ref, sel);
        take(&mut self.orient, sel);
        let nw = self.walls.len();
        if self.shaped() {
            take(&mut self.half, sel);
            take(&mut self.cap, sel);
            take(&mut self.orient_ref, sel);
            if nw > 0 {
                self.wall_slots2 = take_slots(&self.wall_slots2, sel, nw);
            }
        }
        if nw > 0 {
            self.wall_slots = take_slots(&self.wall_slots, sel, nw);
            self.wall_touch = self
                .wall_slots
                .par_iter()
                .with_min_len(CHUNK)
                .map(|s| s.flags & 1)
                .collect();
            // a shaped particle's + end touching counts too
            for (t, s) in self.wall_touch.iter_mut().zip(&self.wall_slots2) {
                *t |= s.flags & 1;
            }
        }
        if !self.feat.is_empty() {
            let mut old = std::mem::take(&mut self.feat);
            self.feat = sel.iter().map(|&k| std::mem::take(&mut old[k])).collect();
            let mut old = std::mem::take(&mut self.feat_cand);
            self.feat_cand = sel.iter().map(|&k| std::mem::take(&mut old[k])).collect();
        }
    }

    /// Rebuild the Verlet list (optionally re-sorting particles by cell) and
    /// carry every tangential history across.
    pub(super) fn rebuild(&mut self) {
        self.skin = self.effective_skin();
        let cell = 2.0 * self.r_max() + self.skin;
        self.wrap_into_cell();
        if let Some(c) = self.cell.as_mut() {
            c.cutoff = cell;
            c.mass = self.inv_m.iter().map(|m| 1.0 / m).sum();
        }
        let mut grid = self.grid_of(&self.x, cell);
        let resort = self.cfg.resort_every > 0 && self.rebuilds % self.cfg.resort_every as u64 == 0;
        let n = self.len();
        // old index of each new index
        let old_of: Vec<u32> = if resort {
            // Z-order (Morton) of the cells: neighbours in every direction stay
            // close in memory, not only along x as with cell-major order
            let spread = |mut v: u64| {
                let mut out = 0u64;
                for b in 0..21 {
                    out |= ((v & 1) << (b * 3)) as u64;
                    v >>= 1;
                }
                out
            };
            let mut keyed: Vec<(u64, u32)> = (0..n)
                .into_par_iter()
                .with_min_len(CHUNK)
                .map(|k| {
                    let c = grid.cell_of[k] as usize;
                    let (cx, cy, cz) = (
                        c % grid.dims[0],
                        (c / grid.dims[0]) % grid.dims[1],
                        c / (grid.dims[0] * grid.dims[1]),
                    );
                    (
                        spread(cx as u64) | (spread(cy as u64) << 1) | (spread(cz as u64) << 2),
                        k as u32,
                    )
                })
                .collect();
            keyed.par_sort_unstable();
            let order: Vec<usize> = keyed.iter().map(|&(_, k)| k as usize).collect();
            // (the keys are done with: the re-sort's peak is the permute)
            drop(keyed);
            self.permute(&order);
            let old_of: Vec<u32> = order.iter().map(|&k| k as u32).collect();
            // re-bin in the new order (cheap; keeps the grid consistent)
            grid = self.grid_of(&self.x, cell);
            old_of
        } else {
            (0..n as u32).collect()
        };
        let nl = self.list_of(&self.x, self.skin, &grid);
        let old_nl = std::mem::take(&mut self.nl);
        let old_hist = std::mem::take(&mut self.hist);
        let old_flags = std::mem::take(&mut self.pflags);
        let old_hist2 = std::mem::take(&mut self.hist2);
        let shaped = self.shaped();
        // only the old list's touching pairs carry a spring: each is looked
        // up in the new list (a pair whose order flipped in the re-sort
        // turns its spring round: it is stored as seen from the lower
        // index). The old list and its histories are dropped before the new
        // histories are allocated, so the two never take room side by side
        // (per chunk of old rows, scattered from there: no concatenated copy)
        let moved: Vec<Vec<(usize, D::V, D::V, u8)>> = if old_hist.is_empty() {
            vec![]
        } else {
            let mut new_of = vec![u32::MAX; n];
            for (k, &o) in old_of.iter().enumerate() {
                new_of[o as usize] = k as u32;
            }
            let old_rows = old_nl.start.len().saturating_sub(1);
            (0..old_rows.div_ceil(CHUNK))
                .into_par_iter()
                .map(|c| {
                    let (a0, a1) = (c * CHUNK, ((c + 1) * CHUNK).min(old_rows));
                    let mut out = vec![];
                    for a in a0..a1 {
                        for ok in old_nl.start[a] as usize..old_nl.start[a + 1] as usize {
                            if old_flags[ok] & 5 == 0 {
                                continue;
                            }
                            let (ni, nj) = (new_of[a], new_of[old_nl.j[ok] as usize]);
                            if ni == u32::MAX || nj == u32::MAX {
                                continue;
                            }
                            let (i, j, sign) = if ni < nj {
                                (ni, nj, 1.0)
                            } else {
                                (nj, ni, -1.0)
                            };
                            if let Some(k) = nl.find(i as usize, j) {
                                // (a two-point contact's points are ordered by
                                // the lower id's axis: the flip keeps them)
                                let h2 = old_hist2.get(ok).map_or(D::V::zero(), |&h| h * sign);
                                out.push((k, old_hist[ok] * sign, h2, old_flags[ok]));
                            }
                        }
                    }
                    out
                })
                .collect()
        };
        drop((old_nl, old_of));
        // the new springs and flags in the old ones' allocations, cleared,
        // where they are large enough (else fresh ones, the old dropped
        // first, as before) instead of 1.5 MB of fresh zeroed springs at
        // every rebuild of the Hooke drum
        fn cleared<T: Copy>(mut v: Vec<T>, len: usize, zero: T) -> Vec<T> {
            if v.capacity() < len {
                drop(v);
                return vec![zero; len];
            }
            v.clear();
            v.resize(len, zero);
            v
        }
        let mut hist2 = cleared(old_hist2, if shaped { nl.pairs() } else { 0 }, D::V::zero());
        let mut hist = cleared(old_hist, nl.pairs(), D::V::zero());
        let mut flags = cleared(old_flags, nl.pairs(), 0u8);
        for (k, h, h2, fl) in moved.into_iter().flatten() {
            hist[k] = h;
            flags[k] = fl;
            if shaped {
                hist2[k] = h2;
            }
        }
        // the recorded forces take room only while recording (the pair
        // pass sizes them)
        self.rec_force = vec![];
        self.rec_force2 = vec![];
        self.hist2 = hist2;
        if self.cell.is_some() {
            self.pair_energy = vec![PairEnergy::default(); hist.len()];
        }
        self.rec_valid = false;
        self.plan = BlockPlan::default();
        self.hist = hist;
        self.pflags = flags;
        self.nl = nl;
        self.x_ref.clone_from(&self.x);
        if shaped {
            self.orient_ref.clone_from(&self.orient);
        }
        self.wall_candidates();
        self.rebuilds += 1;
        self.need_rebuild = false;
    }
}
