//! The kiln's simulate stage: fill, settle and colour the bed, rotate the drum, write frames, per-frame regime indicators and the recorded setup.
use super::KilnParams;
use crate::phases::{
    PhaseCheckpoints, Resume, decode_marks, dem_error, encode_marks, run_recorded, run_resumable,
    unusable,
};
use contract::kiln::{frame_stats, setup as setup_table};
use dem::checkpoint::{CheckpointError, Checkpointer, Decoder, Encoder};
use dem::contact::{Material, PairParams, PairTable, TangentialDamping};
use dem::packing::{Region, Settle, SizeDistribution, jittered_lattice, settle_resumable};
use dem::{
    Cylinder, Dim, Dim2, Dim3, ParticleInit, Plane, SurfaceMotion, Vector, World, WorldConfig,
};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{ParticleRow, SimWriter};

pub struct Simulate;

/// Drum and particle setup derived from the parameters: every derived
/// quantity is computed here once and recorded in `setup.parquet`.
pub(crate) struct Setup {
    pub p: KilnParams,
    pub g: f64,
    /// Mass of a particle of the mean radius (a sphere, in 2D too).
    pub m_mean: f64,
    pub dim: usize,
    pub r_mean: f64,
    pub big_r: f64,
    pub length: f64,
    pub n_particles: usize,
    pub omega: f64,
    pub kn: f64,
}

pub(crate) fn setup(params: &pipeline::Params) -> Result<Setup, StageError> {
    let p = KilnParams::read(params)?;
    let dim = p.dim as usize;
    let r_mean = p.r_mean;
    let big_r = p.R_over_r * r_mean;
    let length = p.L_over_R * big_r;
    let j = p.J;
    let n_particles = if dim == 3 {
        // N_p = J (5/9) V_kiln / V_p (the paper's 53,333 J at R/r̄ = 40, L/R = 2)
        (j * 5.0 / 9.0 * std::f64::consts::PI * big_r * big_r * length
            / (4.0 / 3.0 * std::f64::consts::PI * r_mean.powi(3)))
        .round() as usize
    } else {
        // N_p = J φ₂D (R/r̄)², φ₂D = 0.78 (spec A.4)
        (j * p.phi_2d * (big_r / r_mean).powi(2)).round() as usize
    };
    let g = p.g;
    let omega = (p.Fr * g / big_r).sqrt();
    let m_mean = p.density * 4.0 / 3.0 * std::f64::consts::PI * r_mean.powi(3);
    let kn = p.kappa * m_mean * g / r_mean;
    Ok(Setup {
        p,
        g,
        m_mean,
        dim,
        r_mean,
        big_r,
        length,
        n_particles,
        omega,
        kn,
    })
}

fn build<D: Dim>(s: &Setup, seed: u64) -> Result<World<D>, StageError> {
    let p = &s.p;
    let e = p.restitution;
    let ratio = p.kt_over_kn;
    let mut t = PairTable::new(3);
    // species 0 particles, 1 mantle, 2 end walls
    t.set(
        0,
        0,
        PairParams::linear(
            s.kn,
            ratio * s.kn,
            e,
            p.mu_particles,
            TangentialDamping::FromKt,
        ),
    );
    t.set(
        0,
        1,
        PairParams::linear(
            s.kn,
            ratio * s.kn,
            e,
            p.mu_mantle,
            TangentialDamping::FromKt,
        ),
    );
    t.set(
        0,
        2,
        PairParams::linear(
            s.kn,
            ratio * s.kn,
            e,
            p.mu_end_walls,
            TangentialDamping::FromKt,
        ),
    );
    let mat = Material {
        density: p.density,
        youngs_modulus: 1.0,
        poisson_ratio: 0.0,
    };
    // gravity along −z in 3D; the 2D world is the transverse plane, whose
    // (x, y) are the drum's (y, z), so gravity is along −y there
    let down = if D::D == 3 {
        [0.0, 0.0, -s.g]
    } else {
        [0.0, -s.g, 0.0]
    };
    let cfg = WorldConfig::<D> {
        dt: 1.0,
        gravity: D::vec_from3(down),
        ..Default::default()
    };
    let mut w = World::new(cfg, t, vec![mat, mat, mat]);
    let axis = D::vec_from3([1.0, 0.0, 0.0]);
    w.add_wall(Box::new(Cylinder::<D>::new(D::V::zero(), axis, s.big_r)), 1);
    if D::D == 3 {
        w.add_wall(
            Box::new(Plane::<D>::new(
                D::vec_from3([-s.length / 2.0, 0.0, 0.0]),
                axis,
            )),
            2,
        );
        w.add_wall(
            Box::new(Plane::<D>::new(
                D::vec_from3([s.length / 2.0, 0.0, 0.0]),
                axis * -1.0,
            )),
            2,
        );
    }
    let dist = SizeDistribution::kiln(s.r_mean, p.std_over_mean, p.max_over_min);
    let rmax = dist.r_max();
    let region = if D::D == 3 {
        Region::Cylinder {
            center: [0.0; 3],
            axis: 0,
            radius: s.big_r,
            lo: -s.length / 2.0,
            hi: s.length / 2.0,
            max_height: f64::INFINITY,
        }
    } else {
        Region::Cylinder {
            center: [0.0; 3],
            axis: 0,
            radius: s.big_r,
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
            max_height: f64::INFINITY,
        }
    };
    let mut rng = dem::rng::Rng::new(seed);
    // spec A.3: lattice spacing 2.2 r_max; small drums (smoke/quick) need a
    // tighter lattice, so the spacing steps down (jitter ≤ the free gap) until it fits
    let mut sites = vec![];
    for factor in [p.fill_spacing, 2.1, 2.05, 2.02] {
        let spacing = factor * rmax;
        let jitter = (0.05 * rmax).min(0.45 * (spacing - 2.0 * rmax));
        sites = jittered_lattice(
            &region,
            &dist,
            s.n_particles,
            D::D,
            spacing,
            jitter,
            &mut rng,
        );
        if sites.len() >= s.n_particles {
            break;
        }
    }
    if sites.len() < s.n_particles {
        return Err(StageError::Failed(format!(
            "the fill lattice holds only {} of {} particles (J too high for this drum)",
            sites.len(),
            s.n_particles
        )));
    }
    for (k, (x, r)) in sites.into_iter().enumerate() {
        let v = D::vec_from3([rng.normal(), rng.normal(), rng.normal()])
            * (0.01 * (s.g * s.r_mean).sqrt());
        w.add_particle(ParticleInit {
            id: k as u64,
            position: D::vec_from3(x),
            velocity: v,
            omega: D::A::zero(),
            radius: r,
            species: 0,
            tag: 0,
        });
    }
    let dt = w.critical_dt() / p.dt_factor;
    w.set_dt(dt);
    w.check_time_step()
        .map_err(|e| StageError::Failed(e.to_string()))?;
    Ok(w)
}

const CK_MAGIC: &str = "repro-kiln-simulate";

fn run_dim<D: Dim>(ctx: &StageContext, s: &Setup) -> Result<(), StageError> {
    run_resumable(ctx, CK_MAGIC, |r| run_from::<D>(ctx, s, r))
}

fn run_from<D: Dim>(ctx: &StageContext, s: &Setup, resume: Resume) -> Result<(), StageError> {
    let p = &s.p;
    let mut w = build::<D>(s, ctx.seed)?;
    let mut rotate_from = None;
    match &resume {
        Resume::Fresh => {}
        Resume::Settle { world, step, .. } | Resume::Run { world, step, .. } => {
            w.restore_state(world).map_err(|e| unusable(&e))?;
            ctx.checkpoint.unwrap().notice(&format!(
                "resumed at t = {:.6} s (step {step} of its phase)",
                w.time()
            ));
        }
    }
    if let Resume::Run { step, recorder, .. } = resume {
        if !ctx.out_dir.join(setup_table::TABLE.file).is_file() {
            return Err(unusable(&"its setup table is missing"));
        }
        rotate_from = Some((step, recorder));
    } else {
        let (t0, settle_from) = match resume {
            Resume::Settle { times, step, .. } => match times.as_slice() {
                &[t0] => (t0, Some(step)),
                _ => return Err(unusable(&"its settling times")),
            },
            _ => (w.time(), None),
        };
        let gr = s.g * s.r_mean;
        let crit = Settle {
            ke_per_particle: p.settle_ke * s.m_mean * gr,
            max_speed: p.settle_speed * gr.sqrt(),
            check_every: 200,
            max_time: p.settle_max_time,
        };
        let mut cks = ctx.checkpoint.map(|ck| PhaseCheckpoints {
            ck,
            magic: CK_MAGIC,
            settle: Some(vec![t0]),
        });
        let (settle_time, settled) = settle_resumable(
            &mut w,
            &crit,
            t0,
            cks.as_mut().map(|c| c as &mut dyn Checkpointer<D>),
            settle_from,
        )
        .map_err(dem_error)?;
        if !settled {
            let n = w.len().max(1) as f64;
            return Err(StageError::Failed(format!(
                "the bed did not settle within settle_max_time = {} s: E_kin/(N m̄ g r̄) = {:.3e} (criterion settle_ke < {:e}), max|v|/√(g r̄) = {:.3e} (criterion settle_speed < {:e}); raise settle_max_time or check the fill",
                p.settle_max_time,
                w.kinetic_energy() / n / (s.m_mean * gr),
                p.settle_ke,
                w.max_speed() / gr.sqrt(),
                p.settle_speed
            )));
        }
        let (grid_cells, m_random) = choose_grid(&w, s, ctx.seed);
        let dim = D::D;
        w.retag(|_, x| {
            let red = dim == 3 && x[0] >= 0.0;
            let black = if dim == 3 { x[1] >= 0.0 } else { x[0] >= 0.0 };
            (red as u32) | ((black as u32) << 1)
        });
        let wv = D::angular_about(
            if D::D == 3 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            },
            s.omega,
        );
        let motion = SurfaceMotion::<D> {
            center: D::V::zero(),
            omega: wv,
            velocity: D::V::zero(),
        };
        for k in 0..w.walls().len() {
            w.wall_mut(k).set_motion(motion);
        }
        let steps_per_frame = steps_per_frame(s, &w);
        let mut st = store::TableWriter::create(
            &ctx.out_dir.join(setup_table::TABLE.file),
            setup_table::TABLE.schema(),
            &[],
        )?;
        st.push(&[
            store::Cell::F64(s.g),
            store::Cell::F64(s.omega),
            store::Cell::F64(s.big_r),
            store::Cell::F64(s.length),
            store::Cell::U64(w.len() as u64),
            store::Cell::F64(s.r_mean),
            store::Cell::F64(s.m_mean),
            store::Cell::F64(s.kn),
            store::Cell::F64(w.dt()),
            store::Cell::U64(steps_per_frame),
            store::Cell::U64(grid_cells as u64),
            store::Cell::F64(m_random),
            store::Cell::F64(settle_time),
        ])?;
        st.finish()?;
    }
    rotate(ctx, s, w, rotate_from)
}

/// Steps between frames: `frames_per_rev` frames per drum revolution.
fn steps_per_frame<D: Dim>(s: &Setup, w: &World<D>) -> u64 {
    let per_rev = (s.p.frames_per_rev as usize).max(1);
    let period = 2.0 * std::f64::consts::PI / s.omega;
    ((period / per_rev as f64) / w.dt()).round().max(1.0) as u64
}

/// The rotation with its recorder, from its start or from a checkpoint
/// taken after run step `from.0` (with the recorder's state `from.1`).
fn rotate<D: Dim>(
    ctx: &StageContext,
    s: &Setup,
    mut w: World<D>,
    from: Option<(u64, Vec<u8>)>,
) -> Result<(), StageError> {
    let p = &s.p;
    let dim = D::D;
    let revs = p.revolutions;
    let per_rev = (p.frames_per_rev as usize).max(1);
    let steps_per_frame = steps_per_frame(s, &w);
    let frames = (revs * per_rev as f64).round() as u64;
    let meta = vec![
        ("repro.task".to_string(), ctx.task_id.to_string()),
        ("kiln.omega".to_string(), format!("{:?}", s.omega)),
        ("kiln.R".to_string(), format!("{:?}", s.big_r)),
        ("kiln.L".to_string(), format!("{:?}", s.length)),
        ("kiln.steps_per_frame".into(), steps_per_frame.to_string()),
        ("kiln.dt".into(), format!("{:?}", w.dt())),
    ];
    let stats_file = ctx.out_dir.join(frame_stats::TABLE.file);
    let parts = ctx.checkpoint.map(|c| c.dir().to_path_buf());
    let (mut out, mut stats, flight, resume_after) = match &from {
        None => (
            SimWriter::create(ctx.out_dir, false, &meta)?,
            store::TableWriter::create(&stats_file, frame_stats::TABLE.schema(), &[])?,
            FlightDetector::new(w.len(), w.time()),
            None,
        ),
        Some((step, rec)) => {
            let dir = parts.as_deref().expect("a checkpoint has a directory");
            let st = RecorderState::decode(rec).map_err(|e| unusable(&e))?;
            if st.flight.last_contact.len() != w.len() {
                return Err(unusable(&"its recorder does not fit the particles"));
            }
            (
                SimWriter::resume(ctx.out_dir, &meta, dir, (st.frames, None))
                    .map_err(|e| unusable(&e))?,
                store::TableWriter::resume(
                    &stats_file,
                    frame_stats::TABLE.schema(),
                    &[],
                    dir,
                    st.stats,
                )
                .map_err(|e| unusable(&e))?,
                st.flight,
                Some(*step),
            )
        }
    };
    let write = |w: &World<D>, out: &mut SimWriter, f: u64| -> Result<(), StageError> {
        out.frame(
            f as f64 / per_rev as f64,
            w.particles().into_iter().map(|q| {
                let (pos, vel, om) = if dim == 2 {
                    (
                        [0.0, q.position[0], q.position[1]],
                        [0.0, q.velocity[0], q.velocity[1]],
                        [q.omega[2], 0.0, 0.0],
                    )
                } else {
                    (q.position, q.velocity, q.omega)
                };
                ParticleRow {
                    id: q.id,
                    position: pos,
                    velocity: vel,
                    omega: om,
                    radius: q.radius,
                    species: q.species,
                    tag: q.tag,
                    angle: q.angle,
                    length: q.shape.length(),
                }
            }),
        )?;
        Ok(())
    };
    w.set_record_contacts(false);
    let t_flight = (4.0 * s.r_mean / s.g).sqrt();
    let t_cataract = (2.0 * p.cataract_fall_over_R * s.big_r / s.g).sqrt();
    let sample = ((t_flight / 20.0) / w.dt()).round().max(1.0) as u64;
    let mut recorder = KilnRecorder {
        flight,
        sample,
        steps_per_frame,
        frames,
        per_rev,
        t_flight,
        t_cataract,
        write: &write,
        out: &mut out,
        stats: &mut stats,
        parts: parts.as_deref(),
        progress: ctx.progress,
        error: None,
    };
    let ran = run_recorded(
        ctx,
        CK_MAGIC,
        &mut w,
        &mut recorder,
        resume_after,
        frames * steps_per_frame,
    );
    if let Some(e) = recorder.error.take() {
        return Err(e);
    }
    ran.map_err(dem_error)?;
    out.finish()?;
    stats.finish()?;
    return Ok(());

    struct KilnRecorder<'a, W> {
        flight: FlightDetector,
        sample: u64,
        steps_per_frame: u64,
        frames: u64,
        per_rev: usize,
        t_flight: f64,
        t_cataract: f64,
        write: &'a W,
        out: &'a mut SimWriter,
        stats: &'a mut store::TableWriter,
        /// Where the writers close their parts at a checkpoint.
        parts: Option<&'a std::path::Path>,
        progress: &'a (dyn Fn(f64) + Sync),
        error: Option<StageError>,
    }

    impl<D: Dim, W> dem::driver::Observer<D> for KilnRecorder<'_, W>
    where
        W: Fn(&World<D>, &mut SimWriter, u64) -> Result<(), StageError>,
    {
        fn schedule(&self) -> dem::driver::Schedule {
            dem::driver::Schedule::every(self.sample).restarting_every(self.steps_per_frame)
        }
        fn observe(
            &mut self,
            at: &mut dem::driver::Sample<'_, D>,
        ) -> Result<(), dem::sink::SinkError> {
            let touched = at.take_touched();
            let w = at.world();
            self.flight.record(w.time(), &touched);
            if at.step() % self.steps_per_frame != 0 {
                return Ok(());
            }
            let f = at.step() / self.steps_per_frame;
            let written = (self.write)(w, self.out, f).and_then(|()| {
                self.stats.push(&[
                    store::Cell::F64(f as f64 / self.per_rev as f64),
                    store::Cell::F64(self.flight.flying(w.time(), self.t_flight)),
                    store::Cell::F64(self.flight.flying(w.time(), self.t_cataract)),
                ])?;
                Ok(())
            });
            if let Err(e) = written {
                let msg = e.to_string();
                self.error = Some(e);
                return Err(msg.into());
            }
            if f > 0 {
                (self.progress)(f as f64 / self.frames as f64);
            }
            Ok(())
        }
        fn checkpoint(&mut self) -> Result<Vec<u8>, dem::sink::SinkError> {
            let dir = self.parts.ok_or("no checkpoint directory")?;
            let (frames, _) = self.out.checkpoint(dir)?;
            let stats = self.stats.checkpoint(dir)?;
            Ok(RecorderState {
                flight: self.flight.clone(),
                frames,
                stats,
            }
            .encode())
        }
    }
}

/// The kiln recorder's state at a checkpoint: the flight detector and where
/// its two tables stand.
struct RecorderState {
    flight: FlightDetector,
    frames: store::TableMark,
    stats: store::TableMark,
}

impl RecorderState {
    fn encode(&self) -> Vec<u8> {
        let mut e = Encoder::new();
        e.f64s(&self.flight.last_contact);
        encode_marks(&mut e, &[self.frames, self.stats]);
        e.bytes
    }
    fn decode(b: &[u8]) -> Result<Self, CheckpointError> {
        let mut d = Decoder::new(b);
        let last_contact = d.f64s("the flight detector")?;
        let marks = decode_marks(&mut d, 2)?;
        let (frames, stats) = (marks[0], marks[1]);
        d.finish("the recorder")?;
        Ok(RecorderState {
            flight: FlightDetector { last_contact },
            frames,
            stats,
        })
    }
}

const GRID_COLOURINGS: usize = 4;

/// The transverse position (drum cross-section) of every particle: (y, z) in
/// 3D, the plane's (x, y) in 2D.
pub(crate) fn transverse<D: Dim>(w: &World<D>) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let ps = w.particles();
    let (a, b) = if D::D == 3 { (1, 2) } else { (0, 1) };
    (
        ps.iter().map(|q| q.position[a]).collect(),
        ps.iter().map(|q| q.position[b]).collect(),
        ps.iter().map(|q| q.radius).collect(),
    )
}

/// The transverse grid for M(n) (spec A.7, CHOICE): the finest n × n grid
/// over [−R, R]², from cells of `cell_over_r`·r̄ down to 2 per side, on which
/// random colourings (each particle black with probability ½, seeded) of the
/// settled bed give M ≥ `grid_m_random_min`; chosen before colouring, from
/// positions only. Returns (cells per side, that M_random).
fn choose_grid<D: Dim>(w: &World<D>, s: &Setup, seed: u64) -> (usize, f64) {
    use analysis::mixing::{Grid1, Grid2, Shape, cell_count, entropy_mixing_index};
    let (a, b, r) = transverse(w);
    let shape = if D::D == 3 {
        Shape::Sphere
    } else {
        Shape::Disk
    };
    let mut rng = dem::rng::Rng::new(seed ^ 0x6772_6964_5f6d_6978);
    let colourings: Vec<Vec<bool>> = (0..GRID_COLOURINGS)
        .map(|_| (0..a.len()).map(|_| rng.uniform() < 0.5).collect())
        .collect();
    let finest = cell_count(2.0 * s.big_r, s.p.cell_over_r * s.r_mean);
    let mut last = (2, 0.0);
    for n in (2..=finest.max(2)).rev() {
        let g1 = Grid1 {
            x0: -s.big_r,
            dx: 2.0 * s.big_r / n as f64,
            n,
        };
        let grid = Grid2 { a: g1, b: g1 };
        let m = colourings
            .iter()
            .map(|c| entropy_mixing_index(&a, &b, &r, c, &grid, shape))
            .sum::<f64>()
            / GRID_COLOURINGS as f64;
        last = (n, m);
        if m >= s.p.grid_m_random_min {
            break;
        }
    }
    last
}

/// The flight detector (spec A.5): per particle (id order), the last sample
/// time at which it had touched anything since the previous sample — from the
/// force pass's touched flags, so a contact that begins and ends between two
/// samples is never missed.
#[derive(Clone, Debug)]
pub(crate) struct FlightDetector {
    last_contact: Vec<f64>,
}

impl FlightDetector {
    pub(crate) fn new(particles: usize, t0: f64) -> Self {
        FlightDetector {
            last_contact: vec![t0; particles],
        }
    }
    /// A sample at `time` with the flags since the previous sample.
    pub(crate) fn record(&mut self, time: f64, touched: &[bool]) {
        for (t, &hit) in self.last_contact.iter_mut().zip(touched) {
            if hit {
                *t = time;
            }
        }
    }
    /// Fraction of particles without a contact for at least `t_min` at `time`.
    pub(crate) fn flying(&self, time: f64, t_min: f64) -> f64 {
        let last = &self.last_contact;
        last.iter().filter(|&&t| time - t >= t_min).count() as f64 / last.len().max(1) as f64
    }
}

impl Stage for Simulate {
    fn kind(&self) -> &'static str {
        "rotary_kiln.simulate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["kiln/simulate.rs", "phases.rs"],
            &[crate::crate_code!(dem), crate::crate_code!(store)],
            &[&frame_stats::TABLE, &setup_table::TABLE],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &[]
    }
    fn particle_steps(&self, params: &pipeline::Params) -> Option<f64> {
        // N_p × (longest settling + rotation) / Δt, with Δt from the smallest
        // radius of the distribution (an upper bound on the steps)
        let s = setup(params).ok()?;
        let p = &s.p;
        let r_min = match SizeDistribution::kiln(s.r_mean, p.std_over_mean, p.max_over_min) {
            SizeDistribution::TruncatedLognormal { r_min, .. } => r_min,
            _ => s.r_mean,
        };
        let m_min = p.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
        let dt = 2.0 * (m_min / 2.0 / s.kn).sqrt() / p.dt_factor;
        let period = 2.0 * std::f64::consts::PI / s.omega;
        Some(s.n_particles as f64 * (p.settle_max_time + p.revolutions * period) / dt)
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let s = setup(ctx.params)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(ctx.threads.max(1))
            .build()
            .map_err(|e| StageError::Failed(e.to_string()))?;
        pool.install(|| match s.dim {
            2 => run_dim::<Dim2>(ctx, &s),
            3 => run_dim::<Dim3>(ctx, &s),
            d => Err(StageError::Failed(format!("dim must be 2 or 3, got {d}"))),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::FlightDetector;
    use dem::contact::{Material, PairParams, PairTable, TangentialDamping};
    use dem::driver::{Driver, Observer, Sample, Schedule};
    use dem::{Dim, Dim3, ParticleInit, Plane, World, WorldConfig};
    use nalgebra::Vector3;

    /// Samples every `every` steps: the touched-flag detector (the kiln's)
    /// and, for comparison, one fed with the contacts present at the sample.
    struct Both {
        every: u64,
        touched: FlightDetector,
        at_sample: FlightDetector,
        t_min: f64,
        flying_touched: Vec<f64>,
        flying_at_sample: Vec<f64>,
    }

    impl Observer<Dim3> for Both {
        fn schedule(&self) -> Schedule {
            Schedule::every(self.every)
        }
        fn observe(&mut self, at: &mut Sample<'_, Dim3>) -> Result<(), dem::sink::SinkError> {
            let flags = at.take_touched();
            let w = at.world();
            let now: Vec<bool> = w.contact_counts().iter().map(|&c| c > 0).collect();
            self.touched.record(w.time(), &flags);
            self.at_sample.record(w.time(), &now);
            self.flying_touched
                .push(self.touched.flying(w.time(), self.t_min));
            self.flying_at_sample
                .push(self.at_sample.flying(w.time(), self.t_min));
            Ok(())
        }
    }

    #[test]
    fn an_unsettled_bed_fails_with_the_criterion_and_the_value_reached() {
        use pipeline::{Param, Stage, StageContext};
        let mut p = super::KilnParams::defaults();
        for (k, v) in [
            ("R_over_r", Param::Float(8.0)),
            ("kappa", Param::Float(5e3)),
            ("dt_factor", Param::Float(5.0)),
            ("settle_max_time", Param::Float(0.01)),
        ] {
            p.insert(k.into(), v);
        }
        let dir = std::env::temp_dir().join(format!("repro-unsettled-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let ctx = StageContext {
            task_id: "kiln/test/simulate",
            params: &p,
            seed: 1,
            inputs: &[],
            out_dir: &dir,
            threads: 1,
            progress: &|_| {},
            checkpoint: None,
        };
        let e = super::Simulate.run(&ctx).unwrap_err().to_string();
        assert!(
            e.contains("did not settle within settle_max_time = 0.01 s")
                && e.contains("settle_ke <"),
            "{e}"
        );
        // nothing was coloured or written as frames
        assert!(!dir.join(store::frames::FRAMES_FILE).exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_bouncing_sphere_is_never_airborne_between_short_flights() {
        // e = 0.9 on a plane: contacts of ≈ 20 steps, flights of 200–600
        // steps, samples every 100 steps; the flight criterion (1,000 steps)
        // is longer than every flight, so the sphere must never count as
        // airborne
        let r = 0.01;
        let mat = Material {
            density: 1000.0,
            youngs_modulus: 1e8,
            poisson_ratio: 0.3,
        };
        let m = 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        let kn = 1e3;
        let dt = std::f64::consts::PI / (kn / m).sqrt() / 20.0;
        let mut t = PairTable::new(2);
        let pp = PairParams::linear(kn, 0.3 * kn, 0.9, 0.5, TangentialDamping::FromKt);
        t.set(0, 0, pp);
        t.set(0, 1, pp);
        let cfg = WorldConfig::<Dim3> {
            dt,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            ..Default::default()
        };
        let mut w = World::new(cfg, t, vec![mat, mat]);
        w.add_wall(
            Box::new(Plane::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 1.0))),
            1,
        );
        w.add_particle(ParticleInit {
            id: 0,
            position: Dim3::vec_from3([0.0, 0.0, r + 0.05]),
            velocity: Vector3::zeros(),
            omega: Vector3::zeros(),
            radius: r,
            species: 0,
            tag: 0,
        });
        let mut both = Both {
            every: 100,
            touched: FlightDetector::new(1, 0.0),
            at_sample: FlightDetector::new(1, 0.0),
            t_min: 1000.0 * dt,
            flying_touched: vec![],
            flying_at_sample: vec![],
        };
        Driver::new()
            .observe(&mut both)
            .run(&mut w, Some(4000))
            .unwrap();
        // from the first landing (≈ step 1,000) on, never airborne
        assert!(
            both.flying_touched[12..].iter().all(|&f| f == 0.0),
            "{:?}",
            both.flying_touched
        );
        // sampling only the contacts present at the sample steps (the old
        // detector) misses the short contacts and calls the sphere airborne
        assert!(
            both.flying_at_sample[12..].iter().any(|&f| f > 0.0),
            "the comparison detector should miss contacts: {:?}",
            both.flying_at_sample
        );
    }
}
