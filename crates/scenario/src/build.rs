//! From a checked [`Scenario`] to a [`dem::World`].

use crate::ScenarioError;
use crate::spec::{DtSpec, Scenario, WallKind};
use dem::contact::{Material, PairParams, PairTable};
use dem::driver::{RunPlan, RunStats};
use dem::sink::Sink;
use dem::{
    ContactOptions, Cylinder, Dim, Dim2, Dim3, LawKind, ParticleInit, Plane, SurfaceMotion, Vector,
    World, WorldConfig,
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
                    WallKind::Plane { point, .. } | WallKind::Cylinder { point, .. } => point,
                }),
                omega: D::angular_about(ws.rotation_axis, ws.angular_velocity),
                velocity: D::vec_from3(ws.velocity),
            };
            let mut wall: Box<dyn dem::Wall<D>> = match ws.kind {
                WallKind::Plane { point, normal } => {
                    Box::new(Plane::<D>::new(D::vec_from3(point), D::vec_from3(normal)))
                }
                WallKind::Cylinder {
                    point,
                    axis,
                    radius,
                } => Box::new(Cylinder::<D>::new(
                    D::vec_from3(point),
                    D::vec_from3(axis),
                    radius,
                )),
            };
            wall.set_motion(motion);
            w.add_wall(wall, (nm + k) as u32);
        }
        for ps in &self.particles {
            w.add_particle(ParticleInit {
                id: ps.id,
                position: D::vec_from3(ps.position),
                velocity: D::vec_from3(ps.velocity),
                omega: D::A::from_fn(|k| if D::D == 2 { ps.omega[2] } else { ps.omega[k] }),
                radius: ps.radius,
                species: self.material(&ps.material) as u32,
                tag: ps.tag,
            });
        }
        let mut next_id = self.particles.iter().map(|x| x.id + 1).max().unwrap_or(0);
        for pk in &self.packings {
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
        p.into_result().map_err(ScenarioError::Invalid)?;
        Ok(w)
    }
}
