//! Walls inside the world: per-wall candidate lists, the wall contacts of a
//! block of particles, and moving walls.

use super::World;
use crate::contact::{ContactInput, ContactOutput, contact_force};
use crate::math::{Dim, Vector};
use crate::neighbor::CHUNK;
use crate::wall::WallLoad;
use rayon::prelude::*;

/// One particle's contact with one feature of a multi-contact wall (mesh).
#[derive(Copy, Clone, Debug)]
pub(crate) struct FeatureContact<D: Dim> {
    pub wall: u32,
    pub feature: u64,
    /// Tangential spring.
    pub hist: D::V,
    /// Force on the particle at the last evaluation.
    pub force: D::V,
    pub normal: D::V,
    pub delta: f64,
    pub sliding: bool,
}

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
                if w.multi_contact() {
                    return vec![];
                }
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
        let multi: Vec<usize> = (0..nw).filter(|&wi| walls[wi].multi_contact()).collect();
        if !multi.is_empty() {
            let r = &self.r;
            self.feat_cand = (0..x.len())
                .into_par_iter()
                .with_min_len(CHUNK)
                .map(|k| {
                    let mut out = vec![];
                    let mut buf = vec![];
                    for &wi in &multi {
                        buf.clear();
                        walls[wi].candidates(x[k], r[k] + margin, &mut buf);
                        out.extend(buf.iter().map(|&(f, d)| (wi as u32, f, d)));
                    }
                    out
                })
                .collect();
        }
        for w in &mut self.walls {
            w.mark_candidates();
        }
        self.wall_moved.iter_mut().for_each(|m| *m = 0.0);
        for k in 0..self.len() {
            for wi in 0..nw {
                let s = k * nw + wi;
                if self.wall_touch[s] != 0 && self.wall_cand[wi].binary_search(&(k as u32)).is_err()
                {
                    self.wall_touch[s] = 0;
                    self.wall_slots[s] = WallSlot::default();
                    if let Some(s2) = self.wall_slots2.get_mut(s) {
                        *s2 = WallSlot::default();
                    }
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
        wc2: &mut [WallSlot<D>],
        tw: &mut [u8],
        bad: &mut Option<(usize, f64)>,
    ) {
        // compiled for AVX2 where the CPU has it (the same bits); the
        // walls' own probes, reached through `dyn Wall`, stay baseline
        crate::isa::best(
            #[inline(always)]
            || {
                let nw = self.walls.len();
                let len = fb.len();
                let (x, r) = (&self.x, &self.r);
                let shaped = self.shaped();
                // every candidate's probe, one dynamic call per wall (an
                // elongated particle's is not used: its ends are probed
                // apart), into one buffer reserved once per call
                let mut hits = Vec::new();
                for (wi, wall) in self.walls.iter().enumerate() {
                    let cand = &self.wall_cand[wi];
                    let lo = cand.partition_point(|&k| (k as usize) < p0);
                    let hi = cand.partition_point(|&k| (k as usize) < p0 + len);
                    hits.clear();
                    hits.reserve(hi - lo);
                    wall.probe_indexed(&cand[lo..hi], x, r, &mut hits);
                    let mut next = hits.iter().peekable();
                    for (q, &k) in cand[lo..hi].iter().enumerate() {
                        let p = k as usize;
                        let o = p - p0;
                        let probe = next.next_if(|h| h.0 as usize == q).map(|h| h.1);
                        if shaped && self.half[p] > 0.0 {
                            let s = o * nw + wi;
                            let touch = self.end_contacts::<HERTZ>(
                                p,
                                wi,
                                [&mut wc[s], &mut wc2[s]],
                                (&mut fb[o], &mut tb[o]),
                                bad,
                            );
                            tw[s] = touch as u8;
                            if touch {
                                tch[o] = 1;
                            }
                            continue;
                        }
                        let Some(pr) = probe else {
                            if tw[o * nw + wi] != 0 {
                                tw[o * nw + wi] = 0;
                                wc[o * nw + wi] = WallSlot::default();
                            }
                            continue;
                        };
                        let slot = &mut wc[o * nw + wi];
                        let out = self.wall_contact::<HERTZ>(
                            p,
                            wi,
                            pr.normal,
                            pr.delta,
                            slot.flags & 2 != 0,
                            &mut slot.hist,
                            (&mut fb[o], &mut tb[o]),
                            bad,
                        );
                        slot.force = out.force;
                        slot.flags = 1 | ((out.sliding as u8) << 1);
                        tw[o * nw + wi] = 1;
                        tch[o] = 1;
                    }
                }
            },
        )
    }

    /// One particle–wall contact (either kind of wall): the force law at the
    /// contact point midway through the overlap, with the wall's surface
    /// velocity there; adds force and torque to the particle's sums and
    /// flags an overlap beyond the blow-up criterion.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn wall_contact<const HERTZ: bool>(
        &self,
        p: usize,
        wi: usize,
        normal: D::V,
        delta: f64,
        slid: bool,
        hist: &mut D::V,
        (f, t): (&mut D::V, &mut D::A),
        bad: &mut Option<(usize, f64)>,
    ) -> ContactOutput<D> {
        let (x, v, w, r) = (&self.x, &self.v, &self.w, &self.r);
        if delta > self.cfg.max_overlap_fraction * r[p] && bad.is_none() {
            *bad = Some((p, delta / r[p]));
        }
        let a = r[p] - 0.5 * delta;
        let xc = x[p] - normal * a;
        let vc = v[p] - D::cross_av(w[p] * a, normal) - self.walls[wi].velocity_at(xc);
        let par = self
            .table
            .get(self.species[p] as usize, self.wall_species[wi] as usize);
        let input = ContactInput::<D> {
            n: normal,
            delta,
            vc,
            mstar: 1.0 / self.inv_m[p],
            rstar: r[p],
            slid,
        };
        let out = contact_force::<D, HERTZ>(par, &self.cfg.contact, self.cfg.dt, &input, hist);
        *f += out.force;
        *t += D::cross_vv(normal, out.ft) * (-a);
        out
    }

    /// The contacts of an elongated particle `p` with analytic wall `wi`:
    /// those of its segment's two end disks (a convex wall touches a
    /// rounded segment nowhere else first; a segment parallel to a plane
    /// rests on both ends), the − end's in `slots[0]`, the + end's in
    /// `slots[1]`, each with its spring. Whether either touches.
    #[allow(clippy::too_many_arguments)]
    fn end_contacts<const HERTZ: bool>(
        &self,
        p: usize,
        wi: usize,
        slots: [&mut WallSlot<D>; 2],
        (f, t): (&mut D::V, &mut D::A),
        bad: &mut Option<(usize, f64)>,
    ) -> bool {
        let axis = D::body_axis(self.orient[p]);
        let (cap, half) = (self.cap[p], self.half[p]);
        let wall = &self.walls[wi];
        let par = self
            .table
            .get(self.species[p] as usize, self.wall_species[wi] as usize);
        let mut any = false;
        for (slot, s) in slots.into_iter().zip([-half, half]) {
            let Some(pr) = wall.probe(self.x[p] + axis * s, cap) else {
                *slot = WallSlot::default();
                continue;
            };
            if pr.delta > self.cfg.max_overlap_fraction * cap && bad.is_none() {
                *bad = Some((p, pr.delta / cap));
            }
            let lever = axis * s - pr.normal * (cap - 0.5 * pr.delta);
            let xc = self.x[p] + lever;
            let vc = self.v[p] + D::cross_av(self.w[p], lever) - wall.velocity_at(xc);
            let input = ContactInput::<D> {
                n: pr.normal,
                delta: pr.delta,
                vc,
                mstar: 1.0 / self.inv_m[p],
                rstar: cap,
                slid: slot.flags & 2 != 0,
            };
            let out = contact_force::<D, HERTZ>(
                par,
                &self.cfg.contact,
                self.cfg.dt,
                &input,
                &mut slot.hist,
            );
            *f += out.force;
            *t += D::cross_vv(lever, out.force);
            slot.force = out.force;
            slot.flags = 1 | ((out.sliding as u8) << 1);
            any = true;
        }
        any
    }

    /// Contacts of the particles `p0..p0 + fb.len()` with the features of
    /// multi-contact walls, after their analytic wall contacts. Each particle's
    /// new contacts take the tangential spring of its old contact with the
    /// same feature, else of an unclaimed old contact with an adjacent
    /// feature of the same wall (a contact passing from one triangle to the
    /// next keeps its history); forces are added in (wall, feature) order.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn features_range<const HERTZ: bool>(
        &self,
        p0: usize,
        fb: &mut [D::V],
        tb: &mut [D::A],
        tch: &mut [u8],
        fc: &mut [Vec<FeatureContact<D>>],
        bad: &mut Option<(usize, f64)>,
    ) {
        // compiled for AVX2 where the CPU has it (the same bits); the
        // walls' own probes, reached through `dyn Wall`, stay baseline
        crate::isa::best(
            #[inline(always)]
            || {
                let (x, r) = (&self.x, &self.r);
                let mut probes = Vec::new();
                let mut feats = Vec::new();
                let mut new: Vec<FeatureContact<D>> = Vec::new();
                // (scratch of the block, reused by every particle: which old
                // contacts gave away their spring, which new ones kept their own)
                let (mut claimed, mut own) = (Vec::new(), Vec::new());
                for o in 0..fb.len() {
                    let p = p0 + o;
                    let cands = &self.feat_cand[p];
                    if cands.is_empty() {
                        fc[o].clear();
                        continue;
                    }
                    new.clear();
                    // (a periodic cell's affine drift is not in x − x_ref: test all)
                    let moved = if self.cell.is_some() {
                        f64::INFINITY
                    } else {
                        (x[p] - self.x_ref[p]).norm()
                    };
                    let mut i = 0;
                    while i < cands.len() {
                        let wi = cands[i].0;
                        // features that cannot be within r yet are not tested
                        let reach = r[p] + moved + self.wall_moved[wi as usize];
                        feats.clear();
                        while i < cands.len() && cands[i].0 == wi {
                            if cands[i].2 < reach {
                                feats.push(cands[i].1);
                            }
                            i += 1;
                        }
                        if feats.is_empty() {
                            continue;
                        }
                        probes.clear();
                        self.walls[wi as usize].probe_features(x[p], r[p], &feats, &mut probes);
                        new.extend(probes.iter().map(|pr| FeatureContact {
                            wall: wi,
                            feature: pr.feature,
                            hist: D::V::zero(),
                            force: D::V::zero(),
                            normal: pr.normal,
                            delta: pr.delta,
                            sliding: false,
                        }));
                    }
                    let old = &fc[o];
                    if !new.is_empty() && !old.is_empty() {
                        // springs: the same feature first, then an adjacent one
                        claimed.clear();
                        claimed.resize(old.len(), false);
                        own.clear();
                        own.resize(new.len(), false);
                        for (a, c) in new.iter_mut().enumerate() {
                            if let Some(b) = old
                                .iter()
                                .position(|q| q.wall == c.wall && q.feature == c.feature)
                            {
                                c.hist = old[b].hist;
                                c.sliding = old[b].sliding;
                                claimed[b] = true;
                                own[a] = true;
                            }
                        }
                        for (a, c) in new.iter_mut().enumerate() {
                            if own[a] {
                                continue;
                            }
                            let wall = &self.walls[c.wall as usize];
                            if let Some(b) = (0..old.len()).find(|&b| {
                                !claimed[b]
                                    && old[b].wall == c.wall
                                    && wall.adjacent(old[b].feature, c.feature)
                            }) {
                                c.hist = old[b].hist;
                                c.sliding = old[b].sliding;
                                claimed[b] = true;
                            }
                        }
                    }
                    for c in new.iter_mut() {
                        let out = self.wall_contact::<HERTZ>(
                            p,
                            c.wall as usize,
                            c.normal,
                            c.delta,
                            // (whether the spring it carries slid: a new
                            // contact's is false)
                            c.sliding,
                            &mut c.hist,
                            (&mut fb[o], &mut tb[o]),
                            bad,
                        );
                        c.force = out.force;
                        c.sliding = out.sliding;
                    }
                    if !new.is_empty() {
                        tch[o] = 1;
                    }
                    // (the particle's own buffer is reused: no allocation per step)
                    fc[o].clear();
                    fc[o].extend_from_slice(&new);
                }
            },
        )
    }

    /// The load of wall `wi`'s contacts at the last force evaluation: forces
    /// summed over the particles in storage order (analytic slots, both
    /// ends of elongated particles, then mesh features), so the sum is the
    /// same for any thread count.
    pub fn wall_load(&self, wi: usize) -> WallLoad<D> {
        self.wall_load_with(wi, self.particle_extent())
    }

    /// The extent of all particles along each axis (an elongated
    /// particle's own, not its bounding circle's).
    fn particle_extent(&self) -> [f64; 3] {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let shaped = self.shaped();
        for (k, x) in self.x.iter().enumerate() {
            let axis = (shaped && self.half[k] > 0.0).then(|| D::body_axis(self.orient[k]));
            for a in 0..D::D {
                let reach = match axis {
                    Some(t) => t.get(a).abs() * self.half[k] + self.cap[k],
                    None => self.r[k],
                };
                lo[a] = lo[a].min(x.get(a) - reach);
                hi[a] = hi[a].max(x.get(a) + reach);
            }
        }
        let mut extent = [0.0; 3];
        for a in 0..D::D {
            extent[a] = (hi[a] - lo[a]).max(0.0);
        }
        extent
    }

    fn wall_load_with(&self, wi: usize, extent: [f64; 3]) -> WallLoad<D> {
        let nw = self.walls.len();
        let mut load = WallLoad::<D>::default();
        let ws = self.wall_species[wi] as usize;
        let mut add = |force: D::V, species: u32| {
            load.force += force;
            load.contacts += 1;
            load.stiffness += self.table.get(species as usize, ws).kn;
        };
        for k in 0..self.len() {
            let s = k * nw + wi;
            for slot in [self.wall_slots.get(s), self.wall_slots2.get(s)]
                .into_iter()
                .flatten()
            {
                if slot.flags & 1 != 0 {
                    add(slot.force, self.species[k]);
                }
            }
            for c in self.feat.get(k).into_iter().flatten() {
                if c.wall as usize == wi {
                    add(c.force, self.species[k]);
                }
            }
        }
        load.extent = extent;
        load
    }

    /// Hand every servo wall its load ([`crate::Wall::wants_load`]).
    pub(super) fn load_walls(&mut self) {
        if !self.walls.iter().any(|w| w.wants_load()) {
            return;
        }
        // one pass over the particles for the extent, whatever the walls
        let extent = self.particle_extent();
        for wi in 0..self.walls.len() {
            if self.walls[wi].wants_load() {
                let load = self.wall_load_with(wi, extent);
                self.walls[wi].set_load(load);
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
