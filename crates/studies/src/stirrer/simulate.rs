//! The stirrer's simulate stage (spec §3 B.1–B.3): a vertical vessel with a
//! helicoid screw (a triangle mesh, `dem::mesh`), filled by a rain of
//! Hertz–Mindlin spheres in batches with the screw at rest, settled to the
//! kinetic-energy criterion, then the screw started as a step; frames every
//! `frame_interval`, per-frame kinetic energy and overlaps, the settled bed's
//! overlaps by height, the recorded setup and the screw as STL.

use super::StirrerParams;
use super::geometry::Geometry;
use crate::phases::{
    PhaseCheckpoints, Resume, decode_marks, dem_error, encode_marks, run_recorded, run_resumable,
    unusable,
};
use contract::stirrer::{SCREW, frame_stats, overlap_profile, setup as setup_table};
use dem::checkpoint::{Checkpointer, Decoder, Encoder};
use dem::contact::{ContactOptions, LawKind, Material, PairParams, PairTable};
use dem::mesh::{MeshWall, TriangleMesh};
use dem::packing::{Settle, settle_resumable};
use dem::{Cylinder, Dim, Dim3, ParticleInit, Plane, SurfaceMotion, World, WorldConfig};
use pipeline::{Scope, Stage, StageContext, StageError};
use std::sync::Arc;
use store::{Cell, ParticleRow, SimWriter, TableWriter};

pub struct Simulate;

/// Walls in the order they are added: the vessel's mantle, bottom, lid
/// (when there is one), then the screw's flight and shaft.
const FLIGHT_WALLS_FROM_END: usize = 2;

fn v3(x: [f64; 3]) -> <Dim3 as Dim>::V {
    Dim3::vec_from3(x)
}

fn failed(e: impl std::fmt::Display) -> StageError {
    StageError::Failed(e.to_string())
}

/// The world with its walls and no particles (the start of a fill, and what
/// a checkpoint is restored into).
fn empty_world(g: &Geometry, flight: &Arc<TriangleMesh>, shaft: &Arc<TriangleMesh>) -> World<Dim3> {
    let p = &g.p;
    let mat = Material {
        density: p.density,
        youngs_modulus: p.youngs_modulus,
        poisson_ratio: p.poisson_ratio,
    };
    // species 0 particles, 1 every wall (the seed's walls are "a particle of
    // infinite mass and radius with the same material")
    let mut t = PairTable::new(2);
    let pair = PairParams::hertz(&mat, &mat, p.restitution, p.friction);
    t.set(0, 0, pair);
    t.set(0, 1, pair);
    let cfg = WorldConfig::<Dim3> {
        dt: p.dt,
        gravity: v3([0.0, -p.g, 0.0]),
        contact: ContactOptions {
            law: LawKind::HertzMindlin,
            limit_force: false,
            spring_rotation: Default::default(),
        },
        ..Default::default()
    };
    let mut w = World::new(cfg, t, vec![mat, mat]);
    let up = v3([0.0, 1.0, 0.0]);
    w.add_wall(
        Box::new(Cylinder::<Dim3>::new(v3([0.0; 3]), up, g.vessel_radius)),
        1,
    );
    w.add_wall(Box::new(Plane::<Dim3>::new(v3([0.0; 3]), up)), 1);
    if p.lid {
        w.add_wall(
            Box::new(Plane::<Dim3>::new(
                v3([0.0, p.vessel_height, 0.0]),
                v3([0.0, -1.0, 0.0]),
            )),
            1,
        );
    }
    w.add_wall(Box::new(MeshWall::new(flight.clone())), 1);
    w.add_wall(Box::new(MeshWall::new(shaft.clone())), 1);
    w
}

/// One batch of the rain: up to `count` positions drawn uniformly in the
/// annulus between the shaft and the mantle (a radius's clearance from
/// each) in the release layer `(y_lo, y_hi)` of centre heights, touching
/// neither a particle already in the world nor the screw.
fn rain_batch(
    w: &World<Dim3>,
    g: &Geometry,
    count: usize,
    (y_lo, y_hi): (f64, f64),
    rng: &mut dem::rng::Rng,
) -> Vec<[f64; 3]> {
    let p = &g.p;
    let r = 0.5 * p.d;
    let (r_in, r_out) = g.fill_annulus();
    let screw: Vec<&dyn dem::Wall<Dim3>> = w.walls()[w.walls().len() - FLIGHT_WALLS_FROM_END..]
        .iter()
        .map(|b| b.as_ref())
        .collect();
    // a cell grid of side d over the fill region and one diameter around it
    // holds the particles already there (every one a new particle could
    // touch) and the ones drawn
    let lo = [-r_out - p.d, y_lo - p.d, -r_out - p.d];
    let n = [
        (2.0 * (r_out + p.d) / p.d).ceil() as usize + 1,
        ((y_hi - y_lo + 2.0 * p.d) / p.d).ceil() as usize + 1,
        (2.0 * (r_out + p.d) / p.d).ceil() as usize + 1,
    ];
    let cell = |x: &[f64; 3]| -> Option<[usize; 3]> {
        let mut c = [0; 3];
        for k in 0..3 {
            let f = ((x[k] - lo[k]) / p.d).floor();
            if f < 0.0 || f as usize >= n[k] {
                return None;
            }
            c[k] = f as usize;
        }
        Some(c)
    };
    let mut grid: Vec<Vec<[f64; 3]>> = vec![vec![]; n[0] * n[1] * n[2]];
    let index = |c: [usize; 3]| (c[1] * n[2] + c[2]) * n[0] + c[0];
    for q in w.particles() {
        if let Some(c) = cell(&q.position) {
            grid[index(c)].push(q.position);
        }
    }
    let mut out = vec![];
    let mut fails = 0;
    while out.len() < count && fails < 100_000 {
        let rho = (r_in * r_in + rng.uniform() * (r_out * r_out - r_in * r_in)).sqrt();
        let phi = std::f64::consts::TAU * rng.uniform();
        let y = y_lo + rng.uniform() * (y_hi - y_lo);
        let x = [rho * phi.cos(), y, rho * phi.sin()];
        let c = cell(&x).expect("inside the fill box");
        let mut free = true;
        'scan: for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(n[1] - 1) {
            for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(n[2] - 1) {
                for cx in c[0].saturating_sub(1)..=(c[0] + 1).min(n[0] - 1) {
                    for o in &grid[index([cx, cy, cz])] {
                        let d2: f64 = (0..3).map(|k| (x[k] - o[k]).powi(2)).sum();
                        if d2 < p.d * p.d {
                            free = false;
                            break 'scan;
                        }
                    }
                }
            }
        }
        let v = v3(x);
        if free && screw.iter().all(|s| s.probe(v, r).is_none()) {
            grid[index(c)].push(x);
            out.push(x);
            fails = 0;
        } else {
            fails += 1;
        }
    }
    out
}

const CK_MAGIC: &str = "repro-stirrer-simulate";

/// The contacts' overlaps δ/d: (mean, max).
fn overlaps(cs: &[dem::ContactState], d: f64) -> (f64, f64) {
    let (mut sum, mut max) = (0.0, 0.0f64);
    for c in cs {
        sum += c.overlap / d;
        max = max.max(c.overlap / d);
    }
    (
        if cs.is_empty() {
            0.0
        } else {
            sum / cs.len() as f64
        },
        max,
    )
}

fn run_from(ctx: &StageContext, g: &Geometry, resume: Resume) -> Result<(), StageError> {
    let flight = Arc::new(g.flight().map_err(failed)?);
    let shaft = Arc::new(g.shaft().map_err(failed)?);
    let mut w = empty_world(g, &flight, &shaft);
    w.check_time_step().map_err(failed)?;
    let rotate_from = match resume {
        Resume::Run {
            step,
            world,
            recorder,
        } => {
            w.restore_state(&world).map_err(|e| unusable(&e))?;
            if !ctx.out_dir.join(setup_table::TABLE.file).is_file() {
                return Err(unusable(&"its setup table is missing"));
            }
            ctx.checkpoint.unwrap().notice(&format!(
                "resumed the rotation at t = {:.6} s (step {step})",
                w.time()
            ));
            Some((step, recorder))
        }
        Resume::Fresh | Resume::Settle { .. } => {
            let (t0, fill_time, from) = match resume {
                Resume::Settle { times, step, world } => {
                    let &[t0, fill_time] = times.as_slice() else {
                        return Err(unusable(&"its settling times"));
                    };
                    w.restore_state(&world).map_err(|e| unusable(&e))?;
                    ctx.checkpoint.unwrap().notice(&format!(
                        "resumed the settling at t = {:.6} s (step {step})",
                        w.time()
                    ));
                    (t0, fill_time, Some(step))
                }
                _ => {
                    fill(&mut w, g, ctx.seed)?;
                    (w.time(), w.time(), None)
                }
            };
            (ctx.progress)(0.03);
            let settle_time = settle(ctx, g, &mut w, t0, fill_time, from)?;
            (ctx.progress)(0.08);
            let triangles = flight.triangles().len() + shaft.triangles().len();
            settled_bed(ctx, g, &mut w, (fill_time, settle_time), triangles)?;
            write_screw_stl(&ctx.out_dir.join(SCREW.file), &[&flight, &shaft])?;
            None
        }
    };
    rotate(ctx, g, w, rotate_from)
}

/// The rain: `fill_batch` particles every `fill_interval`, released
/// downwards at `fill_speed` from a layer `fill_gap` above the particles
/// already in, until `n_particles` are in; the screw at rest.
///
/// Decision: the spec's release height (Y ∈ [0.35, 0.53] m) puts the rain
/// above three turns of the flight, which covers the annulus from the shaft
/// to D_s/2: measured on the quick profile, half the particles were still
/// on the upper turns 0.6 s after the last batch, rolling down the spiral.
/// Released just above the bed, a batch falls a few diameters into the
/// turns that the bed fills.
fn fill(w: &mut World<Dim3>, g: &Geometry, seed: u64) -> Result<(), StageError> {
    let p = &g.p;
    let n = p.n_particles as usize;
    let mut rng = dem::rng::Rng::new(seed);
    let steps = ((p.fill_interval / p.dt).round() as u64).max(1);
    let mut placed = 0;
    while placed < n {
        let want = (p.fill_batch as usize).min(n - placed);
        let mut tops: Vec<f64> = w
            .particles()
            .iter()
            .map(|q| q.position[1] + q.radius)
            .collect();
        tops.sort_by(f64::total_cmp);
        let level = tops.get(tops.len() * 9 / 10).copied().unwrap_or(0.0);
        let layer = g.release_layer(level, want);
        let top = if p.lid {
            p.vessel_height
        } else {
            g.flight_top() + p.pitch
        };
        if layer.1 + 0.5 * p.d > top {
            return Err(StageError::Failed(format!(
                "the vessel is full: a batch of {want} above the bed's level Y = {level:.4} m needs a release layer up to Y = {:.4} m, above the lid (vessel_height {} m); fewer particles, or a larger fill_fraction",
                layer.1, p.vessel_height
            )));
        }
        let sites = rain_batch(w, g, want, layer, &mut rng);
        if sites.len() < want {
            return Err(StageError::Failed(format!(
                "the rain's batch found room for only {} of {want} particles in its release layer (Y {:.4} to {:.4} m, annulus {:.4}–{:.4} m): lower fill_batch or fill_fraction",
                sites.len(),
                layer.0,
                layer.1,
                g.fill_annulus().0,
                g.fill_annulus().1
            )));
        }
        for x in sites {
            w.add_particle(ParticleInit {
                id: placed as u64,
                position: v3(x),
                velocity: v3([0.0, -p.fill_speed, 0.0]),
                omega: v3([0.0; 3]),
                radius: 0.5 * p.d,
                species: 0,
                tag: 0,
            });
            placed += 1;
        }
        if placed < n {
            dem::driver::Driver::new()
                .run(w, Some(steps))
                .map_err(dem_error)?;
        }
    }
    Ok(())
}

/// Settling after the last batch (spec B.3): until E_kin < `settle_ke` ·
/// N_p m g d (checked every 100 steps), for at most `settle_max_time`. When
/// that time runs out the task fails naming the criterion and the value
/// reached, unless `settle_required` is false (the scaled profiles): then
/// the screw starts on the bed as it is, and the E_kin reached is in the
/// setup table and the report. A bed of e = 0.9 spheres with no rolling
/// resistance takes long: spheres roll down the flight where it crosses the
/// bed's surface (measured on the quick profile: ≈ 10⁻³ N_p m g d from 3 to
/// 6 s after the fill; quenching the velocities did not bring it lower).
/// Returns the time since the last batch.
fn settle(
    ctx: &StageContext,
    g: &Geometry,
    w: &mut World<Dim3>,
    t0: f64,
    fill_time: f64,
    from: Option<u64>,
) -> Result<f64, StageError> {
    let p = &g.p;
    let per_particle = g.mass() * p.g * p.d;
    let crit = Settle {
        ke_per_particle: p.settle_ke * per_particle,
        max_speed: f64::INFINITY,
        check_every: 100,
        max_time: p.settle_max_time,
    };
    let mut cks = ctx.checkpoint.map(|ck| PhaseCheckpoints {
        ck,
        magic: CK_MAGIC,
        settle: Some(vec![t0, fill_time]),
    });
    let (time, settled) = settle_resumable(
        w,
        &crit,
        t0,
        cks.as_mut().map(|c| c as &mut dyn Checkpointer<Dim3>),
        from,
    )
    .map_err(dem_error)?;
    if !settled && p.settle_required {
        return Err(StageError::Failed(format!(
            "the bed did not settle within settle_max_time = {} s after the fill: E_kin/(N_p m g d) = {:.3e} (criterion settle_ke < {:e}); raise settle_max_time or settle_ke, or set settle_required: false",
            p.settle_max_time,
            w.kinetic_energy() / (w.len() as f64 * per_particle),
            p.settle_ke
        )));
    }
    Ok(time)
}

/// The settled bed's overlaps (mean, max, and by height) and the setup table.
fn settled_bed(
    ctx: &StageContext,
    g: &Geometry,
    w: &mut World<Dim3>,
    (fill_time, settle_time): (f64, f64),
    triangles: usize,
) -> Result<(), StageError> {
    let p = &g.p;
    // one step with the forces recorded, to read the contacts
    w.set_record_contacts(true);
    w.step().map_err(dem_error)?;
    let cs = w.contacts();
    w.set_record_contacts(false);
    let (mean, max) = overlaps(&cs, p.d);
    let bed = w
        .particles()
        .iter()
        .map(|q| q.position[1] + q.radius)
        .fold(0.0, f64::max);
    let bins = ((bed / p.d).ceil() as usize).max(1);
    let mut acc = vec![(0.0, 0u64); bins];
    for c in &cs {
        let k = ((c.point[1] / p.d).floor().max(0.0) as usize).min(bins - 1);
        acc[k].0 += c.overlap / p.d;
        acc[k].1 += 1;
    }
    let mut prof = TableWriter::create(
        &ctx.out_dir.join(overlap_profile::TABLE.file),
        overlap_profile::TABLE.schema(),
        &[],
    )?;
    for (k, (s, c)) in acc.into_iter().enumerate() {
        if c > 0 {
            prof.push(&[
                Cell::Str(ctx.task_id.to_string()),
                Cell::F64((k as f64 + 0.5) * p.d),
                Cell::F64(s / c as f64),
                Cell::U64(c),
            ])?;
        }
    }
    prof.finish()?;
    let mut st = TableWriter::create(
        &ctx.out_dir.join(setup_table::TABLE.file),
        setup_table::TABLE.schema(),
        &[],
    )?;
    st.push(&[
        Cell::U64(w.len() as u64),
        Cell::F64(p.d),
        Cell::F64(p.D),
        Cell::F64(g.lambda()),
        Cell::F64(p.vessel_height),
        Cell::F64(g.omega()),
        Cell::F64(g.mass()),
        Cell::F64(p.dt),
        Cell::U64(g.steps_per_frame()),
        Cell::F64(fill_time),
        Cell::F64(settle_time),
        Cell::F64(w.kinetic_energy()),
        Cell::F64(bed),
        Cell::F64(mean),
        Cell::F64(max),
        Cell::U64(triangles as u64),
    ])?;
    st.finish()?;
    Ok(())
}

/// The screw's meshes as one binary STL (body frame = world frame at
/// rest): an 80-byte header, the triangle count, then per triangle the
/// normal and three vertices as little-endian f32 and a zero attribute.
fn write_screw_stl(path: &std::path::Path, meshes: &[&TriangleMesh]) -> Result<(), StageError> {
    let count: usize = meshes.iter().map(|m| m.triangles().len()).sum();
    let mut b = Vec::with_capacity(84 + 50 * count);
    // (a binary STL's header must not begin with "solid")
    let text = b"repro stirrer screw: helicoid flight + shaft, metres, Y up";
    let mut header = [b' '; 80];
    header[..text.len()].copy_from_slice(text);
    b.extend_from_slice(&header);
    b.extend_from_slice(&(count as u32).to_le_bytes());
    for m in meshes {
        let v: Vec<[f64; 3]> = m.vertices().collect();
        for t in m.triangles() {
            let [a, q, c] = t.map(|k| v3(v[k as usize]));
            let n = (q - a).cross(&(c - a)).normalize();
            for x in [n, a, q, c] {
                for k in 0..3 {
                    b.extend_from_slice(&(x[k] as f32).to_le_bytes());
                }
            }
            b.extend_from_slice(&0u16.to_le_bytes());
        }
    }
    std::fs::write(path, b).map_err(|e| failed(format!("{}: {e}", path.display())))
}

/// The rotation: the screw started as a step at t = 0, frames (positions,
/// velocities, angular velocities) and frame statistics every frame.
fn rotate(
    ctx: &StageContext,
    g: &Geometry,
    mut w: World<Dim3>,
    from: Option<(u64, Vec<u8>)>,
) -> Result<(), StageError> {
    let p = &g.p;
    let omega = g.angular_velocity();
    let motion = SurfaceMotion::<Dim3> {
        center: v3([0.0; 3]),
        omega: v3([0.0, omega, 0.0]),
        velocity: v3([0.0; 3]),
    };
    let nw = w.walls().len();
    for k in nw - FLIGHT_WALLS_FROM_END..nw {
        w.wall_mut(k).set_motion(motion);
    }
    let spf = g.steps_per_frame();
    let frames = g.frames();
    let meta = vec![
        ("repro.task".to_string(), ctx.task_id.to_string()),
        ("stirrer.omega".into(), format!("{omega:?}")),
        ("stirrer.steps_per_frame".into(), spf.to_string()),
        ("stirrer.dt".into(), format!("{:?}", p.dt)),
    ];
    let stats_file = ctx.out_dir.join(frame_stats::TABLE.file);
    let parts = ctx.checkpoint.map(|c| c.dir().to_path_buf());
    let (mut out, mut stats, resume_after) = match &from {
        None => (
            SimWriter::create(ctx.out_dir, false, &meta)?,
            TableWriter::create(&stats_file, frame_stats::TABLE.schema(), &[])?,
            None,
        ),
        Some((step, rec)) => {
            let dir = parts.as_deref().expect("a checkpoint has a directory");
            let marks = decode_marks(&mut Decoder::new(rec), 2).map_err(|e| unusable(&e))?;
            let (fm, sm) = (marks[0], marks[1]);
            (
                SimWriter::resume(ctx.out_dir, &meta, dir, (fm, None)).map_err(|e| unusable(&e))?,
                TableWriter::resume(&stats_file, frame_stats::TABLE.schema(), &[], dir, sm)
                    .map_err(|e| unusable(&e))?,
                Some(*step),
            )
        }
    };
    let mut rec = Recorder {
        d: p.d,
        dt: p.dt,
        spf,
        frames,
        out: &mut out,
        stats: &mut stats,
        parts: parts.as_deref(),
        progress: ctx.progress,
        error: None,
    };
    let ran = run_recorded(ctx, CK_MAGIC, &mut w, &mut rec, resume_after, frames * spf);
    if let Some(e) = rec.error.take() {
        return Err(e);
    }
    ran.map_err(dem_error)?;
    out.finish()?;
    stats.finish()?;
    Ok(())
}

/// Writes a frame and its statistics every `spf` steps of the rotation.
struct Recorder<'a> {
    d: f64,
    dt: f64,
    spf: u64,
    frames: u64,
    out: &'a mut SimWriter,
    stats: &'a mut TableWriter,
    /// Where the writers close their parts at a checkpoint.
    parts: Option<&'a std::path::Path>,
    progress: &'a (dyn Fn(f64) + Sync),
    error: Option<StageError>,
}

impl Recorder<'_> {
    fn write(&mut self, w: &World<Dim3>, step: u64) -> Result<(), StageError> {
        let t = step as f64 * self.dt;
        self.out.frame(
            t,
            w.particles().into_iter().map(|q| ParticleRow {
                id: q.id,
                position: q.position,
                velocity: q.velocity,
                omega: q.omega,
                radius: q.radius,
                species: q.species,
                tag: q.tag,
                angle: q.angle,
                length: q.shape.length(),
            }),
        )?;
        let (mean, max) = overlaps(&w.contacts(), self.d);
        self.stats.push(&[
            Cell::F64(t),
            Cell::F64(w.kinetic_energy()),
            Cell::F64(mean),
            Cell::F64(max),
        ])?;
        Ok(())
    }
}

impl dem::driver::Observer<Dim3> for Recorder<'_> {
    fn schedule(&self) -> dem::driver::Schedule {
        dem::driver::Schedule::every(self.spf)
    }
    fn needs_contacts(&self) -> bool {
        true
    }
    fn observe(
        &mut self,
        at: &mut dem::driver::Sample<'_, Dim3>,
    ) -> Result<(), dem::sink::SinkError> {
        let step = at.step();
        if let Err(e) = self.write(at.world(), step) {
            let msg = e.to_string();
            self.error = Some(e);
            return Err(msg.into());
        }
        if step > 0 {
            (self.progress)(0.1 + 0.9 * (step / self.spf) as f64 / self.frames as f64);
        }
        Ok(())
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, dem::sink::SinkError> {
        let dir = self.parts.ok_or("no checkpoint directory")?;
        let (frames, _) = self.out.checkpoint(dir)?;
        let stats = self.stats.checkpoint(dir)?;
        let mut e = Encoder::new();
        encode_marks(&mut e, &[frames, stats]);
        Ok(e.bytes)
    }
}

impl Stage for Simulate {
    fn kind(&self) -> &'static str {
        "stirrer.simulate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &[
                "stirrer/simulate.rs",
                "stirrer/geometry.rs",
                "stirrer/params.rs",
                "phases.rs",
            ],
            &[crate::crate_code!(dem), crate::crate_code!(store)],
            &[
                &frame_stats::TABLE,
                &setup_table::TABLE,
                &overlap_profile::TABLE,
                &SCREW,
            ],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &[]
    }
    fn particle_steps(&self, params: &pipeline::Params) -> Option<f64> {
        // the fill, the longest settling and the rotation
        let p = StirrerParams::read(params).ok()?;
        let batches = (p.n_particles as f64 / p.fill_batch.max(1) as f64).ceil();
        let time = batches * p.fill_interval + p.settle_max_time + p.rotation_time;
        Some(p.n_particles as f64 * time / p.dt)
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let g = Geometry::new(StirrerParams::read(ctx.params)?).map_err(failed)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(ctx.threads.max(1))
            .build()
            .map_err(failed)?;
        pool.install(|| run_resumable(ctx, CK_MAGIC, |r| run_from(ctx, &g, r)))
    }
}
