//! The simulation state and the time step.
//!
//! Storage is structure-of-arrays in *storage order*, which the engine
//! re-sorts by cell from time to time for cache locality; every particle keeps
//! its user-given `id`, and everything leaving the engine (frames, contacts,
//! the state hash) is ordered by id.
//!
//! One step (velocity Verlet, as LAMMPS/LIGGGHTS `nve/sphere`):
//! 1. half kick + drift: `v += (F/m + g) dt/2`, `ω += T/I dt/2`, `x += v dt`;
//! 2. rebuild the Verlet list if some particle moved more than skin/2
//!    (tangential histories are carried across);
//! 3. pair kernel over the half list (parallel over fixed chunks of rows), each
//!    pair's force and torques written to its own slot;
//! 4. gather per particle in a fixed order (own row, then reverse index), wall
//!    contacts, second half kick.
//!
//! No step depends on the thread count or on hash-map order, so results are
//! bitwise identical for 1, 2, … threads (tested).

use crate::contact::{ContactInput, ContactOptions, LawKind, Material, PairTable, contact_force};
use crate::error::DemError;
use crate::math::{Dim, Vector};
use crate::neighbor::{CHUNK, CellGrid, VerletList};
use crate::timestep;
use crate::wall::Wall;
use rayon::prelude::*;

/// How mass and rotational inertia follow from the radius.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum MassModel {
    /// m = ρ 4/3 π r³, I = 2/5 m r² (3D, and 2D "spheres restricted to the plane").
    Sphere,
    /// m = ρ π r² t, I = 1/2 m r² (2D disks of thickness t).
    Disk { thickness: f64 },
}

impl MassModel {
    pub fn mass(&self, density: f64, r: f64) -> f64 {
        match self {
            MassModel::Sphere => density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r,
            MassModel::Disk { thickness } => density * std::f64::consts::PI * r * r * thickness,
        }
    }
    pub fn inertia(&self, mass: f64, r: f64) -> f64 {
        match self {
            MassModel::Sphere => 0.4 * mass * r * r,
            MassModel::Disk { .. } => 0.5 * mass * r * r,
        }
    }
}

/// A particle to add.
#[derive(Copy, Clone, Debug)]
pub struct ParticleInit<D: Dim> {
    pub id: u64,
    pub position: D::V,
    pub velocity: D::V,
    pub omega: D::A,
    pub radius: f64,
    /// Species (material) index into the pair table.
    pub species: u32,
    /// Free label carried to the output (colour, type).
    pub tag: u32,
}

/// Engine settings.
#[derive(Clone, Debug)]
pub struct WorldConfig<D: Dim> {
    pub dt: f64,
    pub gravity: D::V,
    pub contact: ContactOptions,
    /// Neighbour-list skin (m). `None`: 0.1 × the largest radius... see [`World::new`].
    pub skin: Option<f64>,
    /// Re-sort particles by cell every this many list rebuilds (0 = never).
    pub resort_every: u32,
    /// Stop with an error when an overlap exceeds this fraction of the smaller radius.
    pub max_overlap_fraction: f64,
    pub mass_model: MassModel,
}

impl<D: Dim> Default for WorldConfig<D> {
    fn default() -> Self {
        WorldConfig {
            dt: 1e-6,
            gravity: D::V::zero(),
            contact: ContactOptions::default(),
            skin: None,
            resort_every: 4,
            max_overlap_fraction: 0.4,
            mass_model: MassModel::Sphere,
        }
    }
}

/// Per-pair state, one slot per Verlet-list entry.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct PairSlot<D: Dim> {
    pub hist: D::V,
    pub force: D::V,
    pub tq_i: D::A,
    pub tq_j: D::A,
    /// bit 0: touching; bit 1: sliding.
    pub flags: u8,
}

/// Per (particle, wall) state.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct WallSlot<D: Dim> {
    pub hist: D::V,
    pub force: D::V,
    pub flags: u8,
}

/// One particle in an output frame (ordered by id), padded to 3D.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ParticleState {
    pub id: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
    pub radius: f64,
    pub species: u32,
    pub tag: u32,
}

/// One contact in a contact snapshot.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ContactState {
    /// Id of particle i (force below acts on i).
    pub i: u64,
    /// Id of particle j, or `None` for a wall contact.
    pub j: Option<u64>,
    /// Wall index for a wall contact.
    pub wall: Option<u32>,
    pub point: [f64; 3],
    /// Unit normal from j (or the wall) to i.
    pub normal: [f64; 3],
    /// Branch vector from i's centre to j's centre (wall: to the contact point, ×2).
    pub branch: [f64; 3],
    pub overlap: f64,
    /// Normal force magnitude (positive repulsive).
    pub fn_mag: f64,
    /// Tangential force vector on i.
    pub ft: [f64; 3],
    pub sliding: bool,
}

pub struct World<D: Dim> {
    pub(crate) id: Vec<u64>,
    pub(crate) x: Vec<D::V>,
    pub(crate) v: Vec<D::V>,
    pub(crate) w: Vec<D::A>,
    pub(crate) f: Vec<D::V>,
    pub(crate) t: Vec<D::A>,
    pub(crate) r: Vec<f64>,
    pub(crate) inv_m: Vec<f64>,
    pub(crate) inv_i: Vec<f64>,
    pub(crate) species: Vec<u32>,
    pub(crate) tag: Vec<u32>,
    pub(crate) x_ref: Vec<D::V>,
    pub(crate) pairs: Vec<PairSlot<D>>,
    pub(crate) wall_slots: Vec<WallSlot<D>>,
    pub(crate) nl: VerletList,
    pub(crate) walls: Vec<Box<dyn Wall<D>>>,
    pub(crate) wall_species: Vec<u32>,
    pub table: PairTable,
    pub materials: Vec<Material>,
    pub cfg: WorldConfig<D>,
    skin: f64,
    time: f64,
    step: u64,
    rebuilds: u64,
    need_rebuild: bool,
}

/// Chunk sums in a fixed order: bitwise independent of the thread count.
fn fixed_sum<T: Send + Sync + Copy + std::ops::Add<Output = T>>(
    n: usize,
    zero: T,
    f: impl Fn(usize) -> T + Sync + Send,
) -> T {
    let partial: Vec<T> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut s = zero;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                s = s + f(i);
            }
            s
        })
        .collect();
    partial.into_iter().fold(zero, |a, b| a + b)
}

impl<D: Dim> World<D> {
    /// An empty world. `materials[s]` is the material of species `s`; the pair
    /// table must cover every species used by particles and walls.
    pub fn new(cfg: WorldConfig<D>, table: PairTable, materials: Vec<Material>) -> Self {
        World {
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
            tag: vec![],
            x_ref: vec![],
            pairs: vec![],
            wall_slots: vec![],
            nl: VerletList::default(),
            walls: vec![],
            wall_species: vec![],
            table,
            materials,
            skin: cfg.skin.unwrap_or(0.0),
            cfg,
            time: 0.0,
            step: 0,
            rebuilds: 0,
            need_rebuild: true,
        }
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
    pub fn set_dt(&mut self, dt: f64) {
        self.cfg.dt = dt;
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

    pub fn add_particle(&mut self, p: ParticleInit<D>) {
        let mat = self.materials[p.species as usize];
        let m = self.cfg.mass_model.mass(mat.density, p.radius);
        let inertia = self.cfg.mass_model.inertia(m, p.radius);
        self.id.push(p.id);
        self.x.push(p.position);
        self.v.push(p.velocity);
        self.w.push(p.omega);
        self.f.push(D::V::zero());
        self.t.push(D::A::zero());
        self.r.push(p.radius);
        self.inv_m.push(1.0 / m);
        self.inv_i.push(1.0 / inertia);
        self.species.push(p.species);
        self.tag.push(p.tag);
        self.x_ref.push(p.position);
        self.need_rebuild = true;
        self.resize_wall_slots();
    }

    /// Add a wall made of `species` (its row in the pair table).
    pub fn add_wall(&mut self, wall: Box<dyn Wall<D>>, species: u32) {
        self.walls.push(wall);
        self.wall_species.push(species);
        self.wall_slots = vec![WallSlot::default(); self.len() * self.walls.len()];
    }

    fn resize_wall_slots(&mut self) {
        self.wall_slots
            .resize(self.len() * self.walls.len(), WallSlot::default());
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

    /// Zero all velocities (e.g. between settling and a production run).
    pub fn freeze(&mut self) {
        for k in 0..self.len() {
            self.v[k] = D::V::zero();
            self.w[k] = D::A::zero();
        }
    }

    /// Remove particles for which `keep` is false (e.g. ones that escaped).
    pub fn retain(&mut self, keep: impl Fn(u64, [f64; 3]) -> bool) {
        let sel: Vec<usize> = (0..self.len())
            .filter(|&k| keep(self.id[k], self.x[k].to3()))
            .collect();
        self.permute(&sel);
        self.pairs.clear();
        self.nl = VerletList::default();
        self.need_rebuild = true;
    }

    fn effective_skin(&self) -> f64 {
        if let Some(s) = self.cfg.skin {
            return s;
        }
        // default: 10 % of the largest diameter
        0.2 * self.r.iter().cloned().fold(0.0, f64::max)
    }

    fn r_max(&self) -> f64 {
        self.r.iter().cloned().fold(0.0, f64::max)
    }

    /// Undamped critical time step: linear law 2√(m*_min/kn) over every
    /// species pair present (walls: m* = m); Hertz law the smallest Rayleigh
    /// time. `{fraction_of_critical: f}` in a scenario means `f` times this.
    pub fn critical_dt(&self) -> f64 {
        self.time_limits().0
    }

    /// The hard limit above which a run is refused: the damped linear limit
    /// (2/ω)(√(1+ζ²)−ζ), or the Rayleigh time for Hertz.
    pub fn stability_limit(&self) -> f64 {
        self.time_limits().1
    }

    fn time_limits(&self) -> (f64, f64) {
        let ns = self.table.species();
        // smallest mass per species
        let mut mmin = vec![f64::INFINITY; ns];
        let mut rmin = vec![f64::INFINITY; ns];
        for k in 0..self.len() {
            let s = self.species[k] as usize;
            mmin[s] = mmin[s].min(self.mass(k));
            rmin[s] = rmin[s].min(self.r[k]);
        }
        match self.cfg.contact.law {
            LawKind::Linear => {
                let mut crit = f64::INFINITY;
                let mut lim = f64::INFINITY;
                let mut consider = |kn: f64, cn: f64, ms: f64| {
                    if kn > 0.0 && ms.is_finite() {
                        let zeta = cn / (2.0 * kn.sqrt());
                        crit = crit.min(timestep::linear_critical_dt(kn, ms));
                        lim = lim.min(timestep::linear_stability_limit(kn, ms, zeta.min(1.0)));
                    }
                };
                for a in 0..ns {
                    for b in 0..ns {
                        let p = self.table.get(a, b);
                        if mmin[a].is_finite() && mmin[b].is_finite() {
                            consider(p.kn, p.cn, mmin[a] * mmin[b] / (mmin[a] + mmin[b]));
                        }
                    }
                    for &ws in &self.wall_species {
                        let p = self.table.get(a, ws as usize);
                        consider(p.kn, p.cn, mmin[a]);
                    }
                }
                (crit, lim)
            }
            LawKind::HertzMindlin => {
                let mut t = f64::INFINITY;
                for s in 0..ns {
                    if rmin[s].is_finite() {
                        t = t.min(timestep::rayleigh_time(rmin[s], &self.materials[s]));
                    }
                }
                (t, t)
            }
        }
    }

    /// Refuse a time step above [`World::stability_limit`].
    pub fn check_time_step(&self) -> Result<(), DemError> {
        let lim = self.stability_limit();
        if self.cfg.dt > lim || !(self.cfg.dt > 0.0) {
            let what = match self.cfg.contact.law {
                LawKind::Linear => {
                    "linear spring–dashpot: (2/ω)(√(1+ζ²) − ζ) with ω = √(kn/m*_min)".to_string()
                }
                LawKind::HertzMindlin => {
                    "Hertz–Mindlin: Rayleigh time of the smallest particle".to_string()
                }
            };
            return Err(DemError::TimeStepTooLarge {
                dt: self.cfg.dt,
                limit: lim,
                what,
            });
        }
        Ok(())
    }

    /// Pairs of explicit particles that overlap (ids), for input validation.
    pub fn overlapping_pairs(&self) -> Vec<(u64, u64, f64)> {
        let grid = CellGrid::build::<D>(&self.x, 2.0 * self.r_max());
        let nl = VerletList::build::<D>(&self.x, &self.r, 0.0, &grid);
        let mut out = vec![];
        for i in 0..self.len() {
            for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                let j = nl.j[k] as usize;
                let d = (self.x[i] - self.x[j]).norm();
                let delta = self.r[i] + self.r[j] - d;
                if delta > 0.0 {
                    let (a, b) = (self.id[i].min(self.id[j]), self.id[i].max(self.id[j]));
                    out.push((a, b, delta));
                }
            }
        }
        out.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)));
        out
    }

    /// Reorder every per-particle array: new index k takes old index `sel[k]`
    /// (`sel` may drop particles). Pair state must be rebuilt afterwards.
    fn permute(&mut self, sel: &[usize]) {
        fn take<T: Copy>(v: &mut Vec<T>, sel: &[usize]) {
            let nv: Vec<T> = sel.iter().map(|&k| v[k]).collect();
            *v = nv;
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
        take(&mut self.tag, sel);
        take(&mut self.x_ref, sel);
        let nw = self.walls.len();
        if nw > 0 {
            let mut ws = Vec::with_capacity(sel.len() * nw);
            for &k in sel {
                ws.extend_from_slice(&self.wall_slots[k * nw..(k + 1) * nw]);
            }
            self.wall_slots = ws;
        }
    }

    /// Rebuild the Verlet list (optionally re-sorting particles by cell) and
    /// carry every tangential history across.
    fn rebuild(&mut self) {
        self.skin = self.effective_skin();
        let cell = 2.0 * self.r_max() + self.skin;
        let mut grid = CellGrid::build::<D>(&self.x, cell);
        let resort = self.cfg.resort_every > 0 && self.rebuilds % self.cfg.resort_every as u64 == 0;
        let n = self.len();
        // old index of each new index
        let old_of: Vec<u32> = if resort {
            let order: Vec<usize> = grid.items.iter().map(|&k| k as usize).collect();
            self.permute(&order);
            let mut cell_of = vec![0u32; n];
            for (new, &old) in grid.items.iter().enumerate() {
                cell_of[new] = grid.cell_of[old as usize];
            }
            let old_of = grid.items.clone();
            grid.items = (0..n as u32).collect();
            grid.cell_of = cell_of;
            old_of
        } else {
            (0..n as u32).collect()
        };
        let nl = VerletList::build::<D>(&self.x, &self.r, self.skin, &grid);
        let old_nl = std::mem::take(&mut self.nl);
        let old_pairs = std::mem::take(&mut self.pairs);
        let mut pairs = vec![PairSlot::<D>::default(); nl.pairs()];
        if !old_pairs.is_empty() {
            pairs
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, chunk)| {
                    // row of pair k: advance through start[]
                    let k0 = c * CHUNK;
                    let mut i = nl.start.partition_point(|&s| (s as usize) <= k0) - 1;
                    for (o, slot) in chunk.iter_mut().enumerate() {
                        let k = k0 + o;
                        while nl.start[i + 1] as usize <= k {
                            i += 1;
                        }
                        let j = nl.j[k] as usize;
                        let (oi, oj) = (old_of[i], old_of[j]);
                        let (a, b, sign) = if oi < oj {
                            (oi, oj, 1.0)
                        } else {
                            (oj, oi, -1.0)
                        };
                        if let Some(ok) = old_nl.find(a as usize, b) {
                            let old = &old_pairs[ok];
                            if old.flags & 1 != 0 {
                                slot.hist = old.hist * sign;
                                slot.flags = old.flags;
                            }
                        }
                    }
                });
        }
        self.pairs = pairs;
        self.nl = nl;
        self.x_ref.clone_from(&self.x);
        self.rebuilds += 1;
        self.need_rebuild = false;
    }

    /// Build the neighbour list and the forces of the current state if needed
    /// (called by [`World::step`]; call it before reading contacts at t = 0).
    pub fn prepare(&mut self) -> Result<(), DemError> {
        if self.need_rebuild {
            self.rebuild();
            self.compute_forces()?;
        }
        Ok(())
    }

    /// Advance one time step.
    pub fn step(&mut self) -> Result<(), DemError> {
        self.prepare()?;
        let dt = self.cfg.dt;
        let half = 0.5 * dt;
        let g = self.cfg.gravity;
        let skin_half2 = 0.25 * self.skin * self.skin;
        // 1. half kick + drift
        let (x, v, w, f, t) = (&mut self.x, &mut self.v, &mut self.w, &self.f, &self.t);
        let (inv_m, inv_i, x_ref) = (&self.inv_m, &self.inv_i, &self.x_ref);
        let (moved, bad): (f64, Option<usize>) = x
            .par_chunks_mut(CHUNK)
            .zip(v.par_chunks_mut(CHUNK))
            .zip(w.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((xc, vc), wc))| {
                let base = c * CHUNK;
                let mut worst = 0.0f64;
                let mut bad = None;
                for o in 0..xc.len() {
                    let k = base + o;
                    vc[o] += (f[k] * inv_m[k] + g) * half;
                    wc[o] += t[k] * (inv_i[k] * half);
                    xc[o] += vc[o] * dt;
                    let d2 = (xc[o] - x_ref[k]).norm2();
                    if d2 > worst {
                        worst = d2;
                    } else if !d2.is_finite() && bad.is_none() {
                        bad = Some(k);
                    }
                    if d2 == f64::INFINITY && bad.is_none() {
                        bad = Some(k);
                    }
                }
                (worst, bad)
            })
            .reduce(|| (0.0, None), |a, b| (a.0.max(b.0), a.1.or(b.1)));
        self.time += dt;
        self.step += 1;
        if let Some(k) = bad {
            return Err(self.blow_up(k, "position or velocity is not finite".into()));
        }
        if moved > skin_half2 {
            self.rebuild();
        }
        self.compute_forces()?;
        // 4. second half kick
        let (v, w, f, t) = (&mut self.v, &mut self.w, &self.f, &self.t);
        let (inv_m, inv_i) = (&self.inv_m, &self.inv_i);
        v.par_chunks_mut(CHUNK)
            .zip(w.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (vc, wc))| {
                let base = c * CHUNK;
                for o in 0..vc.len() {
                    let k = base + o;
                    vc[o] += (f[k] * inv_m[k] + g) * half;
                    wc[o] += t[k] * (inv_i[k] * half);
                }
            });
        Ok(())
    }

    fn blow_up(&self, k: usize, what: String) -> DemError {
        DemError::BlowUp {
            step: self.step,
            time: self.time,
            particle: self.id.get(k).copied().unwrap_or(0),
            what,
            suggested_dt: self.cfg.dt.min(0.1 * self.critical_dt()) * 0.5,
        }
    }

    /// Pair kernel plus gather and walls: fills `f` and `t`.
    fn compute_forces(&mut self) -> Result<(), DemError> {
        match self.cfg.contact.law {
            LawKind::Linear => self.compute_forces_law::<false>(),
            LawKind::HertzMindlin => self.compute_forces_law::<true>(),
        }
    }

    fn compute_forces_law<const HERTZ: bool>(&mut self) -> Result<(), DemError> {
        let n = self.len();
        let dt = self.cfg.dt;
        let limit_force = self.cfg.contact.limit_force;
        let max_frac = self.cfg.max_overlap_fraction;
        let (x, v, w, r, inv_m, species) = (
            &self.x,
            &self.v,
            &self.w,
            &self.r,
            &self.inv_m,
            &self.species,
        );
        let table = &self.table;
        let nl = &self.nl;
        // split pair slots into per-chunk row ranges
        let nchunks = n.div_ceil(CHUNK);
        let mut parts: Vec<(usize, &mut [PairSlot<D>])> = Vec::with_capacity(nchunks);
        let mut rest: &mut [PairSlot<D>] = &mut self.pairs;
        for c in 0..nchunks {
            let lo = nl.start[c * CHUNK] as usize;
            let hi = nl.start[((c + 1) * CHUNK).min(n)] as usize;
            let (a, b) = rest.split_at_mut(hi - lo);
            parts.push((c, a));
            rest = b;
        }
        // 3. pair kernel
        let bad: Option<(usize, f64)> = parts
            .into_par_iter()
            .map(|(c, slots)| {
                let mut bad: Option<(usize, f64)> = None;
                let i0 = c * CHUNK;
                let i1 = ((c + 1) * CHUNK).min(n);
                let kbase = nl.start[i0] as usize;
                for i in i0..i1 {
                    let xi = x[i];
                    let ri = r[i];
                    let si = species[i] as usize;
                    for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                        let slot = &mut slots[k - kbase];
                        let j = nl.j[k] as usize;
                        let d = xi - x[j];
                        let rs = ri + r[j];
                        let d2 = d.norm2();
                        if d2 >= rs * rs {
                            if slot.flags != 0 {
                                *slot = PairSlot::default();
                            }
                            continue;
                        }
                        let dist = d2.sqrt();
                        let nrm = d * (1.0 / dist);
                        let delta = rs - dist;
                        if delta > max_frac * ri.min(r[j]) && bad.is_none() {
                            bad = Some((i, delta / ri.min(r[j])));
                        }
                        let ai = ri - 0.5 * delta;
                        let aj = r[j] - 0.5 * delta;
                        let vc = (v[i] - v[j]) - D::cross_av(w[i] * ai + w[j] * aj, nrm);
                        let p = table.get(si, species[j] as usize);
                        let input = ContactInput::<D> {
                            n: nrm,
                            delta,
                            vc,
                            mstar: 1.0 / (inv_m[i] + inv_m[j]),
                            rstar: if HERTZ { ri * r[j] / rs } else { 0.0 },
                        };
                        let out =
                            contact_force::<D, HERTZ>(p, limit_force, dt, &input, &mut slot.hist);
                        let c = D::cross_vv(nrm, out.ft);
                        slot.force = out.force;
                        slot.tq_i = c * (-ai);
                        slot.tq_j = c * (-aj);
                        slot.flags = 1 | ((out.sliding as u8) << 1);
                    }
                }
                bad
            })
            .reduce(|| None, |a, b| if a.is_some() { a } else { b });
        if let Some((i, frac)) = bad {
            return Err(self.blow_up(
                i,
                format!("overlap of {:.1} % of the smaller radius", 100.0 * frac),
            ));
        }
        // 4a. gather + walls
        let nw = self.walls.len();
        let pairs = &self.pairs;
        let walls = &self.walls;
        let wall_species = &self.wall_species;
        let mut wall_bad: Option<(usize, f64)> = None;
        let (f, t) = (&mut self.f, &mut self.t);
        let wall_slots = &mut self.wall_slots;
        let wchunk = CHUNK * nw.max(1);
        let mut dummy: Vec<WallSlot<D>> = Vec::new();
        let wslots: &mut Vec<WallSlot<D>> = if nw == 0 {
            dummy.resize(n, WallSlot::default());
            &mut dummy
        } else {
            wall_slots
        };
        let wb: Option<(usize, f64)> = f
            .par_chunks_mut(CHUNK)
            .zip(t.par_chunks_mut(CHUNK))
            .zip(wslots.par_chunks_mut(wchunk))
            .enumerate()
            .map(|(c, ((fc, tc), wc))| {
                let mut bad = None;
                let base = c * CHUNK;
                for o in 0..fc.len() {
                    let p = base + o;
                    let mut fp = D::V::zero();
                    let mut tp = D::A::zero();
                    for k in nl.start[p] as usize..nl.start[p + 1] as usize {
                        let s = &pairs[k];
                        fp += s.force;
                        tp += s.tq_i;
                    }
                    for q in nl.rev_start[p] as usize..nl.rev_start[p + 1] as usize {
                        let s = &pairs[nl.rev[q] as usize];
                        fp -= s.force;
                        tp += s.tq_j;
                    }
                    for (wi, wall) in walls.iter().enumerate() {
                        let slot = &mut wc[o * nw + wi];
                        match wall.probe(x[p], r[p]) {
                            None => {
                                if slot.flags != 0 {
                                    *slot = WallSlot::default();
                                }
                            }
                            Some(pr) => {
                                if pr.delta > max_frac * r[p] && bad.is_none() {
                                    bad = Some((p, pr.delta / r[p]));
                                }
                                let a = r[p] - 0.5 * pr.delta;
                                let xc = x[p] - pr.normal * a;
                                let vc =
                                    v[p] - D::cross_av(w[p] * a, pr.normal) - wall.velocity_at(xc);
                                let par = table.get(species[p] as usize, wall_species[wi] as usize);
                                let input = ContactInput::<D> {
                                    n: pr.normal,
                                    delta: pr.delta,
                                    vc,
                                    mstar: 1.0 / inv_m[p],
                                    rstar: r[p],
                                };
                                let out = contact_force::<D, HERTZ>(
                                    par,
                                    limit_force,
                                    dt,
                                    &input,
                                    &mut slot.hist,
                                );
                                fp += out.force;
                                tp += D::cross_vv(pr.normal, out.ft) * (-a);
                                slot.force = out.force;
                                slot.flags = 1 | ((out.sliding as u8) << 1);
                            }
                        }
                    }
                    fc[o] = fp;
                    tc[o] = tp;
                }
                bad
            })
            .reduce(|| None, |a, b| if a.is_some() { a } else { b });
        if wb.is_some() {
            wall_bad = wb;
        }
        if let Some((p, frac)) = wall_bad {
            return Err(self.blow_up(
                p,
                format!("wall overlap of {:.1} % of the radius", 100.0 * frac),
            ));
        }
        Ok(())
    }

    /// Move walls (servo, meshes) — called by drivers between steps.
    pub fn advance_walls(&mut self) {
        let (t, dt) = (self.time, self.cfg.dt);
        for w in &mut self.walls {
            w.advance(t, dt);
        }
    }

    /// Storage indices sorted by id.
    fn by_id(&self) -> Vec<usize> {
        let mut o: Vec<usize> = (0..self.len()).collect();
        o.sort_by_key(|&k| self.id[k]);
        o
    }

    /// All particles, ordered by id.
    pub fn particles(&self) -> Vec<ParticleState> {
        self.by_id()
            .into_iter()
            .map(|k| ParticleState {
                id: self.id[k],
                position: self.x[k].to3(),
                velocity: self.v[k].to3(),
                omega: self.w[k].to3(),
                radius: self.r[k],
                species: self.species[k],
                tag: self.tag[k],
            })
            .collect()
    }

    /// Every touching contact (particle pairs ordered by (i, j) id, then walls).
    pub fn contacts(&self) -> Vec<ContactState> {
        let mut out = vec![];
        for i in 0..self.len() {
            for k in self.nl.start[i] as usize..self.nl.start.get(i + 1).map_or(0, |&s| s as usize)
            {
                let s = &self.pairs[k];
                if s.flags & 1 == 0 {
                    continue;
                }
                let j = self.nl.j[k] as usize;
                // orient so that i has the smaller id
                let (a, b, sign) = if self.id[i] < self.id[j] {
                    (i, j, 1.0)
                } else {
                    (j, i, -1.0)
                };
                let d = self.x[a] - self.x[b];
                let dist = d.norm();
                let n = d * (1.0 / dist);
                let delta = self.r[a] + self.r[b] - dist;
                let force = s.force * sign;
                let fnm = force.dot(n);
                let ft = force - n * fnm;
                let point = self.x[a] - n * (self.r[a] - 0.5 * delta);
                out.push(ContactState {
                    i: self.id[a],
                    j: Some(self.id[b]),
                    wall: None,
                    point: point.to3(),
                    normal: n.to3(),
                    branch: (self.x[b] - self.x[a]).to3(),
                    overlap: delta,
                    fn_mag: fnm,
                    ft: ft.to3(),
                    sliding: s.flags & 2 != 0,
                });
            }
        }
        out.sort_by_key(|c| (c.i, c.j));
        let nw = self.walls.len();
        for k in self.by_id() {
            for wi in 0..nw {
                let s = &self.wall_slots[k * nw + wi];
                if s.flags & 1 == 0 {
                    continue;
                }
                if let Some(pr) = self.walls[wi].probe(self.x[k], self.r[k]) {
                    let fnm = s.force.dot(pr.normal);
                    let ft = s.force - pr.normal * fnm;
                    let a = self.r[k] - 0.5 * pr.delta;
                    out.push(ContactState {
                        i: self.id[k],
                        j: None,
                        wall: Some(wi as u32),
                        point: (self.x[k] - pr.normal * a).to3(),
                        normal: pr.normal.to3(),
                        branch: (pr.normal * (-2.0 * a)).to3(),
                        overlap: pr.delta,
                        fn_mag: fnm,
                        ft: ft.to3(),
                        sliding: s.flags & 2 != 0,
                    });
                }
            }
        }
        out
    }

    /// Translational + rotational kinetic energy (fixed-order sum).
    pub fn kinetic_energy(&self) -> f64 {
        fixed_sum(self.len(), 0.0, |k| {
            0.5 * self.v[k].norm2() / self.inv_m[k] + 0.5 * self.w[k].norm2() / self.inv_i[k]
        })
    }

    /// Translational kinetic energy only.
    pub fn translational_energy(&self) -> f64 {
        fixed_sum(self.len(), 0.0, |k| 0.5 * self.v[k].norm2() / self.inv_m[k])
    }

    /// Largest particle speed.
    pub fn max_speed(&self) -> f64 {
        self.v.iter().map(|v| v.norm()).fold(0.0, f64::max)
    }

    /// Elastic energy stored in the normal springs of touching pairs, for the
    /// linear law ½ kn δ² (Hertz: 2/5 kn(δ) δ², the integral of the Hertz force).
    /// Tangential springs add ½ kt |ξ|² (linear law).
    pub fn elastic_energy(&self) -> f64 {
        let mut e = 0.0;
        let hertz = self.cfg.contact.law == LawKind::HertzMindlin;
        for i in 0..self.len() {
            for k in self.nl.start[i] as usize..self.nl.start.get(i + 1).map_or(0, |&s| s as usize)
            {
                let j = self.nl.j[k] as usize;
                let delta = self.r[i] + self.r[j] - (self.x[i] - self.x[j]).norm();
                if delta <= 0.0 {
                    continue;
                }
                let p = self
                    .table
                    .get(self.species[i] as usize, self.species[j] as usize);
                if hertz {
                    let rs = self.r[i] * self.r[j] / (self.r[i] + self.r[j]);
                    e += 0.4 * p.kn * (rs * delta).sqrt() * delta * delta;
                } else {
                    e += 0.5 * p.kn * delta * delta + 0.5 * p.kt * self.pairs[k].hist.norm2();
                }
            }
        }
        let nw = self.walls.len();
        for k in 0..self.len() {
            for wi in 0..nw {
                if let Some(pr) = self.walls[wi].probe(self.x[k], self.r[k]) {
                    let p = self
                        .table
                        .get(self.species[k] as usize, self.wall_species[wi] as usize);
                    let hist = self.wall_slots[k * nw + wi].hist;
                    if hertz {
                        e += 0.4 * p.kn * (self.r[k] * pr.delta).sqrt() * pr.delta * pr.delta;
                    } else {
                        e += 0.5 * p.kn * pr.delta * pr.delta + 0.5 * p.kt * hist.norm2();
                    }
                }
            }
        }
        e
    }

    /// Total linear momentum.
    pub fn momentum(&self) -> D::V {
        fixed_sum(self.len(), D::V::zero(), |k| {
            self.v[k] * (1.0 / self.inv_m[k])
        })
    }

    /// Total angular momentum about the origin (orbital + spin).
    pub fn angular_momentum(&self) -> D::A {
        fixed_sum(self.len(), D::A::zero(), |k| {
            D::cross_vv(self.x[k], self.v[k] * (1.0 / self.inv_m[k]))
                + self.w[k] * (1.0 / self.inv_i[k])
        })
    }

    /// Bytes of the state (id, x, v, ω per particle, in id order; little endian):
    /// what `state_hash` hashes.
    pub fn state_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(self.len() * 80);
        for k in self.by_id() {
            b.extend_from_slice(&self.id[k].to_le_bytes());
            for c in self.x[k]
                .to3()
                .into_iter()
                .chain(self.v[k].to3())
                .chain(self.w[k].to3())
            {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b
    }
}
