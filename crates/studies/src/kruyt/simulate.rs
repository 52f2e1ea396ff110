//! The Kruyt study's simulate stage: a periodic gas compacted isotropically
//! to p₀, relaxed with the test friction, then a biaxial test at constant p
//! (spec §5 D.1), writing one row per Δε₁ (`series.parquet`) and the setup.

use super::KruytParams;
use analysis::fabric::{Contact2, fabric_2d};
use contract::kruyt::{series, setup as setup_table};
use dem::contact::{
    ContactOptions, Material, PairParams, PairTable, SpringRotation, TangentialDamping,
};
use dem::driver::{Driver, Observer, Sample, Schedule};
use dem::packing::{SizeDistribution, periodic_gas};
use dem::sink::SinkError;
use dem::{
    CellControl, Dim, Dim2, Domain, MassModel, ParticleInit, PeriodicCell, World, WorldConfig,
};
use pipeline::{Scope, Stage, StageContext, StageError};
use std::cell::RefCell;
use std::rc::Rc;
use store::{Cell, TableWriter};

pub struct Simulate;

/// Derived quantities of one test, computed once from the parameters.
pub(crate) struct Setup {
    pub p: KruytParams,
    pub n: usize,
    pub dist: SizeDistribution,
    /// Mass of a disk of the mean radius (unit thickness).
    pub m_mean: f64,
    pub kn: f64,
    pub kt: f64,
    pub dt: f64,
    /// Test strain rate ε̇₁ = I √(p₀/m̄).
    pub rate: f64,
    pub compaction_rate: f64,
    /// Steps between outputs and outputs of the test.
    pub steps_per_output: u64,
    pub outputs: u64,
}

pub(crate) fn setup(params: &pipeline::Params) -> Result<Setup, StageError> {
    let p = KruytParams::read(params)?;
    let r = p.r_mean;
    let dist = SizeDistribution::TruncatedLognormal {
        mean: r,
        std_over_mean: p.std_over_mean,
        r_min: p.r_min_over_mean * r,
        r_max: p.r_max_over_mean * r,
    };
    let m_mean = p.density * std::f64::consts::PI * r * r;
    let m_min = p.density * std::f64::consts::PI * (p.r_min_over_mean * r).powi(2);
    let kn = p.kappa * p.p0;
    let dt = 2.0 * (0.5 * m_min / kn).sqrt() / p.dt_factor;
    let scale = (p.p0 / m_mean).sqrt();
    let rate = p.inertial_number * scale;
    let per_step = -(1.0 - rate * dt).ln();
    if !(rate > 0.0 && per_step.is_finite() && per_step > 0.0) {
        return Err(StageError::Failed(format!(
            "inertial_number {} gives no usable strain rate",
            p.inertial_number
        )));
    }
    let steps_per_output = ((p.output_strain / per_step).round() as u64).max(1);
    let outputs = ((p.eps1_end / p.output_strain).ceil() as u64).max(1);
    Ok(Setup {
        n: p.n_particles as usize,
        dist,
        m_mean,
        kn,
        kt: p.kt_over_kn * kn,
        dt,
        rate,
        compaction_rate: p.compaction_inertial_number * scale,
        steps_per_output,
        outputs,
        p,
    })
}

fn pair(s: &Setup, mu: f64) -> PairParams {
    PairParams::linear(s.kn, s.kt, s.p.restitution, mu, TangentialDamping::None)
}

fn build(s: &Setup, seed: u64) -> World<Dim2> {
    let p = &s.p;
    let prep_mu = if p.state == "loose" {
        p.mu_loose_prep
    } else {
        p.mu_dense_prep
    };
    let mut t = PairTable::new(1);
    t.set(0, 0, pair(s, prep_mu));
    let mut rng = dem::rng::Rng::new(seed);
    let (lengths, parts) = periodic_gas(&s.dist, s.n, 2, p.gas_fraction, &mut rng);
    let cfg = WorldConfig::<Dim2> {
        dt: s.dt,
        mass_model: MassModel::Disk { thickness: 1.0 },
        domain: Domain::Periodic(PeriodicCell::fixed(lengths)),
        contact: ContactOptions {
            spring_rotation: if p.spring_rotation == "project" {
                SpringRotation::Project
            } else {
                SpringRotation::Rotate
            },
            ..Default::default()
        },
        ..Default::default()
    };
    let mat = Material {
        density: p.density,
        youngs_modulus: 1.0,
        poisson_ratio: 0.0,
    };
    let mut w = World::new(cfg, t, vec![mat]);
    for (k, (x, r)) in parts.into_iter().enumerate() {
        w.add_particle(ParticleInit {
            id: k as u64,
            position: Dim2::vec_from3(x),
            velocity: Dim2::vec_from3([0.0; 3]),
            omega: 0.0,
            radius: r,
            species: 0,
            tag: 0,
        });
    }
    w
}

fn dem_error(e: dem::DemError) -> StageError {
    StageError::Failed(e.to_string())
}

/// What the preparation reached.
struct Prepared {
    steps: u64,
    relax_ke: f64,
}

/// Isotropic compaction to p₀ with the preparation friction, then the test
/// friction and relaxation by quenches until E_kin/(N p₀ r̄²) stays below
/// `relax_ke` over a window (spec D.1).
fn prepare(w: &mut World<Dim2>, s: &Setup) -> Result<Prepared, StageError> {
    let p = &s.p;
    let control = CellControl::Isotropic {
        p0: p.p0,
        max_rate: s.compaction_rate,
        response: p.servo_response,
    };
    w.set_cell_control(control).map_err(dem_error)?;
    let tol = p.prep_tolerance;
    let near = move |w: &World<Dim2>| {
        w.cell_stress().is_some_and(|st| {
            (st[0] - p.p0).abs() < tol * p.p0 && (st[1] - p.p0).abs() < tol * p.p0
        })
    };
    // the strain to jam a gas is below ln(1/gas_fraction) per axis; ten times
    // the steps that takes at the largest rate is the budget
    let budget = (10.0 * (1.0 / p.gas_fraction).ln() / (s.compaction_rate * s.dt)).ceil() as u64;
    let out = Driver::new()
        .stop_when(100, near)
        .run(w, Some(budget))
        .map_err(dem_error)?;
    if !out.stopped {
        let st = w.cell_stress().unwrap_or_default();
        return Err(StageError::Failed(format!(
            "the compaction did not reach p0 = {} N/m within {budget} steps (prep_tolerance {tol}: σ = {:.4e}, {:.4e} N/m)",
            p.p0, st[0], st[1]
        )));
    }
    let mut steps = out.steps;
    w.table.set(0, 0, pair(s, p.mu));
    w.set_cell_control(CellControl::Isotropic {
        p0: p.p0,
        max_rate: s.rate,
        response: p.servo_response,
    })
    .map_err(dem_error)?;
    let norm = s.n as f64 * p.p0 * p.r_mean * p.r_mean;
    let mut ke = f64::INFINITY;
    // kinetic-energy quenches: from rest, run until E_kin passes its maximum
    // (checked every 10 steps, at most `relax_window` steps), then set every
    // velocity to zero; relaxed when the largest E_kin of a cycle is below
    // the criterion, so the packing released from rest stays at rest
    for _ in 0..p.relax_max_windows {
        w.quench();
        let mut peak = 0.0f64;
        let mut last = 0.0f64;
        let o = Driver::new()
            .stop_when(10, |w| {
                let e = w.kinetic_energy();
                peak = peak.max(e);
                let falling = e < last;
                last = e;
                falling
            })
            .run(w, Some(p.relax_window))
            .map_err(dem_error)?;
        steps += o.steps;
        ke = peak / norm;
        if ke < p.relax_ke && near(w) {
            return Ok(Prepared {
                steps,
                relax_ke: ke,
            });
        }
    }
    Err(StageError::Failed(format!(
        "the packing did not relax: the largest E_kin/(N p0 r̄²) of the last quench cycle was {ke:.3e} after {} cycles of at most {} steps (relax_ke {:.1e}, prep_tolerance {tol})",
        p.relax_max_windows, p.relax_window, p.relax_ke
    )))
}

/// The mean p of the steps since the last output (every step).
struct PWindow {
    acc: Rc<RefCell<(f64, u64)>>,
}

impl Observer<Dim2> for PWindow {
    fn schedule(&self) -> Schedule {
        Schedule::every(1)
    }
    fn observe(&mut self, at: &mut Sample<'_, Dim2>) -> Result<(), SinkError> {
        if at.step() > 0
            && let Some(st) = at.cell_stress()
        {
            let mut a = self.acc.borrow_mut();
            a.0 += 0.5 * (st[0] + st[1]);
            a.1 += 1;
        }
        Ok(())
    }
}

/// One series row every Δε₁.
struct Recorder<'s> {
    s: &'s Setup,
    every: u64,
    task: String,
    acc: Rc<RefCell<(f64, u64)>>,
    lengths0: [f64; 3],
    area0: f64,
    solid: f64,
    ledger0: dem::EnergyLedger,
    rows: Vec<Vec<Cell>>,
}

impl Observer<Dim2> for Recorder<'_> {
    fn schedule(&self) -> Schedule {
        Schedule::every(self.every)
    }
    fn needs_contacts(&self) -> bool {
        true
    }
    fn observe(&mut self, at: &mut Sample<'_, Dim2>) -> Result<(), SinkError> {
        let (s, a0) = (self.s, self.area0);
        let l = at.cell_lengths().ok_or("a periodic cell")?;
        let area = at.cell_volume().ok_or("a periodic cell")?;
        let cs = at.contacts();
        let mut list = Vec::with_capacity(cs.len());
        let (mut un, mut ut) = (0.0, 0.0);
        for c in cs.iter().filter(|c| c.j.is_some()) {
            let n = [c.normal[0], c.normal[1]];
            list.push(Contact2 {
                normal: n,
                branch: [-c.branch[0], -c.branch[1]],
                force: [n[0] * c.fn_mag + c.ft[0], n[1] * c.fn_mag + c.ft[1]],
                kind: 0,
            });
            un += 0.5 * s.kn * c.overlap * c.overlap;
            ut += (c.ft[0] * c.ft[0] + c.ft[1] * c.ft[1]) / (2.0 * s.kt);
        }
        let fab = fabric_2d(&list, area, 1).map_err(|e| e.to_string())?;
        let e1 = -(l[0] / self.lengths0[0]).ln();
        let e2 = -(l[1] / self.lengths0[1]).ln();
        let led = at.energy_ledger().ok_or("a periodic cell")?;
        let p_window = {
            let mut acc = self.acc.borrow_mut();
            let m = if acc.1 > 0 {
                acc.0 / acc.1 as f64
            } else {
                fab.p
            };
            *acc = (0.0, 0);
            m
        };
        self.rows.push(vec![
            Cell::Str(self.task.clone()),
            Cell::F64(e1),
            Cell::F64(e2),
            Cell::F64(e1 - e2),
            Cell::F64(e1 + e2),
            Cell::F64(fab.p),
            Cell::F64(fab.q),
            Cell::F64(p_window),
            Cell::F64(fab.total.a_c),
            Cell::F64(fab.total.a_fn),
            Cell::F64(fab.total.a_ft),
            Cell::F64(un / a0),
            Cell::F64(ut / a0),
            Cell::F64((led.work - self.ledger0.work) / a0),
            Cell::F64((led.friction - self.ledger0.friction) / a0),
            Cell::F64((led.damping - self.ledger0.damping) / a0),
            Cell::F64(at.kinetic_energy() / a0),
            Cell::F64(2.0 * list.len() as f64 / s.n as f64),
            Cell::F64(self.solid / area),
        ]);
        Ok(())
    }
}

impl Stage for Simulate {
    fn kind(&self) -> &'static str {
        "kruyt.simulate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["kruyt/simulate.rs", "kruyt/params.rs"],
            &[
                crate::crate_code!(dem),
                crate::crate_code!(analysis),
                crate::crate_code!(store),
            ],
            &[&series::TABLE, &setup_table::TABLE],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &[]
    }
    fn particle_steps(&self, params: &pipeline::Params) -> Option<f64> {
        // compaction at the largest rate, a few relaxation windows, the test
        let s = setup(params).ok()?;
        let compaction = (1.0 / s.p.gas_fraction).ln() / (s.compaction_rate * s.dt);
        let relax = 10.0 * s.p.relax_window as f64;
        let test = (s.steps_per_output * s.outputs) as f64;
        Some(s.n as f64 * (compaction + relax + test))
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
    let mut w = build(s, ctx.seed);
    let prep = prepare(&mut w, s)?;
    (ctx.progress)(0.1);
    let lengths0 = w.cell_lengths().expect("periodic");
    let area0 = w.cell_volume().expect("periodic");
    let solid: f64 = w.radii().iter().map(|r| std::f64::consts::PI * r * r).sum();
    let z0 = 2.0 * w.touching_pairs() as f64 / s.n as f64;
    w.set_cell_control(CellControl::ConstantMean {
        axis: 0,
        rate: s.rate,
        p0: p.p0,
        response: p.servo_response,
        integral: p.servo_integral,
    })
    .map_err(dem_error)?;
    let acc = Rc::new(RefCell::new((0.0, 0u64)));
    let mut window = PWindow { acc: acc.clone() };
    let mut rec = Recorder {
        s,
        every: s.steps_per_output,
        task: ctx.task_id.to_string(),
        acc,
        lengths0,
        area0,
        solid,
        ledger0: w.energy_ledger().expect("periodic"),
        rows: Vec::with_capacity(s.outputs as usize + 1),
    };
    let steps = s.steps_per_output * s.outputs;
    let progress = |f: f64| (ctx.progress)(0.1 + 0.9 * f);
    let mut progress = progress;
    Driver::new()
        .observe(&mut window)
        .observe(&mut rec)
        .progress(&mut progress)
        .run(&mut w, Some(steps))
        .map_err(dem_error)?;
    let mut t = TableWriter::create(
        &ctx.out_dir.join(series::TABLE.file),
        series::TABLE.schema(),
        &[],
    )?;
    for row in &rec.rows {
        t.push(row)?;
    }
    t.finish()?;
    let mut st = TableWriter::create(
        &ctx.out_dir.join(setup_table::TABLE.file),
        setup_table::TABLE.schema(),
        &[],
    )?;
    st.push(&[
        Cell::U64(s.n as u64),
        Cell::F64(p.r_mean),
        Cell::F64(s.m_mean),
        Cell::F64(s.kn),
        Cell::F64(s.dt),
        Cell::F64(p.p0),
        Cell::F64(s.rate),
        Cell::F64(area0),
        Cell::F64(solid / area0),
        Cell::F64(z0),
        Cell::F64(prep.relax_ke),
        Cell::U64(prep.steps),
        Cell::U64(steps),
    ])?;
    st.finish()?;
    Ok(())
}
