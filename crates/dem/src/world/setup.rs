//! Building a world (particles, walls, settings) and reading its plain state.

use super::{BlockPlan, ParticleInit, WallSlot, World, WorldConfig};
use crate::contact::{Material, PairTable};
use crate::error::DemError;
use crate::math::{Dim, Vector};
use crate::neighbor::{CHUNK, VerletList};
use crate::shape::Shape;
use crate::wall::Wall;
use rayon::prelude::*;

impl<D: Dim> World<D> {
    /// An empty world. `materials[s]` is the material of species `s`; the pair
    /// table must cover every species used by particles and walls.
    pub fn new(cfg: WorldConfig<D>, table: PairTable, materials: Vec<Material>) -> Self {
        let mut w = World {
            id: vec![],
            x: vec![],
            v: vec![],
            w: vec![],
            f: vec![],
            t: vec![],
            r: vec![],
            inv_m: vec![],
            inv_i: vec![],
            species: vec![],
            uniform_species: None,
            tag: vec![],
            orient: vec![],
            half: vec![],
            cap: vec![],
            orient_ref: vec![],
            touched: vec![],
            x_ref: vec![],
            hist: vec![],
            hist2: vec![],
            pflags: vec![],
            remote_force: vec![],
            row_sums: vec![],
            rec_force: vec![],
            rec_force2: vec![],
            record: true,
            rec_valid: false,
            kick_pending: false,
            plan: BlockPlan::default(),
            wall_slots: vec![],
            wall_touch: vec![],
            wall_slots2: vec![],
            wall_cand: vec![],
            feat: vec![],
            feat_cand: vec![],
            wall_moved: vec![],
            nl: VerletList::default(),
            walls: vec![],
            cell: None,
            pair_energy: vec![],
            wall_species: vec![],
            table,
            materials,
            skin: cfg.skin.unwrap_or(0.0),
            cfg,
            time: 0.0,
            step: 0,
            rebuilds: 0,
            need_rebuild: true,
        };
        w.cell = w.cell_from_config();
        w
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    pub fn dt(&self) -> f64 {
        self.cfg.dt
    }
    /// Velocity of storage index `k` at the current time.
    #[inline]
    pub(super) fn vel(&self, k: usize) -> D::V {
        if self.kick_pending {
            self.v[k] + (self.f[k] * self.inv_m[k] + self.cfg.gravity) * (0.5 * self.cfg.dt)
        } else {
            self.v[k]
        }
    }

    /// Angular velocity of storage index `k` at the current time.
    #[inline]
    pub(super) fn spin(&self, k: usize) -> D::A {
        if self.kick_pending {
            self.w[k] + self.t[k] * (self.inv_i[k] * (0.5 * self.cfg.dt))
        } else {
            self.w[k]
        }
    }

    /// Apply a pending half kick (before anything changes dt, forces or particles).
    pub(super) fn flush_kick(&mut self) {
        if !self.kick_pending {
            return;
        }
        let half = 0.5 * self.cfg.dt;
        let g = self.cfg.gravity;
        let (v, w, f, t, inv_m, inv_i) = (
            &mut self.v,
            &mut self.w,
            &self.f,
            &self.t,
            &self.inv_m,
            &self.inv_i,
        );
        v.par_chunks_mut(CHUNK)
            .zip(w.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (vc, wc))| {
                for o in 0..vc.len() {
                    let k = c * CHUNK + o;
                    vc[o] += (f[k] * inv_m[k] + g) * half;
                    wc[o] += t[k] * (inv_i[k] * half);
                }
            });
        self.kick_pending = false;
    }

    /// Set every velocity and angular velocity to zero (a quench: the
    /// relaxation of a packing without global damping). Positions, forces
    /// and springs stay as they are.
    pub fn quench(&mut self) {
        self.flush_kick();
        self.v.iter_mut().for_each(|v| *v = D::V::zero());
        self.w.iter_mut().for_each(|w| *w = D::A::zero());
    }

    pub fn set_dt(&mut self, dt: f64) {
        self.flush_kick();
        self.cfg.dt = dt;
    }
    /// Verlet-list pairs (touching or not) and the fraction of them that cross
    /// blocks of the parallel pair pass (diagnostics of the spatial sort).
    pub fn list_stats(&self) -> (usize, f64) {
        let np = self.nl.pairs();
        (np, self.plan.remote.len() as f64 / np.max(1) as f64)
    }

    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
    pub fn skin(&self) -> f64 {
        self.skin
    }
    pub fn walls(&self) -> &[Box<dyn Wall<D>>] {
        &self.walls
    }
    pub fn wall_mut(&mut self, k: usize) -> &mut dyn Wall<D> {
        self.walls[k].as_mut()
    }
    pub fn radii(&self) -> &[f64] {
        &self.r
    }
    /// Sets `uniform_species` from `species` (after a change of it other
    /// than one more particle, which `push_particle` handles in O(1)).
    pub(crate) fn note_species(&mut self) {
        self.uniform_species = match self.species.first() {
            Some(&s) if self.species.iter().all(|&t| t == s) => Some(s),
            _ => None,
        };
    }

    /// Add a round particle (a sphere, or a disk in 2D) at orientation 0.
    pub fn add_particle(&mut self, p: ParticleInit<D>) {
        let mat = self.materials[p.species as usize];
        let m = self.cfg.mass_model.mass(mat.density, p.radius);
        let inertia = self.cfg.mass_model.inertia(m, p.radius);
        self.push_particle(p, D::Orient::default(), m, inertia);
        if self.shaped() {
            self.half.push(0.0);
            self.cap.push(p.radius);
            self.orient_ref.push(D::Orient::default());
        }
    }

    /// Add a particle of any shape at orientation `orient`. A rounded-cap
    /// rectangle ([`Shape::Rcr`]) needs 2D and the disk mass model (its
    /// mass and inertia are the areal ones of spec C.1 times the
    /// thickness); its `radius` is then ignored, the bounding radius
    /// L/2 + R′ taking its place in the neighbour search.
    pub fn add_shaped_particle(
        &mut self,
        p: ParticleInit<D>,
        shape: Shape,
        orient: D::Orient,
    ) -> Result<(), DemError> {
        let Shape::Rcr { length, cap_radius } = shape else {
            self.add_particle(p);
            let last = self.len() - 1;
            self.orient[last] = orient;
            if self.shaped() {
                self.orient_ref[last] = orient;
            }
            return Ok(());
        };
        if let Some(why) = shape.problem() {
            return Err(DemError::Setup(format!("particle {}: {why}", p.id)));
        }
        if D::orient_from_angle(0.0).is_none() {
            return Err(DemError::Setup(format!(
                "particle {}: rounded-cap rectangles exist in 2D only",
                p.id
            )));
        }
        let crate::world::MassModel::Disk { thickness } = self.cfg.mass_model else {
            return Err(DemError::Setup(format!(
                "particle {}: a rounded-cap rectangle needs the disk mass model",
                p.id
            )));
        };
        if self.cell.is_some() {
            return Err(DemError::Setup(format!(
                "particle {}: rounded-cap rectangles in a periodic cell are not supported",
                p.id
            )));
        }
        if !self.shaped() {
            // the first shaped particle: every earlier one is round
            self.half = vec![0.0; self.len()];
            self.cap = self.r.clone();
            self.orient_ref = self.orient.clone();
            self.need_rebuild = true;
            self.resize_wall_slots();
        }
        let rho = self.materials[p.species as usize].density * thickness;
        let m = rho * Shape::rcr_area(length, cap_radius);
        let inertia = rho * Shape::rcr_polar_moment(length, cap_radius);
        let p = ParticleInit {
            radius: shape.bounding_radius(p.radius),
            ..p
        };
        self.push_particle(p, orient, m, inertia);
        self.half.push(shape.half_length());
        self.cap.push(cap_radius);
        self.orient_ref.push(orient);
        self.resize_wall_slots();
        Ok(())
    }

    /// Whether some particle has an elongated shape (then `half`, `cap`,
    /// `hist2` and `wall_slots2` are kept).
    #[inline]
    pub(crate) fn shaped(&self) -> bool {
        !self.half.is_empty()
    }

    /// Shape of storage index `k`.
    pub fn shape_at(&self, k: usize) -> Shape {
        if self.shaped() && self.half[k] > 0.0 {
            Shape::Rcr {
                length: 2.0 * self.half[k],
                cap_radius: self.cap[k],
            }
        } else {
            Shape::Round
        }
    }

    fn push_particle(&mut self, p: ParticleInit<D>, orient: D::Orient, m: f64, inertia: f64) {
        self.flush_kick();
        self.orient.push(orient);
        self.id.push(p.id);
        self.x.push(p.position);
        self.v.push(p.velocity);
        self.w.push(p.omega);
        self.f.push(D::V::zero());
        self.t.push(D::A::zero());
        self.r.push(p.radius);
        self.inv_m.push(1.0 / m);
        self.inv_i.push(1.0 / inertia);
        // (one more particle: still uniform only if it has that species)
        self.uniform_species = match (self.species.is_empty(), self.uniform_species) {
            (true, _) => Some(p.species),
            (false, Some(u)) if u == p.species => Some(u),
            _ => None,
        };
        self.species.push(p.species);
        self.tag.push(p.tag);
        self.touched.push(0);
        self.x_ref.push(p.position);
        self.need_rebuild = true;
        self.resize_wall_slots();
    }

    /// Add a wall made of `species` (its row in the pair table).
    pub fn add_wall(&mut self, wall: Box<dyn Wall<D>>, species: u32) {
        self.flush_kick();
        self.walls.push(wall);
        self.wall_species.push(species);
        self.wall_moved.push(0.0);
        self.wall_slots = vec![WallSlot::default(); self.len() * self.walls.len()];
        self.wall_slots2 = vec![];
        self.wall_touch = vec![0; self.len() * self.walls.len()];
        self.resize_wall_slots();
        if self.walls.last().is_some_and(|w| w.multi_contact()) {
            // its candidates come with the next list build
            self.need_rebuild = true;
        }
    }

    fn resize_wall_slots(&mut self) {
        self.wall_slots
            .resize(self.len() * self.walls.len(), WallSlot::default());
        if self.shaped() {
            self.wall_slots2
                .resize(self.len() * self.walls.len(), WallSlot::default());
        }
        self.wall_touch.resize(self.len() * self.walls.len(), 0);
        if self.has_multi_contact_walls() {
            self.feat.resize(self.len(), vec![]);
            self.feat_cand.resize(self.len(), vec![]);
        }
    }

    /// Whether some wall gives several contacts per particle (a mesh).
    pub(crate) fn has_multi_contact_walls(&self) -> bool {
        self.walls.iter().any(|w| w.multi_contact())
    }

    pub fn mass(&self, k: usize) -> f64 {
        1.0 / self.inv_m[k]
    }

    /// Set a tag on every particle (e.g. colouring at n = 0); `f(id, position)`.
    pub fn retag(&mut self, f: impl Fn(u64, [f64; 3]) -> u32) {
        for k in 0..self.len() {
            self.tag[k] = f(self.id[k], self.x[k].to3());
        }
    }

    /// Pairs of explicit particles that overlap (ids), for input validation.
    pub fn overlapping_pairs(&self) -> Vec<(u64, u64, f64)> {
        let x = self.wrapped_positions();
        let grid = self.grid_of(&x, 2.0 * self.r_max());
        let nl = self.list_of(&x, 0.0, &grid);
        let mut out = vec![];
        for i in 0..self.len() {
            for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                let j = nl.j[k] as usize;
                let delta = if self.shaped() && (self.half[i] > 0.0 || self.half[j] > 0.0) {
                    // elongated shapes: their deepest contact point
                    let cps = self.pair_points(i, j);
                    cps.points
                        .iter()
                        .flatten()
                        .map(|c| c.delta)
                        .fold(0.0, f64::max)
                } else {
                    self.r[i] + self.r[j] - self.image(x[i] - x[j]).norm()
                };
                if delta > 0.0 {
                    let (a, b) = (self.id[i].min(self.id[j]), self.id[i].max(self.id[j]));
                    out.push((a, b, delta));
                }
            }
        }
        out.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)));
        out
    }

    /// Particles that start outside or across a wall: (particle id, wall
    /// index, overlap) for every overlap above the blow-up criterion
    /// (`max_overlap_fraction` × radius), which would otherwise stop the run
    /// at its first step with a misleading "blew up".
    pub fn wall_overlaps(&self) -> Vec<(u64, usize, f64)> {
        let mut out = vec![];
        for (w, wall) in self.walls.iter().enumerate() {
            for i in 0..self.len() {
                // an elongated particle: its two end disks (what touches)
                let probes: Vec<(f64, Option<crate::wall::WallProbe<D>>)> =
                    if self.shaped() && self.half[i] > 0.0 {
                        let a = D::body_axis(self.orient[i]) * self.half[i];
                        [self.x[i] - a, self.x[i] + a]
                            .map(|e| (self.cap[i], wall.probe(e, self.cap[i])))
                            .to_vec()
                    } else {
                        vec![(self.r[i], wall.probe(self.x[i], self.r[i]))]
                    };
                let worst = probes
                    .iter()
                    .filter_map(|(r, p)| p.map(|p| (p.delta, p.delta / r)))
                    .fold((0.0, 0.0), |a: (f64, f64), b| if b.1 > a.1 { b } else { a });
                if worst.1 > self.cfg.max_overlap_fraction {
                    out.push((self.id[i], w, worst.0));
                }
            }
        }
        out.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)));
        out
    }
}
