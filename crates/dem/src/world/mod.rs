//! The simulation state and the time step.
//!
//! Storage is structure-of-arrays in *storage order*, which the engine
//! re-sorts by cell from time to time for cache locality; every particle keeps
//! its user-given `id`, and everything leaving the engine (frames, contacts,
//! the state hash) is ordered by id.
//!
//! One step (velocity Verlet, as LAMMPS/LIGGGHTS `nve/sphere`):
//! 0. walls advance (`Wall::advance`: moving geometry; analytic walls do not move);
//! 1. half kick + drift: `v += (F/m + g) dt/2`, `ω += T/I dt/2`, `x += v dt`;
//! 2. rebuild the Verlet list if some particle moved more than skin/2
//!    (tangential histories are carried across);
//! 3. pair pass over the half list (`pairs`: parallel over blocks of
//!    consecutive particles, in the serial loop's order), then the wall
//!    contacts; every particle that touched something gets its "touched
//!    since last cleared" flag set ([`World::take_touched`]);
//! 4. the second half kick, deferred to the next step's drift pass.
//!
//! No step depends on the thread count or on hash-map order, so results are
//! bitwise identical for 1, 2, … threads (tested).
//!
//! The module is split by concern:
//! - `setup`: construction, particles and walls, accessors, input validation;
//! - `limits`: critical time step and stability limit;
//! - `neighbors`: Verlet-list rebuild and the spatial re-sort;
//! - `step`: the velocity-Verlet step and the force evaluation it calls;
//! - `drift`: the step's half kicks and drift, over flat components;
//! - `pairs`: the deterministic parallel pair pass;
//! - `shaped`: its local rows in a shaped 2D world, four pairs at a time;
//! - `walls`: wall candidates, wall contacts (one dense slot per (particle,
//!   analytic wall); any number per particle for meshes), moving walls;
//! - `observe`: what leaves the engine (particles, contacts, energies, state bytes).

use crate::contact::{ContactOptions, Material, PairTable};
use crate::domain::Domain;
use crate::math::{Dim, Vector};
use crate::neighbor::VerletList;
use crate::wall::Wall;

mod cell;
mod drift;
mod limits;
mod neighbors;
mod observe;
mod pairs;
mod round_lanes;
mod setup;
mod shaped;
mod state;
mod step;
mod walls;

pub(crate) use cell::{CellState, PairEnergy};
pub use observe::{ContactState, ParticleState};
pub use pairs::MIN_BLOCK;
pub(crate) use pairs::{BlockPlan, PairForce};
pub use round_lanes::{force_scalar_round, lanes_on as round_lanes_on};
pub use shaped::{force_scalar_shaped, lanes_on as shaped_lanes_on};
pub(crate) use walls::{FeatureContact, WallSlot};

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
    // (shape and orientation: [`World::add_shaped_particle`])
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
    /// Default 4: particles move at most skin/2 between rebuilds, so the
    /// Morton order of one rebuild still holds nearly everywhere four
    /// rebuilds later, and three re-sorts in four (keys, sort, the permute
    /// of every per-particle array, a second binning) are saved. Measured
    /// on the Hooke reference drum with two worlds stepping in turn in one
    /// process, each keeping its own order (BENCHMARKS.md, session 23):
    /// every 4th rebuild was 1.6–3.9 % faster than every rebuild with 1
    /// thread and 2.1–4.2 % with 2; every 2nd (fewer re-sorts saved) and
    /// every 8th and 16th (more locality lost) gained less with 1 thread,
    /// 0.3–2.1 %. Which rebuilds re-sort is part of the state (the rebuild
    /// count is checkpointed), so a restart keeps the bits.
    pub resort_every: u32,
    /// Stop with an error when an overlap exceeds this fraction of the smaller radius.
    pub max_overlap_fraction: f64,
    pub mass_model: MassModel,
    /// Open space or a periodic cell ([`crate::domain`]).
    pub domain: Domain,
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
            domain: Domain::Open,
        }
    }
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
    /// The species of every particle when they all have the same one
    /// (`None` for none or several): the pair pass then looks the pair's
    /// parameters up once per pass, not once per touching pair. Kept by
    /// [`World::note_species`] wherever `species` changes.
    pub(crate) uniform_species: Option<u32>,
    pub(crate) tag: Vec<u32>,
    /// Orientation (an angle in 2D; zero-sized in 3D).
    pub(crate) orient: Vec<D::Orient>,
    /// Shaped worlds only (else empty): per particle, half its core
    /// segment's length (0 for round particles) and its cap radius (`r`
    /// is then the bounding radius, which the neighbour search uses).
    pub(crate) half: Vec<f64>,
    pub(crate) cap: Vec<f64>,
    /// Shaped worlds: each orientation at the last list build (a turn moves
    /// an elongated particle's tips: the rebuild criterion counts it).
    pub(crate) orient_ref: Vec<D::Orient>,
    /// 1 where the particle touched another particle or a wall (overlap > 0)
    /// at some force evaluation since the flags were last cleared: set by the
    /// pair pass, read and cleared by observers (see [`World::take_touched`]).
    pub(crate) touched: Vec<u8>,
    pub(crate) x_ref: Vec<D::V>,
    /// Tangential spring of each Verlet-list pair.
    pub(crate) hist: Vec<D::V>,
    /// Shaped worlds only (else empty): the spring of each pair's second
    /// contact point (side–side contacts have two, [`crate::shape`]).
    pub(crate) hist2: Vec<D::V>,
    /// Per pair: bit 0 touching, bit 1 sliding, bit 2 the second point
    /// touching, bit 3 it slides (kept apart from `hist` so that
    /// the many non-touching pairs cost one byte of traffic).
    pub(crate) pflags: Vec<u8>,
    /// Pass-A forces of the block-crossing pairs (indexed like `plan.remote`).
    pub(crate) remote_force: Vec<PairForce<D>>,
    /// The pair pass's row sums (force and torque on each row's particle
    /// from its own pairs), zero between passes.
    pub(crate) row_sums: Vec<(D::V, D::A)>,
    /// Force on i of every touching pair, written only while recording.
    pub(crate) rec_force: Vec<D::V>,
    /// The same for the second contact point (shaped worlds).
    pub(crate) rec_force2: Vec<D::V>,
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
    /// Shaped worlds only (else empty): per (particle, analytic wall), the
    /// contact of the segment's + end (`wall_slots` holds the − end's, or
    /// a round particle's).
    pub(crate) wall_slots2: Vec<WallSlot<D>>,
    /// Per wall, the particles (sorted) within `skin` of it at the last list
    /// build: only they can touch it before the next build, since nothing
    /// moves more than skin/2 in between (analytic walls do not move; a wall
    /// with moving geometry must force a rebuild when it has moved skin/2).
    pub(crate) wall_cand: Vec<Vec<u32>>,
    /// Per particle (storage order), its contacts with the features of
    /// multi-contact walls (meshes), any number each, ordered by (wall,
    /// feature key). Empty (not one empty list per particle) when the world
    /// has no such wall.
    pub(crate) feat: Vec<Vec<FeatureContact<D>>>,
    /// Per particle, the (wall, feature, distance) candidates of the last
    /// refresh, sorted (the features within skin of it; see `wall_cand`).
    /// A feature at distance d then is farther than d − (how far the
    /// particle has moved since) − (how far the wall has moved since) now:
    /// only the features that may touch are tested at each step.
    pub(crate) feat_cand: Vec<Vec<(u32, u32, f64)>>,
    /// Per wall, how far its geometry has moved since its candidates were
    /// found ([`crate::Wall::moved_since_mark`]), as of this step.
    pub(crate) wall_moved: Vec<f64>,
    pub(crate) nl: VerletList,
    pub(crate) walls: Vec<Box<dyn Wall<D>>>,
    /// The periodic cell, its controller and energy ledger (`None`: open space).
    pub(crate) cell: Option<CellState>,
    /// Per Verlet-list pair, its share of the ledger at the last evaluation
    /// (periodic worlds only; summed in pair order).
    pub(crate) pair_energy: Vec<PairEnergy<D>>,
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
