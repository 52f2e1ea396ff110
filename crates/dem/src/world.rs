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

/// Smallest block of the parallel pair pass.
pub const MIN_BLOCK: usize = 1024;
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
    /// Neighbour-list skin (m). `None`: 10 % of the largest diameter.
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
            resort_every: 1,
            max_overlap_fraction: 0.4,
            mass_model: MassModel::Sphere,
        }
    }
}

/// Force of a pair that crosses blocks of the parallel pair pass (force on i,
/// torques on i and j), kept from pass A for the gathers.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct PairForce<D: Dim> {
    pub force: D::V,
    pub tq_i: D::A,
    pub tq_j: D::A,
    pub touching: bool,
}

/// How the pair pass is split into blocks of consecutive particles, with the
/// pairs that cross blocks listed once per list build.
#[derive(Clone, Debug, Default)]
pub(crate) struct BlockPlan {
    pub block: usize,
    /// First pair index of each block's rows (nblocks + 1 entries).
    pub kb: Vec<usize>,
    /// (row i, pair k) of pairs whose partner lies in a later block, by block.
    pub remote: Vec<(u32, u32)>,
    pub remote_start: Vec<usize>,
    /// (particle offset in its block, index into `remote`) of the same pairs
    /// seen from the partner's side, by block, then particle, then pair index.
    pub incoming: Vec<(u32, u32)>,
    pub incoming_start: Vec<usize>,
}

impl BlockPlan {
    fn new(nl: &VerletList, n: usize, block: usize) -> Self {
        let nblocks = n.div_ceil(block).max(1);
        let kb: Vec<usize> = (0..=nblocks)
            .map(|b| nl.start[(b * block).min(n)] as usize)
            .collect();
        let mut remote = vec![];
        let mut remote_start = vec![0];
        let mut inc: Vec<(u32, u32, u32)> = vec![];
        for b in 0..nblocks {
            let i1 = ((b + 1) * block).min(n);
            for i in b * block..i1 {
                for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                    let j = nl.j[k] as usize;
                    if j >= i1 {
                        inc.push((j as u32, k as u32, remote.len() as u32));
                        remote.push((i as u32, k as u32));
                    }
                }
            }
            remote_start.push(remote.len());
        }
        inc.sort_unstable();
        let mut incoming = Vec::with_capacity(inc.len());
        let mut incoming_start = vec![0];
        let mut q = 0;
        for b in 0..nblocks {
            let end = ((b + 1) * block).min(n) as u32;
            while q < inc.len() && inc[q].0 < end {
                incoming.push((inc[q].0 - (b * block) as u32, inc[q].2));
                q += 1;
            }
            incoming_start.push(incoming.len());
        }
        BlockPlan {
            block,
            kb,
            remote,
            remote_start,
            incoming,
            incoming_start,
        }
    }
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
    /// Tangential spring of each Verlet-list pair.
    pub(crate) hist: Vec<D::V>,
    /// Per pair: bit 0 touching, bit 1 sliding (kept apart from `hist` so that
    /// the many non-touching pairs cost one byte of traffic).
    pub(crate) pflags: Vec<u8>,
    /// Pass-A forces of the block-crossing pairs (indexed like `plan.remote`).
    pub(crate) remote_force: Vec<PairForce<D>>,
    /// Force on i of every touching pair, written only while recording.
    pub(crate) rec_force: Vec<D::V>,
    record: bool,
    rec_valid: bool,
    /// The second half kick of the last step has not been applied to `v`, `w`
    /// yet: it is done at the start of the next step's drift pass (one pass
    /// over the particles less per step). Readers see the kicked values
    /// through [`World::vel`] and [`World::spin`], computed with the same
    /// operations, so nothing observable changes.
    kick_pending: bool,
    pub(crate) plan: BlockPlan,
    pub(crate) wall_slots: Vec<WallSlot<D>>,
    /// 1 where (particle, wall) touched at the last evaluation: a compact copy
    /// of `wall_slots[..].flags & 1`, so that the many non-touching checks do
    /// not pull the wide slots through the cache.
    pub(crate) wall_touch: Vec<u8>,
    /// Per wall, the particles (sorted) within `skin` of it at the last list
    /// build: only they can touch it before the next build, since nothing
    /// moves more than skin/2 in between (analytic walls do not move; a wall
    /// with moving geometry must force a rebuild when it has moved skin/2).
    pub(crate) wall_cand: Vec<Vec<u32>>,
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
            hist: vec![],
            pflags: vec![],
            remote_force: vec![],
            rec_force: vec![],
            record: true,
            rec_valid: false,
            kick_pending: false,
            plan: BlockPlan::default(),
            wall_slots: vec![],
            wall_touch: vec![],
            wall_cand: vec![],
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
    /// Velocity of storage index `k` at the current time.
    #[inline]
    fn vel(&self, k: usize) -> D::V {
        if self.kick_pending {
            self.v[k] + (self.f[k] * self.inv_m[k] + self.cfg.gravity) * (0.5 * self.cfg.dt)
        } else {
            self.v[k]
        }
    }

    /// Angular velocity of storage index `k` at the current time.
    #[inline]
    fn spin(&self, k: usize) -> D::A {
        if self.kick_pending {
            self.w[k] + self.t[k] * (self.inv_i[k] * (0.5 * self.cfg.dt))
        } else {
            self.w[k]
        }
    }

    /// Apply a pending half kick (before anything changes dt, forces or particles).
    fn flush_kick(&mut self) {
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

    /// Number of touching contacts (particles and walls) of every particle at
    /// the last evaluation, in id order (0 = airborne).
    pub fn contact_counts(&self) -> Vec<u32> {
        let n = self.len();
        let mut c = vec![0u32; n];
        for i in 0..n {
            for k in self.nl.start[i] as usize..self.nl.start.get(i + 1).map_or(0, |&s| s as usize)
            {
                if self.pflags[k] & 1 != 0 {
                    c[i] += 1;
                    c[self.nl.j[k] as usize] += 1;
                }
            }
        }
        let nw = self.walls.len();
        for (q, &t) in self.wall_touch.iter().enumerate() {
            c[q / nw.max(1)] += t as u32;
        }
        self.by_id().into_iter().map(|k| c[k]).collect()
    }

    /// Touching particle pairs at the last evaluation.
    pub fn touching_pairs(&self) -> usize {
        self.pflags.iter().filter(|&&f| f & 1 != 0).count()
    }

    /// Store every touching pair's force at each evaluation so that
    /// [`World::contacts`] can report it (default on; drivers switch it off
    /// between snapshots, which saves memory traffic in the pair pass).
    pub fn set_record_contacts(&mut self, on: bool) {
        self.record = on;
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
        self.flush_kick();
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
        self.flush_kick();
        self.walls.push(wall);
        self.wall_species.push(species);
        self.wall_slots = vec![WallSlot::default(); self.len() * self.walls.len()];
        self.wall_touch = vec![0; self.len() * self.walls.len()];
    }

    fn resize_wall_slots(&mut self) {
        self.wall_slots
            .resize(self.len() * self.walls.len(), WallSlot::default());
        self.wall_touch.resize(self.len() * self.walls.len(), 0);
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
        fn take<T: Copy + Send + Sync>(v: &mut Vec<T>, sel: &[usize]) {
            let nv: Vec<T> = sel.par_iter().with_min_len(CHUNK).map(|&k| v[k]).collect();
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
            self.wall_touch = self.wall_slots.iter().map(|s| s.flags & 1).collect();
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
            self.permute(&order);
            let old_of: Vec<u32> = order.iter().map(|&k| k as u32).collect();
            // re-bin in the new order (cheap; keeps the grid consistent)
            grid = CellGrid::build::<D>(&self.x, cell);
            old_of
        } else {
            (0..n as u32).collect()
        };
        let nl = VerletList::build::<D>(&self.x, &self.r, self.skin, &grid);
        let old_nl = std::mem::take(&mut self.nl);
        let old_hist = std::mem::take(&mut self.hist);
        let old_flags = std::mem::take(&mut self.pflags);
        let mut hist = vec![D::V::zero(); nl.pairs()];
        let mut flags = vec![0u8; nl.pairs()];
        if !old_hist.is_empty() {
            hist.par_chunks_mut(CHUNK)
                .zip(flags.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, (hc, fc))| {
                    // row of pair k: advance through start[]
                    let k0 = c * CHUNK;
                    let mut i = nl.start.partition_point(|&s| (s as usize) <= k0) - 1;
                    for o in 0..hc.len() {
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
                            if old_flags[ok] & 1 != 0 {
                                hc[o] = old_hist[ok] * sign;
                                fc[o] = old_flags[ok];
                            }
                        }
                    }
                });
        }
        self.rec_force = vec![D::V::zero(); hist.len()];
        self.rec_valid = false;
        self.plan = BlockPlan::default();
        self.hist = hist;
        self.pflags = flags;
        self.nl = nl;
        self.x_ref.clone_from(&self.x);
        self.wall_candidates();
        self.rebuilds += 1;
        self.need_rebuild = false;
    }

    /// Build the neighbour list and the forces of the current state if needed
    /// (called by [`World::step`]; call it before reading contacts at t = 0).
    pub fn prepare(&mut self) -> Result<(), DemError> {
        if self.need_rebuild {
            self.flush_kick();
            self.rebuild();
            self.compute_forces()?;
        }
        Ok(())
    }

    /// Rebuild the per-wall candidate lists and drop stale wall state of
    /// particles that are now too far to touch.
    fn wall_candidates(&mut self) {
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

    /// Advance one time step.
    pub fn step(&mut self) -> Result<(), DemError> {
        self.prepare()?;
        let dt = self.cfg.dt;
        let half = 0.5 * dt;
        let g = self.cfg.gravity;
        let skin_half2 = 0.25 * self.skin * self.skin;
        // 1. (the previous step's pending second half kick, then) half kick + drift
        let pending = self.kick_pending;
        self.kick_pending = false;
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
                    if pending {
                        vc[o] += (f[k] * inv_m[k] + g) * half;
                        wc[o] += t[k] * (inv_i[k] * half);
                    }
                    vc[o] += (f[k] * inv_m[k] + g) * half;
                    wc[o] += t[k] * (inv_i[k] * half);
                    xc[o] += vc[o] * dt;
                    let d2 = (xc[o] - x_ref[k]).norm2();
                    if !d2.is_finite() {
                        bad.get_or_insert(k);
                    } else if d2 > worst {
                        worst = d2;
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
        // 4. second half kick: deferred to the next drift pass (see `kick_pending`)
        self.kick_pending = true;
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
        let (pair_bad, wall_bad) = self.pair_forces::<HERTZ>();
        if let Some((i, frac)) = pair_bad {
            return Err(self.blow_up(
                i,
                format!("overlap of {:.1} % of the smaller radius", 100.0 * frac),
            ));
        }
        if let Some((p, frac)) = wall_bad {
            return Err(self.blow_up(
                p,
                format!("wall overlap of {:.1} % of the radius", 100.0 * frac),
            ));
        }
        Ok(())
    }

    /// The pair kernel for pair (i, j) with its spring `hist` and `flags`.
    /// Returns the force on i, n × F_t and the two lever arms, or `None` when apart.
    #[inline(always)]
    fn pair_kernel<const HERTZ: bool>(
        &self,
        i: usize,
        j: usize,
        hist: &mut D::V,
        flags: &mut u8,
        bad: &mut Option<(usize, f64)>,
    ) -> Option<(D::V, D::A, f64, f64)> {
        // SAFETY: i and j come from the Verlet list, which only holds indices
        // below len(); every per-particle array has len() entries.
        debug_assert!(i < self.len() && j < self.len());
        let (xi, xj, ri, rj) = unsafe {
            (
                *self.x.get_unchecked(i),
                *self.x.get_unchecked(j),
                *self.r.get_unchecked(i),
                *self.r.get_unchecked(j),
            )
        };
        let d = xi - xj;
        let rs = ri + rj;
        let d2 = d.norm2();
        if d2 >= rs * rs {
            if *flags != 0 {
                *flags = 0;
                *hist = D::V::zero();
            }
            return None;
        }
        let dist = d2.sqrt();
        let nrm = d * (1.0 / dist);
        let delta = rs - dist;
        let rmin = ri.min(rj);
        if delta > self.cfg.max_overlap_fraction * rmin && bad.is_none() {
            *bad = Some((i, delta / rmin));
        }
        let ai = ri - 0.5 * delta;
        let aj = rj - 0.5 * delta;
        // SAFETY: as above.
        let (vi, vj, wi, wj, mi, mj, si, sj) = unsafe {
            (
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
        let vc = (vi - vj) - D::cross_av(wi * ai + wj * aj, nrm);
        let p = self.table.get(si, sj);
        let input = ContactInput::<D> {
            n: nrm,
            delta,
            vc,
            mstar: 1.0 / (mi + mj),
            rstar: if HERTZ { ri * rj / rs } else { 0.0 },
        };
        let out =
            contact_force::<D, HERTZ>(p, self.cfg.contact.limit_force, self.cfg.dt, &input, hist);
        *flags = 1 | ((out.sliding as u8) << 1);
        Some((out.force, D::cross_vv(nrm, out.ft), ai, aj))
    }

    /// Rows `i0..i1` of the serial loop, for the particles `i0..i1` whose force
    /// and torque slices are `fb`, `tb`: local pairs are evaluated and
    /// accumulated on both sides; block-crossing ones (partner ≥ `i1`) are read
    /// back from `remote` (this block's pass-A results, in pair order).
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn rows_local<const HERTZ: bool>(
        &self,
        i0: usize,
        i1: usize,
        kbase: usize,
        hist: &mut [D::V],
        flags: &mut [u8],
        remote: &[PairForce<D>],
        rec: Option<&mut [D::V]>,
        fb: &mut [D::V],
        tb: &mut [D::A],
        bad: &mut Option<(usize, f64)>,
    ) {
        let nl = &self.nl;
        let k_end = nl.start[i1] as usize;
        assert!(
            k_end - kbase <= hist.len()
                && k_end - kbase <= flags.len()
                && i1 - i0 <= fb.len()
                && i1 - i0 <= tb.len()
        );
        let mut rcur = 0usize;
        let mut rec = rec;
        for i in i0..i1 {
            let mut fo = D::V::zero();
            let mut to = D::A::zero();
            for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                let o = k - kbase;
                // SAFETY: o < hist.len() and flags.len() (asserted above); j < n by
                // the list invariant, and j − i0 < i1 − i0 ≤ fb.len() for local pairs.
                unsafe {
                    let j = *nl.j.get_unchecked(k) as usize;
                    if j >= i1 {
                        let pf = &remote[rcur];
                        rcur += 1;
                        if pf.touching {
                            fo += pf.force;
                            to += pf.tq_i;
                        }
                        continue;
                    }
                    if let Some((force, c, ai, aj)) = self.pair_kernel::<HERTZ>(
                        i,
                        j,
                        hist.get_unchecked_mut(o),
                        flags.get_unchecked_mut(o),
                        bad,
                    ) {
                        if let Some(r) = rec.as_deref_mut() {
                            r[o] = force;
                        }
                        fo += force;
                        to += c * (-ai);
                        *fb.get_unchecked_mut(j - i0) -= force;
                        *tb.get_unchecked_mut(j - i0) += c * (-aj);
                    }
                }
            }
            fb[i - i0] += fo;
            tb[i - i0] += to;
        }
    }

    /// Pair forces into `f` and `t`, in parallel over blocks of consecutive
    /// (spatially sorted) particles, with the result bitwise equal to the plain
    /// serial loop "for each row i, for each pair (i, j): f[i] += F, f[j] −= F"
    /// for any thread count and any block size:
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
    fn pair_forces<const HERTZ: bool>(&mut self) -> (Option<(usize, f64)>, Option<(usize, f64)>) {
        let n = self.len();
        // The block partition does not change the result (see above), so it
        // may follow the thread count: few large blocks keep remote pairs rare.
        let threads = rayon::current_num_threads();
        let block = if threads == 1 {
            n.max(1)
        } else {
            n.div_ceil(2 * threads).max(MIN_BLOCK)
        };
        if self.plan.block != block || self.plan.kb.is_empty() {
            self.plan = BlockPlan::new(&self.nl, n, block);
            self.remote_force = vec![PairForce::default(); self.plan.remote.len()];
        }
        let record = self.record;
        let mut hist = std::mem::take(&mut self.hist);
        let mut flags = std::mem::take(&mut self.pflags);
        let mut remote_force = std::mem::take(&mut self.remote_force);
        let mut rec_force = std::mem::take(&mut self.rec_force);
        let mut f = std::mem::take(&mut self.f);
        let mut t = std::mem::take(&mut self.t);
        let mut wall_slots = std::mem::take(&mut self.wall_slots);
        let mut wall_touch = std::mem::take(&mut self.wall_touch);
        let this = &*self;
        let plan = &this.plan;
        let kb = &plan.kb;
        fn split_blocks<'a, T>(mut rest: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
            let mut out = Vec::with_capacity(bounds.len());
            for w in bounds.windows(2) {
                let (a, b) = rest.split_at_mut(w[1] - w[0]);
                out.push(a);
                rest = b;
            }
            out
        }
        // pass A: remote pairs
        let bad_a = if plan.remote.is_empty() {
            None
        } else {
            split_blocks(&mut hist, kb)
                .into_par_iter()
                .zip(split_blocks(&mut flags, kb))
                .zip(split_blocks(&mut remote_force, &plan.remote_start))
                .enumerate()
                .map(|(b, ((hb, flb), rf))| {
                    let mut bad = None;
                    for (slot, &(i, k)) in rf
                        .iter_mut()
                        .zip(&plan.remote[plan.remote_start[b]..plan.remote_start[b + 1]])
                    {
                        let o = k as usize - kb[b];
                        let j = this.nl.j[k as usize] as usize;
                        *slot = match this.pair_kernel::<HERTZ>(
                            i as usize,
                            j,
                            &mut hb[o],
                            &mut flb[o],
                            &mut bad,
                        ) {
                            Some((force, c, ai, aj)) => PairForce {
                                force,
                                tq_i: c * (-ai),
                                tq_j: c * (-aj),
                                touching: true,
                            },
                            None => PairForce::default(),
                        };
                    }
                    bad
                })
                .reduce(|| None, |a, b| a.or(b))
        };
        // pass B (one parallel region per step for the rest): per block, the
        // incoming remote pairs (by particle, then pair index), the serial loop
        // over local pairs, then the block's wall contacts
        let nw = this.walls.len();
        let wb: Vec<usize> = (0..kb.len()).map(|b| (b * block).min(n) * nw).collect();
        let rf_r = &remote_force;
        let recs: Vec<Option<&mut [D::V]>> = if record {
            split_blocks(&mut rec_force, kb)
                .into_iter()
                .map(Some)
                .collect()
        } else {
            (0..kb.len() - 1).map(|_| None).collect()
        };
        let (bad_b, bad_w) = split_blocks(&mut hist, kb)
            .into_par_iter()
            .zip(split_blocks(&mut flags, kb))
            .zip(recs)
            .zip(f.par_chunks_mut(block).zip(t.par_chunks_mut(block)))
            .zip(
                split_blocks(&mut wall_slots, &wb)
                    .into_par_iter()
                    .zip(split_blocks(&mut wall_touch, &wb)),
            )
            .enumerate()
            .map(|(b, ((((hb, flb), rec), (fb, tb)), (wsb, wtb)))| {
                let mut bad = None;
                let mut badw = None;
                let (i0, i1) = (b * block, ((b + 1) * block).min(n));
                fb.iter_mut().for_each(|v| *v = D::V::zero());
                tb.iter_mut().for_each(|v| *v = D::A::zero());
                for &(po, ri) in &plan.incoming[plan.incoming_start[b]..plan.incoming_start[b + 1]]
                {
                    let pf = &rf_r[ri as usize];
                    if pf.touching {
                        fb[po as usize] -= pf.force;
                        tb[po as usize] += pf.tq_j;
                    }
                }
                let rem = &rf_r[plan.remote_start[b]..plan.remote_start[b + 1]];
                this.rows_local::<HERTZ>(i0, i1, kb[b], hb, flb, rem, rec, fb, tb, &mut bad);
                if nw > 0 {
                    this.walls_range::<HERTZ>(i0, fb, tb, wsb, wtb, &mut badw);
                }
                (bad, badw)
            })
            .reduce(|| (None, None), |a, b| (a.0.or(b.0), a.1.or(b.1)));
        if record {
            // block-crossing pairs: their forces are in remote_force
            for (r, &(_, k)) in plan.remote.iter().enumerate() {
                rec_force[k as usize] = remote_force[r].force;
            }
        }
        self.hist = hist;
        self.pflags = flags;
        self.remote_force = remote_force;
        self.rec_force = rec_force;
        self.rec_valid = record;
        self.f = f;
        self.t = t;
        self.wall_slots = wall_slots;
        self.wall_touch = wall_touch;
        (bad_a.or(bad_b), bad_w)
    }

    /// Wall contacts of the particles `p0..p0 + fb.len()`, added to their
    /// forces and torques after the pair sums (walls outer, particles inner:
    /// each particle adds its wall forces in wall order).
    #[allow(clippy::too_many_arguments)]
    fn walls_range<const HERTZ: bool>(
        &self,
        p0: usize,
        fb: &mut [D::V],
        tb: &mut [D::A],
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
                    self.cfg.contact.limit_force,
                    self.cfg.dt,
                    &input,
                    &mut slot.hist,
                );
                fb[o] += out.force;
                tb[o] += D::cross_vv(pr.normal, out.ft) * (-a);
                slot.force = out.force;
                slot.flags = 1 | ((out.sliding as u8) << 1);
                tw[o * nw + wi] = 1;
            }
        }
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
                velocity: self.vel(k).to3(),
                omega: self.spin(k).to3(),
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
                let fl = self.pflags[k];
                if fl & 1 == 0 {
                    continue;
                }
                assert!(
                    self.rec_valid,
                    "contact forces were not recorded at the last evaluation (World::set_record_contacts)"
                );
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
                let force = self.rec_force[k] * sign;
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
                    sliding: fl & 2 != 0,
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
            0.5 * self.vel(k).norm2() / self.inv_m[k] + 0.5 * self.spin(k).norm2() / self.inv_i[k]
        })
    }

    /// Translational kinetic energy only.
    pub fn translational_energy(&self) -> f64 {
        fixed_sum(self.len(), 0.0, |k| {
            0.5 * self.vel(k).norm2() / self.inv_m[k]
        })
    }

    /// Largest particle speed.
    pub fn max_speed(&self) -> f64 {
        (0..self.len())
            .map(|k| self.vel(k).norm())
            .fold(0.0, f64::max)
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
                    e += 0.5 * p.kn * delta * delta + 0.5 * p.kt * self.hist[k].norm2();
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
            self.vel(k) * (1.0 / self.inv_m[k])
        })
    }

    /// Total angular momentum about the origin (orbital + spin).
    pub fn angular_momentum(&self) -> D::A {
        fixed_sum(self.len(), D::A::zero(), |k| {
            D::cross_vv(self.x[k], self.vel(k) * (1.0 / self.inv_m[k]))
                + self.spin(k) * (1.0 / self.inv_i[k])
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
                .chain(self.vel(k).to3())
                .chain(self.spin(k).to3())
            {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b
    }
}
