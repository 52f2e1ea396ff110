//! Cell lists and the Verlet (neighbour) list.
//!
//! Particles are binned into cubic cells of edge ≥ 2 r_max + skin by a counting
//! sort; the cell-major order doubles as the spatial re-sorting order. The Verlet
//! list is a half list in CSR form: row `i` holds every `j > i` within
//! `r_i + r_j + skin`. It is rebuilt when some particle has moved more than
//! half the skin since the last build. Rows are sorted by `j`; the pair pass
//! (`world::pairs`) keeps the serial summation order for any thread count.

use crate::math::{Dim, Vector};
use rayon::prelude::*;

/// Particles per parallel work item. Fixed (not derived from the thread count)
/// so that work splitting never changes results.
pub const CHUNK: usize = 256;

/// Counting-sort binning of particles into a regular grid.
#[derive(Debug, Default, Clone)]
pub struct CellGrid {
    pub origin: [f64; 3],
    pub cell: f64,
    pub dims: [usize; 3],
    /// `cell_start[c]..cell_start[c+1]` indexes `items` for cell `c`.
    pub cell_start: Vec<u32>,
    /// Particle indices, cell-major (stable inside a cell).
    pub items: Vec<u32>,
    /// Cell of every particle.
    pub cell_of: Vec<u32>,
    /// Periodic along every axis (a periodic cell's grid): neighbour cells
    /// wrap around, and an axis of fewer than three cells visits each once.
    pub periodic: bool,
}

impl CellGrid {
    pub fn build<D: Dim>(x: &[D::V], min_cell: f64) -> CellGrid {
        let n = x.len();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in x {
            let c = p.to3();
            for k in 0..D::D {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
        if n == 0 {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let mut cell = min_cell.max(1e-300);
        let mut dims = [1usize; 3];
        loop {
            let mut total = 1usize;
            for k in 0..D::D {
                dims[k] = (((hi[k] - lo[k]) / cell).floor() as usize).saturating_add(1);
                total = total.saturating_mul(dims[k]);
            }
            // keep the grid at most a few cells per particle (escaped particles
            // would otherwise blow the grid up)
            if total <= 4 * n + 64 {
                break;
            }
            cell *= 1.5;
        }
        Self::bin::<D>(x, lo, [cell; 3], dims, false)
    }

    /// The grid of a periodic cell `[0, L₁) × …` whose positions are wrapped
    /// into it: as many cells per axis as fit with edge ≥ `min_cell` (at
    /// least one), at most a few cells per particle.
    pub fn build_periodic<D: Dim>(x: &[D::V], lengths: [f64; 3], min_cell: f64) -> CellGrid {
        let n = x.len();
        let mut cell = min_cell.max(1e-300);
        let mut dims = [1usize; 3];
        loop {
            let mut total = 1usize;
            for k in 0..D::D {
                dims[k] = ((lengths[k] / cell).floor() as usize).max(1);
                total = total.saturating_mul(dims[k]);
            }
            if total <= 4 * n + 64 {
                break;
            }
            cell *= 1.5;
        }
        let mut edge = [1.0; 3];
        for k in 0..D::D {
            edge[k] = lengths[k] / dims[k] as f64;
        }
        Self::bin::<D>(x, [0.0; 3], edge, dims, true)
    }

    /// Counting sort of `x` into the grid of `dims` cells of edges `edge` from `lo`.
    fn bin<D: Dim>(
        x: &[D::V],
        lo: [f64; 3],
        edge: [f64; 3],
        dims: [usize; 3],
        periodic: bool,
    ) -> CellGrid {
        let n = x.len();
        let ncell: usize = dims.iter().product();
        let cell_of: Vec<u32> = x
            .par_iter()
            .with_min_len(CHUNK)
            .map(|p| {
                let c = p.to3();
                let mut idx = 0usize;
                for k in (0..D::D).rev() {
                    let ck = (((c[k] - lo[k]) / edge[k]) as usize).min(dims[k] - 1);
                    idx = idx * dims[k] + ck;
                }
                idx as u32
            })
            .collect();
        let mut count = vec![0u32; ncell + 1];
        for &c in &cell_of {
            count[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; n];
        for i in 0..n {
            let c = cell_of[i] as usize;
            items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        CellGrid {
            origin: lo,
            cell: edge[0],
            dims,
            cell_start: count,
            items,
            cell_of,
            periodic,
        }
    }

    /// Cells adjacent to (and including) cell `c`. (Always inlined: the
    /// list build's AVX2 frame then holds it, see `crate::isa`.)
    #[inline(always)]
    pub fn for_neighbor_cells(&self, c: usize, dim: usize, mut f: impl FnMut(usize)) {
        let mut coord = [0usize; 3];
        let mut rest = c;
        // cell index is x-fastest: idx = (z*dy + y)*dx + x
        for k in 0..dim {
            coord[k] = rest % self.dims[k];
            rest /= self.dims[k];
        }
        if self.periodic {
            // the neighbouring cells of each axis, wrapped, each once
            let mut axes = [[0usize; 3]; 3];
            let mut count = [1usize; 3];
            for k in 0..dim {
                let d = self.dims[k];
                if d >= 3 {
                    axes[k] = [(coord[k] + d - 1) % d, coord[k], (coord[k] + 1) % d];
                    count[k] = 3;
                } else {
                    for (o, a) in axes[k].iter_mut().enumerate().take(d) {
                        *a = o;
                    }
                    count[k] = d;
                }
            }
            for &z in &axes[2][..count[2]] {
                for &y in &axes[1][..count[1]] {
                    for &xx in &axes[0][..count[0]] {
                        f((z * self.dims[1] + y) * self.dims[0] + xx);
                    }
                }
            }
            return;
        }
        let range = |k: usize| {
            if k < dim {
                let lo = coord[k].saturating_sub(1);
                let hi = (coord[k] + 1).min(self.dims[k] - 1);
                (lo, hi)
            } else {
                (0, 0)
            }
        };
        let (z0, z1) = range(2);
        let (y0, y1) = range(1);
        let (x0, x1) = range(0);
        for z in z0..=z1 {
            for y in y0..=y1 {
                for xx in x0..=x1 {
                    f((z * self.dims[1] + y) * self.dims[0] + xx);
                }
            }
        }
    }
}

/// Half Verlet list in CSR form.
#[derive(Debug, Default, Clone)]
pub struct VerletList {
    /// `start[i]..start[i+1]`: the pairs of row i.
    pub start: Vec<u32>,
    /// Partner j (> i) of each pair, ascending within a row.
    pub j: Vec<u32>,
}

/// A candidate partner of the list build: index, cutoff share (radius) and
/// position, gathered once per cell so the particles of a cell scan one
/// contiguous buffer.
#[derive(Copy, Clone)]
struct Candidate<V> {
    j: u32,
    r: f64,
    x: V,
}

impl VerletList {
    pub fn pairs(&self) -> usize {
        self.j.len()
    }

    /// Build from positions and radii with cutoff `r_i + r_j + skin`.
    pub fn build<D: Dim>(x: &[D::V], r: &[f64], skin: f64, grid: &CellGrid) -> VerletList {
        Self::build_with::<D>(x, r, skin, grid, |d| d)
    }

    /// As [`VerletList::build`], measuring separations `x_i − x_j` through
    /// `image` (a periodic cell's minimum image).
    ///
    /// The particles of one cell share their candidates (the items of the
    /// neighbouring cells that can lie above them): they are gathered with
    /// their positions and radii once per run of consecutive particles in
    /// the same cell (after the spatial re-sort a cell's particles are
    /// consecutive), so each particle scans one contiguous buffer.
    pub fn build_with<D: Dim>(
        x: &[D::V],
        r: &[f64],
        skin: f64,
        grid: &CellGrid,
        image: impl Fn(D::V) -> D::V + Sync,
    ) -> VerletList {
        Self::build_filtered::<D>(x, r, skin, grid, image, |_, _| true)
    }

    /// As [`VerletList::build_with`], keeping of the pairs within the
    /// bounding cutoff only those that `keep(i, j)` accepts (elongated
    /// shapes: those whose cores lie within the skin of touching).
    pub fn build_filtered<D: Dim>(
        x: &[D::V],
        r: &[f64],
        skin: f64,
        grid: &CellGrid,
        image: impl Fn(D::V) -> D::V + Sync,
        keep: impl Fn(usize, usize) -> bool + Sync,
    ) -> VerletList {
        let n = x.len();
        let rows: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let lo = c * CHUNK;
                let hi = ((c + 1) * CHUNK).min(n);
                let mut counts = Vec::with_capacity(hi - lo);
                let mut js: Vec<u32> = Vec::with_capacity((hi - lo) * 8);
                let mut cand: Vec<Candidate<D::V>> = Vec::with_capacity(128);
                let mut cand_cell = u32::MAX;
                // compiled for AVX2 where the CPU has it (the same list)
                crate::isa::best(
                    #[inline(always)]
                    || {
                        for i in lo..hi {
                            let before = js.len();
                            let ci = grid.cell_of[i];
                            if ci != cand_cell {
                                cand_cell = ci;
                                // the neighbouring cells' items that can be partners of
                                // this cell's particles: a cell's items ascend, so a
                                // cell whose last item is not above this cell's first
                                // holds none (after the re-sort, about half the cells)
                                let s0 = grid.cell_start[ci as usize] as usize;
                                let first = grid.items[s0];
                                cand.clear();
                                grid.for_neighbor_cells(ci as usize, D::D, |cell| {
                                    let s = grid.cell_start[cell] as usize;
                                    let e = grid.cell_start[cell + 1] as usize;
                                    if s < e && grid.items[e - 1] > first {
                                        cand.extend(grid.items[s..e].iter().map(|&j| Candidate {
                                            j,
                                            r: r[j as usize],
                                            x: x[j as usize],
                                        }));
                                    }
                                });
                            }
                            let xi = x[i];
                            let ri = r[i] + skin;
                            // every candidate is written at the row's end and
                            // kept by advancing the length when it is a partner:
                            // no branch on the test, which the predictor cannot
                            // learn (about one candidate in ten passes)
                            js.reserve(cand.len());
                            let mut len = before;
                            let out = js.as_mut_ptr();
                            for c in &cand {
                                let cut = ri + c.r;
                                let near =
                                    (c.j as usize > i) & (image(xi - c.x).norm2() < cut * cut);
                                // (`keep` is only asked about near pairs)
                                let partner = near && keep(i, c.j as usize);
                                // SAFETY: len < before + cand.len() ≤ capacity
                                // (reserved above): one write per candidate
                                unsafe { out.add(len).write(c.j) };
                                len += partner as usize;
                            }
                            // SAFETY: the first len entries are written (the
                            // row's partners, after the earlier rows')
                            unsafe { js.set_len(len) };
                            // sorted rows: the serial summation order, and history
                            // lookup by binary search
                            js[before..].sort_unstable();
                            counts.push((js.len() - before) as u32);
                        }
                    },
                );
                (counts, js)
            })
            .collect();
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        let total: usize = rows.iter().map(|r| r.1.len()).sum();
        let mut j = Vec::with_capacity(total);
        for (counts, js) in rows {
            for c in counts {
                let last = *start.last().unwrap();
                start.push(last + c);
            }
            j.extend_from_slice(&js);
        }
        VerletList { start, j }
    }

    /// Pair index of (i, j) with i < j, if listed (a particle added since
    /// this list was built has none).
    #[inline]
    pub fn find(&self, i: usize, j: u32) -> Option<usize> {
        if i + 1 >= self.start.len() {
            return None;
        }
        let s = self.start[i] as usize;
        let e = self.start[i + 1] as usize;
        self.j[s..e].binary_search(&j).ok().map(|o| s + o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Dim3;
    use nalgebra::Vector3;

    #[test]
    fn list_matches_brute_force() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 600;
        let x: Vec<Vector3<f64>> = (0..n)
            .map(|_| Vector3::new(rnd(), rnd(), 0.5 * rnd()))
            .collect();
        let r: Vec<f64> = (0..n).map(|_| 0.02 + 0.02 * rnd()).collect();
        let skin = 0.01;
        let grid = CellGrid::build::<Dim3>(&x, 2.0 * 0.04 + skin);
        let nl = VerletList::build::<Dim3>(&x, &r, skin, &grid);
        let mut brute = 0;
        for i in 0..n {
            for j in i + 1..n {
                let cut = r[i] + r[j] + skin;
                if (x[i] - x[j]).norm_squared() < cut * cut {
                    brute += 1;
                    assert!(nl.find(i, j as u32).is_some(), "missing pair {i} {j}");
                }
            }
        }
        assert_eq!(brute, nl.pairs());
        // rows ascending, partners above their row
        for i in 0..n {
            let row = &nl.j[nl.start[i] as usize..nl.start[i + 1] as usize];
            assert!(row.windows(2).all(|w| w[0] < w[1]), "row {i} not sorted");
            assert!(row.iter().all(|&j| j as usize > i));
        }
    }
}
