//! The Azéma study's simulate stage (spec §4 C.1–C.2): a dense disk packing,
//! the rcr substitution by (α, M*), the isotropic compaction and the
//! biaxial test, writing one row per Δε_q (`outputs.parquet`) and the
//! preparation's record (`setup.parquet`).
//!
//! The box: left wall at x = 0 and bottom wall at y = 0 fixed; the right
//! and top walls are [`dem::ControlledPlane`]s. Both compactions (the disk
//! packing from a gas, then the mixture) hold σ₀ on the right and top walls
//! with μ = 0 and g = 0; the test moves the top wall at a constant strain
//! rate ε̇ = I √(σ₀/m̄) and keeps the right wall at σ₀.

use super::AzemaParams;
use super::construct::{Construction, choose_hosts};
use analysis::fabric::{Contact2, fabric_2d, harmonic_fits_2d};
use contract::azema::{detail, series, setup as setup_table};
use dem::contact::{ContactOptions, Material, PairParams, PairTable, TangentialDamping};
use dem::driver::{Driver, Observer, Sample, Schedule};
use dem::sink::SinkError;
use dem::{
    ControlledPlane, Dim, Dim2, MassModel, ParticleInit, Plane, Shape, WallControl, World,
    WorldConfig,
};
use pipeline::{Scope, Stage, StageContext, StageError};
use std::f64::consts::PI;
use store::{Cell, TableWriter};

pub struct Simulate;

/// Wall indices of the box.
const LEFT: usize = 0;
const BOTTOM: usize = 1;
const RIGHT: usize = 2;
const TOP: usize = 3;

/// Derived quantities of one test.
pub(crate) struct Setup {
    pub p: AzemaParams,
    pub n: usize,
    pub kn: f64,
    pub dt: f64,
    /// Mean particle mass of the mixture (the I of eq 4).
    pub m_mean: f64,
    /// Test strain rate of the top wall.
    pub rate: f64,
}

/// Mean disk area over d ∈ [d_min, 2 d_min] uniform by volume fraction:
/// π/4 ⟨d²⟩ = π/2 d_min².
fn mean_disk_area(d_min: f64) -> f64 {
    0.5 * PI * d_min * d_min
}

/// The rcr inscribed in a disk of diameter `d` (spec C.1).
pub(crate) fn rcr_of(d: f64, eta: f64) -> Shape {
    let r = 0.5 * d;
    Shape::Rcr {
        length: 2.0 * eta * r,
        cap_radius: (1.0 - eta) * r,
    }
}

pub(crate) fn setup(params: &pipeline::Params) -> Result<Setup, StageError> {
    let p = AzemaParams::read(params)?;
    let n = p.n_particles as usize;
    let kn = p.kappa * p.sigma0;
    // the lightest particle: the smallest rcr (if any), else the smallest disk
    let rcr_min = match rcr_of(p.d_min, p.eta) {
        Shape::Rcr { length, cap_radius } => Shape::rcr_area(length, cap_radius),
        Shape::Round => unreachable!(),
    };
    let disk_min = 0.25 * PI * p.d_min * p.d_min;
    let a_min = if p.alpha > 0.0 { rcr_min } else { disk_min };
    let m_min = p.density * a_min;
    let dt = p.dt_factor * (m_min / kn).sqrt();
    // mean mass: disks ⟨π d²/4⟩, rcr the same fraction of their host as
    // the smallest one (the shape scales with d)
    let disk_mean = mean_disk_area(p.d_min);
    let m_mean = p.density * disk_mean * ((1.0 - p.alpha) + p.alpha * rcr_min / disk_min);
    let rate = p.inertial_number * (p.sigma0 / m_mean).sqrt();
    if !(rate > 0.0 && rate * dt < 1e-2) {
        return Err(StageError::Failed(format!(
            "inertial_number {} gives no usable strain rate (ε̇Δt = {:.2e})",
            p.inertial_number,
            rate * dt
        )));
    }
    Ok(Setup {
        n,
        kn,
        dt,
        m_mean,
        rate,
        p,
    })
}

fn dem_error(e: dem::DemError) -> StageError {
    StageError::Failed(e.to_string())
}

fn v2(x: f64, y: f64) -> <Dim2 as Dim>::V {
    Dim2::vec_from3([x, y, 0.0])
}

/// Pair table: species 0 the particles, 1 the walls.
fn table(s: &Setup, mu: f64, mu_wall: f64) -> PairTable {
    let mut t = PairTable::new(2);
    let pp = |m| {
        PairParams::linear(
            s.kn,
            s.p.kt_over_kn * s.kn,
            s.p.restitution,
            m,
            TangentialDamping::EqualNormal,
        )
    };
    t.set(0, 0, pp(mu));
    // the walls are undamped: a dashpot answers the servo's speed within a
    // step (c/(k τ) ≈ 1 at τ = √(m̄/k_n)) and made the walls chatter
    let wall = PairParams::linear(
        s.kn,
        s.p.kt_over_kn * s.kn,
        1.0,
        mu_wall,
        TangentialDamping::EqualNormal,
    );
    t.set(0, 1, wall);
    t.set(1, 1, wall);
    t
}

/// The stress servo of the right and top walls: proportional in the
/// compactions (an integral term winds up while a gas is compressed and
/// drives the wall into the first jammed cluster), with the integral term
/// and the feed-forward strain rate `retreat` for the lateral wall of the
/// test (`test`). Each wall contact is asked for at most
/// `servo_contact_force` σ₀ d_max (see the parameter).
fn servo(s: &Setup, box_size: f64, test: bool) -> WallControl {
    WallControl::Stress {
        stress: s.p.sigma0,
        response: s.p.servo_response * (s.m_mean / s.kn).sqrt(),
        integral: if test { s.p.servo_integral } else { 0.0 },
        retreat: if test { s.rate } else { 0.0 },
        max_speed: s.p.compaction_inertial_number * (s.p.sigma0 / s.m_mean).sqrt() * box_size,
        max_contact_force: s.p.servo_contact_force * s.p.sigma0 * 2.0 * s.p.d_min,
    }
}

/// A world in the box [0, lx] × [0, ly] with the compaction's servos on
/// the right and top walls and no friction.
fn world(s: &Setup, lx: f64, ly: f64) -> World<Dim2> {
    let cfg = WorldConfig::<Dim2> {
        dt: s.dt,
        mass_model: MassModel::Disk { thickness: 1.0 },
        contact: ContactOptions::default(),
        ..Default::default()
    };
    let mat = Material {
        density: s.p.density,
        youngs_modulus: 1.0,
        poisson_ratio: 0.0,
    };
    let mut w = World::new(cfg, table(s, 0.0, 0.0), vec![mat, mat]);
    let control = servo(s, lx.max(ly), false);
    w.add_wall(Box::new(Plane::new(v2(0.0, 0.0), v2(1.0, 0.0))), 1);
    w.add_wall(Box::new(Plane::new(v2(0.0, 0.0), v2(0.0, 1.0))), 1);
    let right = ControlledPlane::new(v2(lx, 0.0), v2(-1.0, 0.0), control).expect("axis-aligned");
    let top = ControlledPlane::new(v2(0.0, ly), v2(0.0, -1.0), control).expect("axis-aligned");
    w.add_wall(Box::new(right), 1);
    w.add_wall(Box::new(top), 1);
    w
}

/// The box's current width and height (from the controlled walls).
fn box_size(w: &World<Dim2>) -> (f64, f64) {
    let at = |k: usize| w.walls()[k].plane().map(|(p, _)| p).unwrap_or_default();
    (at(RIGHT).x - at(LEFT).x, at(TOP).y - at(BOTTOM).y)
}

/// The disk gas: diameters d = d_min/(1 − u/2) on a jittered square lattice
/// filling `gas_fraction` of a box of aspect `box_aspect`; returns the box
/// and the (centre, diameter) of each disk.
fn gas(s: &Setup, rng: &mut dem::rng::Rng) -> ((f64, f64), Vec<([f64; 2], f64)>) {
    let p = &s.p;
    let d: Vec<f64> = (0..s.n)
        .map(|_| p.d_min / (1.0 - 0.5 * rng.uniform()))
        .collect();
    let solid: f64 = d.iter().map(|d| 0.25 * PI * d * d).sum();
    let area = solid / p.gas_fraction;
    let nx = ((s.n as f64 * p.box_aspect).sqrt().ceil() as usize).max(1);
    let ny = s.n.div_ceil(nx);
    // sites at least 2 d_min + 10 % apart
    let cell = ((area / (nx * ny) as f64).sqrt()).max(2.2 * p.d_min);
    let (lx, ly) = (cell * nx as f64, cell * ny as f64);
    let mut out = Vec::with_capacity(s.n);
    for (k, &dk) in d.iter().enumerate() {
        let (a, b) = (k % nx, k / nx);
        let room = 0.5 * (cell - dk);
        let x = cell * (a as f64 + 0.5) + rng.range(-room, room) * 0.9;
        let y = cell * (b as f64 + 0.5) + rng.range(-room, room) * 0.9;
        out.push(([x, y], dk));
    }
    ((lx, ly), out)
}

/// Solid area of the world's particles.
fn solid_area(w: &World<Dim2>) -> f64 {
    w.particles()
        .iter()
        .map(|q| match q.shape {
            Shape::Round => PI * q.radius * q.radius,
            Shape::Rcr { length, cap_radius } => Shape::rcr_area(length, cap_radius),
        })
        .sum()
}

/// Coordination number: twice the touching particle pairs per particle.
fn coordination(w: &World<Dim2>) -> f64 {
    2.0 * w.touching_pairs() as f64 / w.len() as f64
}

/// What a compaction reached.
struct Compacted {
    steps: u64,
    phi: f64,
    z: f64,
}

/// Hold σ₀ on the right and top walls until φ and Z change by less than
/// `settle_tolerance` between checks, `settle_checks` times running, with
/// both wall stresses within 1 % of σ₀ (C.1).
fn compact(w: &mut World<Dim2>, s: &Setup, what: &str) -> Result<Compacted, StageError> {
    let p = &s.p;
    let solid = solid_area(w);
    let (lx, ly) = box_size(w);
    let speed = p.compaction_inertial_number * (p.sigma0 / s.m_mean).sqrt() * lx.max(ly);
    let budget = (p.settle_budget * lx.max(ly) / (speed * s.dt)).ceil() as u64;
    let (mut last, mut held) = ((f64::NAN, f64::NAN), 0u64);
    let tol = p.settle_tolerance;
    let mut state = (0.0, 0.0);
    let out = Driver::new()
        .stop_when(p.settle_every, |w| {
            let (bx, by) = box_size(w);
            let phi = solid / (bx * by);
            let z = coordination(w);
            let sx = -w.wall_load(RIGHT).force.x / by;
            let sy = -w.wall_load(TOP).force.y / bx;
            let stressed = (sx / p.sigma0 - 1.0).abs() < 0.01 && (sy / p.sigma0 - 1.0).abs() < 0.01;
            let steady = (phi - last.0).abs() < tol * phi && (z - last.1).abs() < tol * z.max(1e-9);
            held = if steady && stressed && z > 0.0 {
                held + 1
            } else {
                0
            };
            last = (phi, z);
            state = (phi, z);
            held >= p.settle_checks
        })
        .run(w, Some(budget))
        .map_err(dem_error)?;
    if !out.stopped {
        let (bx, by) = box_size(w);
        return Err(StageError::Failed(format!(
            "the {what} did not settle within {budget} steps: φ = {:.4}, Z = {:.3}, wall stresses {:.4e}, {:.4e} N/m against σ0 = {:.4e} (settle_tolerance {tol}, settle_checks {})",
            state.0,
            state.1,
            -w.wall_load(RIGHT).force.x / by,
            -w.wall_load(TOP).force.y / bx,
            p.sigma0,
            p.settle_checks
        )));
    }
    Ok(Compacted {
        steps: out.steps,
        phi: state.0,
        z: state.1,
    })
}

/// The outputs of the test: one row every Δε_q.
struct Recorder<'s> {
    s: &'s Setup,
    task: String,
    every: u64,
    l0: f64,
    h0: f64,
    solid: f64,
    next: f64,
    eps_q: f64,
    /// (series row, detail row) per output.
    rows: Vec<(Vec<Cell>, Vec<Cell>)>,
    failure: Option<String>,
}

impl Recorder<'_> {
    fn row(&mut self, w: &World<Dim2>) -> Result<(), String> {
        let s = self.s;
        let (l, h) = box_size(w);
        let area = l * h;
        let (e1, e2) = (-(h / self.h0).ln(), -(l / self.l0).ln());
        let cs = w.contacts();
        let mut list = Vec::with_capacity(cs.len());
        // the assembly's stress with the wall contacts (their branch from
        // the centre to the contact point): what the walls must carry
        let (mut lxx, mut lyy) = (0.0, 0.0);
        let (mut rr_pairs, mut rr_two) = (0usize, 0usize);
        let mut pairs = 0usize;
        for c in &cs {
            let n = [c.normal[0], c.normal[1]];
            let f = [n[0] * c.fn_mag + c.ft[0], n[1] * c.fn_mag + c.ft[1]];
            if c.j.is_some() {
                list.push(Contact2 {
                    normal: n,
                    branch: [-c.branch[0], -c.branch[1]],
                    force: f,
                    kind: c.elongated as usize,
                });
                lxx -= f[0] * c.branch[0];
                lyy -= f[1] * c.branch[1];
                if !c.second {
                    pairs += 1;
                    if c.elongated == 2 {
                        rr_pairs += 1;
                    }
                } else if c.elongated == 2 {
                    rr_two += 1;
                }
            } else {
                lxx -= f[0] * 0.5 * c.branch[0];
                lyy -= f[1] * 0.5 * c.branch[1];
            }
        }
        let fab = fabric_2d(&list, area, 3).map_err(|e| e.to_string())?;
        let fits = harmonic_fits_2d(&list, s.p.bins as usize, fab.theta_sigma)
            .map_err(|e| e.to_string())?;
        let wall_1 = -w.wall_load(TOP).force.y / l;
        let wall_2 = -w.wall_load(RIGHT).force.x / h;
        let pw = 0.5 * (wall_1 + wall_2);
        let match_ = ((lyy / area - wall_1).abs()).max((lxx / area - wall_2).abs()) / pw;
        let inertial = s.rate * (s.m_mean / fab.p).sqrt();
        let part = |k: usize| fab.partial.get(k).copied().unwrap_or_default();
        let frac = |k: usize| fab.fraction.get(k).copied().unwrap_or(0.0);
        let pq = |k: usize| fab.partial_q.get(k).copied().unwrap_or(0.0) / fab.p;
        let two_point = if rr_pairs > 0 {
            rr_two as f64 / rr_pairs as f64
        } else {
            0.0
        };
        let row = vec![
            Cell::Str(self.task.clone()),
            Cell::F64(s.p.alpha),
            Cell::F64(s.p.m_star),
            Cell::F64(e1 - e2),
            Cell::F64(e1),
            Cell::F64(e2),
            Cell::F64(fab.q / fab.p),
            Cell::F64(fab.p),
            Cell::F64(self.solid / area),
            Cell::F64(2.0 * pairs as f64 / s.n as f64),
            Cell::F64(fab.total.a_c),
            Cell::F64(fab.total.a_ln),
            Cell::F64(fab.total.a_lt),
            Cell::F64(fab.total.a_fn),
            Cell::F64(fab.total.a_ft),
            Cell::F64(pq(0)),
            Cell::F64(pq(1)),
            Cell::F64(pq(2)),
            Cell::F64(frac(0)),
            Cell::F64(frac(1)),
            Cell::F64(frac(2)),
            Cell::F64(wall_1),
            Cell::F64(wall_2),
            Cell::F64(match_),
            Cell::F64(inertial),
        ];
        let mut more = vec![
            Cell::F64(e1 - e2),
            Cell::F64(fits.a_c.along_sigma),
            Cell::F64(fits.a_ln.along_sigma),
            Cell::F64(fits.a_lt.along_sigma),
            Cell::F64(fits.a_fn.along_sigma),
            Cell::F64(fits.a_ft.along_sigma),
        ];
        for k in 0..3 {
            let a = part(k);
            more.extend([a.a_c, a.a_ln, a.a_lt, a.a_fn, a.a_ft].map(Cell::F64));
        }
        more.push(Cell::F64(two_point));
        self.rows.push((row, more));
        Ok(())
    }
}

impl Observer<Dim2> for Recorder<'_> {
    fn schedule(&self) -> Schedule {
        Schedule::every(self.every)
    }
    fn needs_contacts(&self) -> bool {
        true
    }
    fn observe(&mut self, at: &mut Sample<'_, Dim2>) -> Result<(), SinkError> {
        let w = at.world();
        let (l, h) = box_size(w);
        self.eps_q = -(h / self.h0).ln() + (l / self.l0).ln();
        if self.eps_q + 1e-12 >= self.next && self.failure.is_none() {
            if let Err(e) = self.row(w) {
                self.failure = Some(format!("at ε_q = {:.4}: {e}", self.eps_q));
            }
            while self.next <= self.eps_q + 1e-12 {
                self.next += self.s.p.output_eps_q;
            }
        }
        Ok(())
    }
}

impl Stage for Simulate {
    fn kind(&self) -> &'static str {
        "azema.simulate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["azema/simulate.rs", "azema/construct.rs", "azema/params.rs"],
            &[
                crate::crate_code!(dem),
                crate::crate_code!(analysis),
                crate::crate_code!(store),
            ],
            &[&series::TABLE, &detail::TABLE, &setup_table::TABLE],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &[]
    }
    fn particle_steps(&self, params: &pipeline::Params) -> Option<f64> {
        // two compactions (≈ crossing the box a few times at the servos'
        // largest speed) and the test (ε₁ ≈ ε_q/2 at ε̇)
        let s = setup(params).ok()?;
        let side = (s.n as f64 * mean_disk_area(s.p.d_min) / s.p.gas_fraction).sqrt();
        let speed = s.p.compaction_inertial_number * (s.p.sigma0 / s.m_mean).sqrt() * side;
        let compaction = 2.0 * 3.0 * side / (speed * s.dt);
        let test = 0.5 * s.p.eps_q_end / (s.rate * s.dt);
        Some(s.n as f64 * (compaction + test) * 1.5)
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let s = setup(ctx.params)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(ctx.threads.max(1))
            .build()
            .map_err(|e| StageError::Failed(e.to_string()))?;
        pool.install(|| run_test(ctx, &s))
    }
}

fn run_test(ctx: &StageContext, s: &Setup) -> Result<(), StageError> {
    let p = &s.p;
    let mut rng = dem::rng::Rng::new(ctx.seed);
    // 1. the dense disk packing: a gas compressed with μ = 0
    let ((lx, ly), disks) = gas(s, &mut rng);
    let mut w = world(s, lx, ly);
    for (k, (x, d)) in disks.iter().enumerate() {
        w.add_particle(ParticleInit {
            id: k as u64,
            position: v2(x[0], x[1]),
            velocity: v2(0.0, 0.0),
            omega: 0.0,
            radius: 0.5 * d,
            species: 0,
            tag: 0,
        });
    }
    let first = compact(&mut w, s, "compaction of the disk packing")?;
    (ctx.progress)(0.1);
    // 2. the rcr hosts by (α, M*)
    let (bx, by) = box_size(&w);
    let packed = w.particles();
    let heights: Vec<f64> = packed.iter().map(|q| q.position[1]).collect();
    let chosen = choose_hosts(
        &heights,
        by,
        &Construction {
            alpha: p.alpha,
            m_star: p.m_star,
            n_bands: p.n_bands as usize,
            tolerance: p.lacey_tolerance,
            max_draws: p.lacey_draws,
            realisations: p.lacey_realisations,
        },
        &mut rng,
    )
    .map_err(|e| StageError::Failed(e.to_string()))?;
    // 3. the mixture in the compacted box, at rest, each rcr inscribed in
    // its host at a random orientation; compacted again (μ = 0)
    let mut w = world(s, bx, by);
    let mut host = vec![false; packed.len()];
    for &k in &chosen.hosts {
        host[k] = true;
    }
    for (k, q) in packed.iter().enumerate() {
        let init = ParticleInit {
            id: q.id,
            position: v2(q.position[0], q.position[1]),
            velocity: v2(0.0, 0.0),
            omega: 0.0,
            radius: q.radius,
            species: 0,
            tag: host[k] as u32,
        };
        if host[k] {
            let angle = PI * rng.uniform();
            w.add_shaped_particle(
                init,
                rcr_of(2.0 * q.radius, p.eta),
                dem::Rot2::from_angle(angle),
            )
            .map_err(dem_error)?;
        } else {
            w.add_particle(init);
        }
    }
    let iso = compact(&mut w, s, "isotropic compaction of the mixture")?;
    (ctx.progress)(0.3);
    // 4. the biaxial test
    w.table = table(s, p.mu, p.mu_wall);
    w.wall_mut(TOP).set_control(WallControl::StrainRate(s.rate));
    // the lateral wall: σ₀, backing away at the volume-keeping rate ε̇
    let (lx, ly) = box_size(&w);
    w.wall_mut(RIGHT).set_control(servo(s, lx.max(ly), true));
    let (l0, h0) = box_size(&w);
    let solid = solid_area(&w);
    let mut rec = Recorder {
        s,
        task: ctx.task_id.to_string(),
        every: 10,
        l0,
        h0,
        solid,
        next: 0.0,
        eps_q: 0.0,
        rows: vec![],
        failure: None,
    };
    // ε₁ ≈ ε_q/2 at constant volume; three times that is the budget
    let budget = (1.5 * p.eps_q_end / (s.rate * s.dt)).ceil() as u64;
    let end = p.eps_q_end;
    let mut progress = |f: f64| (ctx.progress)(0.3 + 0.7 * f);
    let out = Driver::new()
        .observe(&mut rec)
        .stop_when(10, |w| {
            let (l, h) = box_size(w);
            -(h / h0).ln() + (l / l0).ln() >= end + 1e-9
        })
        .progress(&mut progress)
        .run(&mut w, Some(budget))
        .map_err(dem_error)?;
    if let Some(e) = rec.failure {
        return Err(StageError::Failed(e));
    }
    if !out.stopped {
        return Err(StageError::Failed(format!(
            "the test reached ε_q = {:.4} of {end} within its budget of {budget} steps",
            rec.eps_q
        )));
    }
    for (k, table) in [series::TABLE, detail::TABLE].iter().enumerate() {
        let mut t = TableWriter::create(&ctx.out_dir.join(table.file), table.schema(), &[])?;
        for (a, b) in &rec.rows {
            t.push(if k == 0 { a } else { b })?;
        }
        t.finish()?;
    }
    let mut st = TableWriter::create(
        &ctx.out_dir.join(setup_table::TABLE.file),
        setup_table::TABLE.schema(),
        &[],
    )?;
    st.push(&[
        Cell::U64(s.n as u64),
        Cell::F64(chosen.m),
        Cell::U64(chosen.draws),
        Cell::F64(first.phi),
        Cell::F64(iso.phi),
        Cell::F64(iso.z),
        Cell::F64(s.kn),
        Cell::F64(s.dt),
        Cell::F64(s.rate),
        Cell::F64(s.m_mean),
        Cell::U64(first.steps + iso.steps),
        Cell::U64(out.steps),
    ])?;
    st.finish()?;
    Ok(())
}
