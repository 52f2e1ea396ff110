//! From a checked [`Scenario`] to a [`dem::World`].

use crate::ScenarioError;
use crate::spec::{DtSpec, LineControl, Scenario, WallKind};
use dem::checkpoint::{CheckpointError, Checkpointer};
use dem::contact::{Material, PairParams, PairTable};
use dem::driver::{RunPlan, RunStats};
use dem::sink::Sink;
use dem::{
    ContactOptions, ControlledPlane, Cylinder, Dim, Dim2, Dim3, LawKind, ParticleInit, Plane,
    SurfaceMotion, Vector, WallControl, World, WorldConfig,
};
use yamlcheck::Problems;

/// A world of either dimension.
pub enum AnyWorld {
    D2(World<Dim2>),
    D3(World<Dim3>),
}

/// A built scenario: the world and what to run.
pub struct Built {
    pub world: AnyWorld,
    pub plan: RunPlan,
}

macro_rules! each {
    ($w:expr, $x:ident => $e:expr) => {
        match $w {
            AnyWorld::D2($x) => $e,
            AnyWorld::D3($x) => $e,
        }
    };
}

impl AnyWorld {
    pub fn len(&self) -> usize {
        each!(self, w => w.len())
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn dt(&self) -> f64 {
        each!(self, w => w.dt())
    }
    pub fn critical_dt(&self) -> f64 {
        each!(self, w => w.critical_dt())
    }
    pub fn dimension(&self) -> usize {
        match self {
            AnyWorld::D2(_) => 2,
            AnyWorld::D3(_) => 3,
        }
    }
    pub fn state_bytes(&self) -> Vec<u8> {
        each!(self, w => w.state_bytes())
    }
    pub fn run(
        &mut self,
        plan: &RunPlan,
        sink: &mut dyn Sink,
        progress: &mut dyn FnMut(f64),
    ) -> Result<RunStats, dem::DemError> {
        each!(self, w => dem::driver::run(w, plan, sink, progress))
    }
    /// [`dem::driver::run_with`]: with checkpoints, or resumed from one.
    pub fn run_with<C: Checkpointer<Dim2> + Checkpointer<Dim3>>(
        &mut self,
        plan: &RunPlan,
        sink: &mut dyn Sink,
        progress: &mut dyn FnMut(f64),
        checkpoints: Option<&mut C>,
        resume: Option<(u64, &[Vec<u8>])>,
    ) -> Result<RunStats, dem::DemError> {
        match self {
            AnyWorld::D2(w) => dem::driver::run_with(
                w,
                plan,
                sink,
                progress,
                checkpoints.map(|c| c as &mut dyn Checkpointer<Dim2>),
                resume,
            ),
            AnyWorld::D3(w) => dem::driver::run_with(
                w,
                plan,
                sink,
                progress,
                checkpoints.map(|c| c as &mut dyn Checkpointer<Dim3>),
                resume,
            ),
        }
    }
    /// The world's checkpoint bytes ([`World::save_state`]).
    pub fn save_state(&self) -> Vec<u8> {
        each!(self, w => w.save_state())
    }
    /// Put back [`AnyWorld::save_state`]'s bytes ([`World::restore_state`]).
    pub fn restore_state(&mut self, b: &[u8]) -> Result<(), CheckpointError> {
        each!(self, w => w.restore_state(b))
    }
}

/// Above this many particle-steps a scenario is refused as a mistake (about
/// 10⁶ s, twelve days, at the engine's 10⁷ particle-steps/s on one core;
/// the kiln's whole paper profile is 1.7×10¹²).
pub const MAX_PARTICLE_STEPS: f64 = 1e13;
/// Above this many bytes of frames a scenario is refused (uncompressed
/// estimate: 14 columns of 8 bytes per particle per frame).
pub const MAX_OUTPUT_BYTES: f64 = 1e11;
const FRAME_BYTES_PER_PARTICLE: f64 = 14.0 * 8.0;
/// A packing's insertion grid larger than this is refused (24 bytes a cell).
pub const MAX_PACKING_CELLS: f64 = 1e8;
/// Memory per particle assumed when checking a scenario against the
/// machine (state, neighbour list and histories; measured ≈ 0.5–1 kB).
const BYTES_PER_PARTICLE: f64 = 1000.0;

/// The machine's memory (`MemTotal` of /proc/meminfo), or 16 GB where that
/// cannot be read.
fn memory_limit_bytes() -> f64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map(|kb| kb * 1024.0)
        .unwrap_or(16e9)
}

impl Scenario {
    /// Build the world; refuses a time step above the stability limit and
    /// overlapping explicit particles (every such problem at once).
    pub fn build(&self) -> Result<Built, ScenarioError> {
        let world = match self.dimension {
            2 => AnyWorld::D2(self.build_dim::<Dim2>()?),
            _ => AnyWorld::D3(self.build_dim::<Dim3>()?),
        };
        Ok(Built {
            world,
            plan: RunPlan {
                duration: self.duration,
                frames_every: self.output.frames_every,
                contacts_every: self.output.contacts_every,
            },
        })
    }

    fn material(&self, name: &str) -> usize {
        self.materials
            .iter()
            .position(|m| m.name == name)
            .expect("checked when loading")
    }

    fn table(&self, p: &mut Problems) -> (PairTable, Vec<Material>, LawKind) {
        let nm = self.materials.len();
        let nw = self.walls.len();
        let hertz = self.contact.model == LawKind::HertzMindlin;
        let mats: Vec<Material> = self
            .materials
            .iter()
            .map(|m| {
                if hertz && (m.youngs_modulus.is_none() || m.poisson_ratio.is_none()) {
                    p.at(
                        m.line,
                        1,
                        &format!("materials.{}", m.name),
                        "hertz_mindlin needs youngs_modulus and poisson_ratio",
                    );
                }
                Material {
                    density: m.density,
                    youngs_modulus: m.youngs_modulus.unwrap_or(1.0),
                    poisson_ratio: m.poisson_ratio.unwrap_or(0.0),
                }
            })
            .collect();
        let td = self.contact.tangential_damping;
        let c = &self.contact;
        let linear = |kn: Option<f64>, kt: Option<f64>, e: f64, mu: f64| {
            let kn = kn.or(c.kn).unwrap_or(1.0);
            let kt = kt.or(c.kt).unwrap_or(c.kt_over_kn * kn);
            PairParams::linear(kn, kt, e, mu, td)
        };
        let mut t = PairTable::new(nm + nw);
        for a in 0..nm {
            for b in a..nm {
                let ov = self.interactions.iter().find(|i| {
                    let (x, y) = (self.material(&i.between[0]), self.material(&i.between[1]));
                    (x, y) == (a, b) || (y, x) == (a, b)
                });
                let e = ov.and_then(|o| o.restitution).unwrap_or(c.restitution);
                let mu = ov.and_then(|o| o.friction).unwrap_or(c.friction);
                let pp = if hertz {
                    PairParams::hertz(&mats[a], &mats[b], e, mu)
                } else {
                    linear(ov.and_then(|o| o.kn), ov.and_then(|o| o.kt), e, mu)
                };
                t.set(a, b, pp);
            }
            for (w, ws) in self.walls.iter().enumerate() {
                let e = ws.restitution.unwrap_or(c.restitution);
                let mu = ws.friction.unwrap_or(c.friction);
                let pp = if hertz {
                    // a wall is "a particle of infinite mass and radius" of its own
                    // material, or of the touching particle's material if none is given
                    let wm = ws
                        .material
                        .as_ref()
                        .map(|n| mats[self.material(n)])
                        .unwrap_or(mats[a]);
                    PairParams::hertz(&mats[a], &wm, e, mu)
                } else {
                    linear(ws.kn, ws.kt, e, mu)
                };
                t.set(a, nm + w, pp);
            }
        }
        let mut all = mats.clone();
        for ws in &self.walls {
            all.push(
                ws.material
                    .as_ref()
                    .map(|n| mats[self.material(n)])
                    .unwrap_or(mats[0]),
            );
        }
        (
            t,
            all,
            if hertz {
                LawKind::HertzMindlin
            } else {
                LawKind::Linear
            },
        )
    }

    fn build_dim<D: Dim>(&self) -> Result<World<D>, ScenarioError> {
        let mut p = Problems::new(&self.file);
        let (table, mats, law) = self.table(&mut p);
        let nm = self.materials.len();
        let cfg = WorldConfig::<D> {
            dt: match self.dt {
                DtSpec::Seconds(s) => s,
                DtSpec::FractionOfCritical(_) => 1.0,
            },
            gravity: D::vec_from3(self.gravity),
            contact: ContactOptions {
                law,
                limit_force: self.contact.limit_force,
                spring_rotation: Default::default(),
            },
            skin: self.skin,
            max_overlap_fraction: self.max_overlap_fraction,
            mass_model: self.mass_model,
            ..Default::default()
        };
        let mut w = World::new(cfg, table, mats);
        for (k, ws) in self.walls.iter().enumerate() {
            let motion = SurfaceMotion::<D> {
                center: D::vec_from3(match ws.kind {
                    WallKind::Plane { point, .. }
                    | WallKind::Cylinder { point, .. }
                    | WallKind::Line { point, .. }
                    | WallKind::Mesh { point, .. } => point,
                }),
                omega: D::angular_about(ws.rotation_axis, ws.angular_velocity),
                velocity: D::vec_from3(ws.velocity),
            };
            let mut wall: Box<dyn dem::Wall<D>> = match &ws.kind {
                WallKind::Plane { point, normal } => {
                    Box::new(Plane::<D>::new(D::vec_from3(*point), D::vec_from3(*normal)))
                }
                WallKind::Cylinder {
                    point,
                    axis,
                    radius,
                } => Box::new(Cylinder::<D>::new(
                    D::vec_from3(*point),
                    D::vec_from3(*axis),
                    *radius,
                )),
                WallKind::Line {
                    point,
                    normal,
                    control,
                } => {
                    let r_min = self
                        .particles
                        .iter()
                        .map(|p| p.shape.cap_radius(p.radius))
                        .fold(f64::INFINITY, f64::min);
                    let dt = w.dt();
                    let c = match *control {
                        LineControl::Velocity(v) => WallControl::Velocity(v),
                        LineControl::Stress {
                            stress,
                            response,
                            integral,
                            max_speed,
                        } => WallControl::Stress {
                            stress,
                            response: response.unwrap_or(20.0 * dt),
                            integral,
                            retreat: 0.0,
                            max_speed: max_speed.unwrap_or(if r_min.is_finite() {
                                0.01 * r_min / dt
                            } else {
                                1.0
                            }),
                            // (a scenario's stress line asks its contacts for any load)
                            max_contact_force: f64::INFINITY,
                        },
                    };
                    Box::new(
                        ControlledPlane::<D>::new(D::vec_from3(*point), D::vec_from3(*normal), c)
                            .expect("checked when read: a stress-controlled normal along an axis"),
                    )
                }
                // (2D scenarios with a mesh are refused when read)
                WallKind::Mesh { mesh, .. } => {
                    D::mesh_wall(dem::MeshWall::new(mesh.0.clone())).expect("a mesh in 3D")
                }
            };
            wall.set_motion(motion);
            w.add_wall(wall, (nm + k) as u32);
        }
        for ps in &self.particles {
            let init = ParticleInit {
                id: ps.id,
                position: D::vec_from3(ps.position),
                velocity: D::vec_from3(ps.velocity),
                omega: D::A::from_fn(|k| if D::D == 2 { ps.omega[2] } else { ps.omega[k] }),
                radius: ps.radius,
                species: self.material(&ps.material) as u32,
                tag: ps.tag,
            };
            let orient = D::orient_from_angle(ps.angle).unwrap_or_default();
            w.add_shaped_particle(init, ps.shape, orient)?;
        }
        let mut next_id = self.particles.iter().map(|x| x.id + 1).max().unwrap_or(0);
        // resource checks before anything is allocated for a packing
        let mut feasible = vec![true; self.packings.len()];
        let mut total = self.particles.len() as f64;
        for (k, pk) in self.packings.iter().enumerate() {
            let (lo, hi) = pk.region.bounds();
            let (rmin, rmax) = (pk.size.r_min(), pk.size.r_max());
            let extent: f64 = (0..D::D).map(|a| (hi[a] - lo[a]).max(0.0)).product();
            let one = if D::D == 3 {
                4.0 / 3.0 * std::f64::consts::PI * rmin.powi(3)
            } else {
                std::f64::consts::PI * rmin * rmin
            };
            let capacity = extent / one;
            let cells: f64 = (0..D::D)
                .map(|a| ((hi[a] - lo[a]) / (2.0 * rmax)).ceil().max(1.0))
                .product();
            let why = if pk.count as f64 > capacity {
                Some(format!(
                    "count {} cannot fit: the region's bounding box holds at most {capacity:.3e} particles of the smallest radius ({rmin:.3e} m) even packed solid",
                    pk.count
                ))
            } else if cells > MAX_PACKING_CELLS {
                Some(format!(
                    "the insertion grid would have {cells:.3e} cells (the region over the largest diameter, {:.3e} m): above the limit of {MAX_PACKING_CELLS:.0e}; check the region and the size distribution",
                    2.0 * rmax
                ))
            } else {
                None
            };
            if let Some(why) = why {
                p.at(1, 1, &format!("packing[{k}]"), why);
                feasible[k] = false;
            } else {
                total += pk.count as f64;
            }
        }
        let limit = memory_limit_bytes();
        if total * BYTES_PER_PARTICLE > limit {
            p.at(
                1,
                1,
                "packing",
                format!(
                    "{total:.3e} particles need about {:.1} GB (≈ {BYTES_PER_PARTICLE:.0} bytes each with neighbour lists and histories): above this machine's {:.1} GB",
                    total * BYTES_PER_PARTICLE / 1e9,
                    limit / 1e9
                ),
            );
            feasible.iter_mut().for_each(|f| *f = false);
        }
        for (pk, _) in self.packings.iter().zip(&feasible).filter(|(_, f)| **f) {
            let mut rng = dem::rng::Rng::new(pk.seed);
            let pos = dem::packing::random_insertion(
                &pk.region,
                &pk.size,
                pk.count,
                D::D,
                &mut rng,
                100_000,
            );
            if pos.len() < pk.count {
                p.at(
                    1,
                    1,
                    "packing",
                    format!(
                        "could only place {} of {} particles in the region",
                        pos.len(),
                        pk.count
                    ),
                );
            }
            let base = next_id.max(pk.first_id);
            for (k, (x, r)) in pos.iter().enumerate() {
                w.add_particle(ParticleInit {
                    id: base + k as u64,
                    position: D::vec_from3(*x),
                    velocity: D::V::zero(),
                    omega: D::A::zero(),
                    radius: *r,
                    species: self.material(&pk.material) as u32,
                    tag: pk.tag,
                });
            }
            next_id = base + pos.len() as u64;
        }
        if let DtSpec::FractionOfCritical(f) = self.dt {
            let dt = f * w.critical_dt();
            w.set_dt(dt);
        }
        if let Err(e) = w.check_time_step() {
            p.at(self.dt_pos.0, self.dt_pos.1, "dt", e.to_string());
        }
        for (a, b, d) in w.overlapping_pairs() {
            let line_of = |id: u64| {
                self.particles
                    .iter()
                    .find(|x| x.id == id)
                    .map(|x| (x.line, x.col))
            };
            let (line, col) = line_of(b).or(line_of(a)).unwrap_or((1, 1));
            let la = line_of(a)
                .map(|l| format!(" (line {})", l.0))
                .unwrap_or_default();
            p.at(
                line,
                col,
                "particles",
                format!("particles {a}{la} and {b} overlap by {d:.3e} m"),
            );
        }
        let wall_overlaps = w.wall_overlaps();
        for (id, wall, d) in wall_overlaps.iter().take(10) {
            let at = self
                .particles
                .iter()
                .find(|x| x.id == *id)
                .map(|x| (x.line, x.col))
                .or(self.walls.get(*wall).map(|ws| (ws.line, 1)))
                .unwrap_or((1, 1));
            p.at(
                at.0,
                at.1,
                "particles",
                format!(
                    "particle {id} starts outside or across walls[{wall}] (overlap {d:.3e} m, more than max_overlap_fraction × radius): move it inside, or the wall"
                ),
            );
        }
        if wall_overlaps.len() > 10 {
            p.at(
                1,
                1,
                "particles",
                format!(
                    "… and {} more particles outside or across a wall",
                    wall_overlaps.len() - 10
                ),
            );
        }
        // a run must take at least one step, and not an absurd number
        let dt = w.dt();
        let steps = self.duration / dt;
        // (no dt without particles: that is reported on its own)
        let dt_known = dt.is_finite() && dt > 0.0 && !w.is_empty();
        if dt_known && steps < 1.0 {
            p.at(
                self.dt_pos.0,
                self.dt_pos.1,
                "duration",
                format!(
                    "duration {:.4e} s is shorter than one time step ({dt:.4e} s): the run would simulate nothing",
                    self.duration
                ),
            );
        }
        let particle_steps = steps * w.len().max(1) as f64;
        if dt_known && particle_steps > MAX_PARTICLE_STEPS {
            p.at(
                self.dt_pos.0,
                self.dt_pos.1,
                "duration",
                format!(
                    "{:.3e} s at dt = {dt:.3e} s is {steps:.3e} steps, {particle_steps:.3e} particle-steps for {} particles: above the limit of {MAX_PARTICLE_STEPS:.0e} (weeks on one machine); check duration and dt",
                    self.duration,
                    w.len()
                ),
            );
        }
        if let Some(every) = self.output.frames_every {
            let bytes =
                (self.duration / every).max(1.0) * w.len() as f64 * FRAME_BYTES_PER_PARTICLE;
            if bytes > MAX_OUTPUT_BYTES {
                p.at(
                    1,
                    1,
                    "output.frames_every",
                    format!(
                        "a frame every {every:.3e} s over {:.3e} s of {} particles is about {:.1} GB of frames: above the limit of {:.0} GB",
                        self.duration,
                        w.len(),
                        bytes / 1e9,
                        MAX_OUTPUT_BYTES / 1e9
                    ),
                );
            }
        }
        p.into_result().map_err(ScenarioError::Invalid)?;
        Ok(w)
    }
}
