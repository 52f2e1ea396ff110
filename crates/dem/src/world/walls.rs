//! Walls inside the world: per-wall candidate lists, the wall contacts of a
//! block of particles, and moving walls.

use super::World;
use crate::contact::{ContactInput, contact_force};
use crate::math::Dim;
use crate::neighbor::CHUNK;
use rayon::prelude::*;

/// Per (particle, wall) state.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct WallSlot<D: Dim> {
    pub hist: D::V,
    pub force: D::V,
    pub flags: u8,
}

impl<D: Dim> World<D> {
    /// Rebuild the per-wall candidate lists and drop stale wall state of
    /// particles that are now too far to touch.
    pub(super) fn wall_candidates(&mut self) {
        let nw = self.walls.len();
        let margin = self.skin.max(1e-12);
        let r_plus: Vec<f64> = self.r.iter().map(|r| r + margin).collect();
        let (x, walls) = (&self.x, &self.walls);
        self.wall_cand = walls
            .iter()
            .map(|w| {
                let parts: Vec<Vec<u32>> = x
                    .par_chunks(CHUNK)
                    .zip(r_plus.par_chunks(CHUNK))
                    .enumerate()
                    .map(|(c, (xc, rc))| {
                        let mut hits = Vec::new();
                        w.probe_batch(xc, rc, &mut hits);
                        hits.iter().map(|&(o, _)| (c * CHUNK) as u32 + o).collect()
                    })
                    .collect();
                parts.concat()
            })
            .collect();
        for k in 0..self.len() {
            for wi in 0..nw {
                let s = k * nw + wi;
                if self.wall_touch[s] != 0 && self.wall_cand[wi].binary_search(&(k as u32)).is_err()
                {
                    self.wall_touch[s] = 0;
                    self.wall_slots[s] = WallSlot::default();
                }
            }
        }
    }

    /// Wall contacts of the particles `p0..p0 + fb.len()`, added to their
    /// forces and torques after the pair sums (walls outer, particles inner:
    /// each particle adds its wall forces in wall order).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn walls_range<const HERTZ: bool>(
        &self,
        p0: usize,
        fb: &mut [D::V],
        tb: &mut [D::A],
        tch: &mut [u8],
        wc: &mut [WallSlot<D>],
        tw: &mut [u8],
        bad: &mut Option<(usize, f64)>,
    ) {
        let nw = self.walls.len();
        let len = fb.len();
        let (x, v, w, r) = (&self.x, &self.v, &self.w, &self.r);
        for (wi, wall) in self.walls.iter().enumerate() {
            let cand = &self.wall_cand[wi];
            let lo = cand.partition_point(|&k| (k as usize) < p0);
            let hi = cand.partition_point(|&k| (k as usize) < p0 + len);
            for &k in &cand[lo..hi] {
                let p = k as usize;
                let o = p - p0;
                let Some(pr) = wall.probe(x[p], r[p]) else {
                    if tw[o * nw + wi] != 0 {
                        tw[o * nw + wi] = 0;
                        wc[o * nw + wi] = WallSlot::default();
                    }
                    continue;
                };
                let slot = &mut wc[o * nw + wi];
                if pr.delta > self.cfg.max_overlap_fraction * r[p] && bad.is_none() {
                    *bad = Some((p, pr.delta / r[p]));
                }
                let a = r[p] - 0.5 * pr.delta;
                let xc = x[p] - pr.normal * a;
                let vc = v[p] - D::cross_av(w[p] * a, pr.normal) - wall.velocity_at(xc);
                let par = self
                    .table
                    .get(self.species[p] as usize, self.wall_species[wi] as usize);
                let input = ContactInput::<D> {
                    n: pr.normal,
                    delta: pr.delta,
                    vc,
                    mstar: 1.0 / self.inv_m[p],
                    rstar: r[p],
                };
                let out = contact_force::<D, HERTZ>(
                    par,
                    &self.cfg.contact,
                    self.cfg.dt,
                    &input,
                    &mut slot.hist,
                );
                fb[o] += out.force;
                tb[o] += D::cross_vv(pr.normal, out.ft) * (-a);
                slot.force = out.force;
                slot.flags = 1 | ((out.sliding as u8) << 1);
                tw[o * nw + wi] = 1;
                tch[o] = 1;
            }
        }
    }

    /// Move every wall for the step from `time` to `time + dt` (servo walls,
    /// meshes; the analytic walls' `advance` does nothing). Called by
    /// [`World::step`] first, so that no loop over steps can forget it.
    pub(super) fn advance_walls(&mut self) {
        let (t, dt) = (self.time, self.cfg.dt);
        for w in &mut self.walls {
            w.advance(t, dt);
        }
    }
}
