//! The stirrer's analyse stage (spec §3 B.4): from one run's frames, Γ(t)
//! for g = 1/L_c and g = 1/d with the saturation fit (τ_mix, Γ_max), the
//! mobilized fraction, the MSD per axis with the power law of MSDr, the
//! paper-like and stationary VACF with τ_decorr, the mean kinetic energy
//! and the overlaps; one summary row (`run.parquet`), the series and the
//! stationary VACF.

use super::StirrerParams;
use analysis::stirrer::{
    MixingIndex, first_zero, fit_saturation, msd_axes, msd_power_law, vacf, vacf_stationary,
};
use contract::stirrer::{RUN_ROW, frame_stats, series, setup, vacf as vacf_table};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::frames::frame;
use store::{Cell, Table, TableWriter, read_table};

pub struct Analyse;

fn failed(e: impl std::fmt::Display) -> StageError {
    StageError::Failed(e.to_string())
}

fn input<'a>(ctx: &'a StageContext, name: &str) -> Result<&'a pipeline::Input, StageError> {
    ctx.inputs
        .iter()
        .find(|i| i.name == name)
        .ok_or_else(|| failed(format!("no input {name}")))
}

fn column(t: &Table, name: &str, file: &str) -> Result<Vec<f64>, StageError> {
    t.f64(name)
        .ok_or_else(|| failed(format!("{file}: no column {name}")))
}

/// The frames of one run: times, and per frame positions and velocities in
/// id order.
pub(crate) struct Frames {
    pub time: Vec<f64>,
    pub x: Vec<Vec<[f64; 3]>>,
    pub v: Vec<Vec<[f64; 3]>>,
}

pub(crate) fn read_frames(t: &Table, n: usize) -> Result<Frames, StageError> {
    let f = store::frames::FRAMES_FILE;
    let c = |col: store::Column| column(t, col.name, f);
    let (time, id) = (c(frame::TIME)?, c(frame::ID)?);
    let (x, y, z) = (c(frame::X)?, c(frame::Y)?, c(frame::Z)?);
    let (vx, vy, vz) = (c(frame::VX)?, c(frame::VY)?, c(frame::VZ)?);
    if n == 0 || time.len() % n != 0 {
        return Err(failed(format!(
            "{f}: {} rows are not whole frames of {n} particles",
            time.len()
        )));
    }
    let frames = time.len() / n;
    let mut out = Frames {
        time: Vec::with_capacity(frames),
        x: Vec::with_capacity(frames),
        v: Vec::with_capacity(frames),
    };
    for k in 0..frames {
        let rows = k * n..(k + 1) * n;
        if rows.clone().enumerate().any(|(i, r)| id[r] != i as f64) {
            return Err(failed(format!(
                "{f}: frame {k} does not hold the particles 0..{n} in id order"
            )));
        }
        out.time.push(time[k * n]);
        out.x
            .push(rows.clone().map(|r| [x[r], y[r], z[r]]).collect());
        out.v.push(rows.map(|r| [vx[r], vy[r], vz[r]]).collect());
    }
    Ok(out)
}

/// Mean of `y` where `t ≥ from` (NaN if none).
fn mean_from(t: &[f64], y: &[f64], from: f64) -> f64 {
    let v: Vec<f64> = t
        .iter()
        .zip(y)
        .filter(|(t, y)| **t >= from - 1e-9 && y.is_finite())
        .map(|(_, y)| *y)
        .collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Γ(t) on every `every`-th frame (NaN between) for g.
fn gamma_series(fr: &Frames, r_base: f64, g: f64, every: usize) -> Vec<f64> {
    let m = MixingIndex::new(&fr.x[0], r_base, g);
    (0..fr.time.len())
        .map(|k| {
            if k % every == 0 || k + 1 == fr.time.len() {
                m.gamma(&fr.x[k])
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// The saturation fit over the frames where Γ was computed: (a, a's
/// standard error, b, τ, τ's standard error), NaN when it fails.
fn saturation(t: &[f64], gamma: &[f64], dt_frame: f64, t_run: f64) -> [f64; 5] {
    let (tt, gg): (Vec<f64>, Vec<f64>) = t
        .iter()
        .zip(gamma)
        .filter(|(_, g)| g.is_finite())
        .map(|(t, g)| (*t, *g))
        .unzip();
    match fit_saturation(&tt, &gg, 0.1 * dt_frame, 10.0 * t_run) {
        Ok(f) => [f.a, f.a_stderr, f.b, f.tau, f.tau_stderr],
        Err(_) => [f64::NAN; 5],
    }
}

impl Stage for Analyse {
    fn kind(&self) -> &'static str {
        "stirrer.analyse"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["stirrer/analyse.rs", "stirrer/params.rs"],
            &[crate::crate_code!(analysis), crate::crate_code!(store)],
            &[
                &setup::TABLE,
                &frame_stats::TABLE,
                &series::TABLE,
                &vacf_table::TABLE,
                &RUN_ROW,
            ],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &["simulate"]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let p = StirrerParams::read(ctx.params)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(ctx.threads.max(1))
            .build()
            .map_err(failed)?;
        pool.install(|| analyse(ctx, &p))
    }
}

fn analyse(ctx: &StageContext, p: &StirrerParams) -> Result<(), StageError> {
    let st = read_table(&input(ctx, setup::TABLE.file)?.path)?;
    let one = |c: store::Column| -> Result<f64, StageError> {
        column(&st, c.name, setup::TABLE.file)?
            .first()
            .copied()
            .ok_or_else(|| failed(format!("{}: empty", setup::TABLE.file)))
    };
    let n = one(setup::N_P)? as usize;
    let (d, big_d, lambda, l_c) = (
        one(setup::D_PARTICLE)?,
        one(setup::D_VESSEL)?,
        one(setup::LAMBDA)?,
        one(setup::L_C)?,
    );
    let overlap_settled = one(setup::OVERLAP_MEAN)?;
    let settled_ke = one(setup::SETTLED_KE)? / (n as f64 * one(setup::MASS)? * p.g * d);
    let fr = read_frames(
        &read_table(&input(ctx, store::frames::FRAMES_FILE)?.path)?,
        n,
    )?;
    let stats = read_table(&input(ctx, frame_stats::TABLE.file)?.path)?;
    let ke = column(&stats, frame_stats::KE.name, frame_stats::TABLE.file)?;
    let omax = column(
        &stats,
        frame_stats::OVERLAP_MAX.name,
        frame_stats::TABLE.file,
    )?;
    let frames = fr.time.len();
    if frames < 4 || ke.len() != frames {
        return Err(failed(format!(
            "{frames} frames and {} frame statistics: too few, or not one per frame",
            ke.len()
        )));
    }
    let t = &fr.time;
    let t_run = t[frames - 1];
    let dt_frame = t[1] - t[0];
    (ctx.progress)(0.05);
    // Γ for both readings of g
    let every = (p.gamma_every_frames as usize).max(1);
    let g_lc = gamma_series(&fr, p.gamma_base, 1.0 / l_c, every);
    (ctx.progress)(0.45);
    let g_d = gamma_series(&fr, p.gamma_base, 1.0 / d, every);
    (ctx.progress)(0.85);
    let fit_d = saturation(t, &g_d, dt_frame, t_run);
    let fit_lc = saturation(t, &g_lc, dt_frame, t_run);
    let plateau = |tau: f64| {
        if tau.is_finite() && tau <= p.tau_mix_max_fraction * p.rotation_time {
            tau
        } else {
            f64::NAN
        }
    };
    // mobilized: above the height at any frame of the rotation
    let h = p.mobilized_height_over_Lc * l_c;
    let mut ever = vec![false; n];
    let mut above = Vec::with_capacity(frames);
    for x in &fr.x {
        let mut c = 0;
        for (e, xi) in ever.iter_mut().zip(x) {
            if xi[1] > h {
                *e = true;
                c += 1;
            }
        }
        above.push(c as f64 / n as f64);
    }
    let mobilized = ever.iter().filter(|&&e| e).count() as f64 / n as f64;
    // MSD from the screw's start, and the power law of MSDr
    let msd: Vec<[f64; 3]> = fr.x.iter().map(|x| msd_axes(&fr.x[0], x)).collect();
    let msdr: Vec<f64> = msd.iter().map(|m| m[0] + m[1] + m[2]).collect();
    let (msd_a, msd_ln_b, msd_to) =
        msd_power_law(t, &msdr, p.msd_fit_max).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    // VACF: paper-like from t₀, and stationary over the origins' window
    let frame_of = |time: f64| ((time / dt_frame).round() as usize).min(frames - 1);
    let k0 = frame_of(p.vacf_t0);
    let paper: Vec<[f64; 3]> = (0..frames)
        .map(|k| {
            if k >= k0 {
                vacf(&fr.v[k0], &fr.v[k])
            } else {
                [f64::NAN; 3]
            }
        })
        .collect();
    let lags: Vec<f64> = (k0..frames).map(|k| t[k] - t[k0]).collect();
    let cx: Vec<f64> = paper[k0..].iter().map(|c| c[0]).collect();
    let tau_decorr = first_zero(&lags, &cx).unwrap_or(f64::NAN);
    let from = frame_of(p.vacf_stationary_from);
    let to = frame_of(p.vacf_stationary_to.min(t_run));
    let max_lag = (p.vacf_max_lag / dt_frame).round() as usize;
    let stationary = vacf_stationary(&fr.v, from..to + 1, max_lag);
    let st_lags: Vec<f64> = (0..stationary.len()).map(|k| k as f64 * dt_frame).collect();
    let st_x: Vec<f64> = stationary.iter().map(|c| c[0]).collect();
    let tau_decorr_st = first_zero(&st_lags, &st_x).unwrap_or(f64::NAN);
    let ke_mean = mean_from(t, &ke, p.ke_from);
    let overlap_max = omax.iter().copied().fold(0.0, f64::max);
    // the series
    let run = ctx.task_id.to_string();
    let mut w = TableWriter::create(
        &ctx.out_dir.join(series::TABLE.file),
        series::TABLE.schema(),
        &[],
    )?;
    for k in 0..frames {
        w.push(&[
            Cell::Str(run.clone()),
            Cell::F64(t[k]),
            Cell::F64(g_lc[k]),
            Cell::F64(g_d[k]),
            Cell::F64(msd[k][0]),
            Cell::F64(msd[k][1]),
            Cell::F64(msd[k][2]),
            Cell::F64(paper[k][0]),
            Cell::F64(paper[k][1]),
            Cell::F64(paper[k][2]),
            Cell::F64(ke[k]),
            Cell::F64(above[k]),
        ])?;
    }
    w.finish()?;
    let mut w = TableWriter::create(
        &ctx.out_dir.join(vacf_table::TABLE.file),
        vacf_table::TABLE.schema(),
        &[],
    )?;
    for (k, c) in stationary.iter().enumerate() {
        w.push(&[
            Cell::Str(run.clone()),
            Cell::F64(st_lags[k]),
            Cell::F64(c[0]),
            Cell::F64(c[1]),
            Cell::F64(c[2]),
        ])?;
    }
    w.finish()?;
    let mut w = TableWriter::create(&ctx.out_dir.join(RUN_ROW.file), RUN_ROW.schema(), &[])?;
    w.push(&[
        Cell::Str(run),
        Cell::F64(d),
        Cell::F64(big_d),
        Cell::F64(lambda),
        Cell::F64(p.omega_rpm),
        Cell::U64(n as u64),
        Cell::U64(ctx.seed),
        Cell::F64(p.youngs_modulus),
        Cell::F64(p.rotation_time),
        Cell::F64(mean_from(t, &g_lc, p.plateau_from)),
        Cell::F64(mean_from(t, &g_d, p.plateau_from)),
        Cell::F64(fit_d[0]),
        Cell::F64(fit_d[1]),
        Cell::F64(fit_d[2]),
        Cell::F64(plateau(fit_d[3])),
        Cell::F64(if plateau(fit_d[3]).is_finite() {
            fit_d[4]
        } else {
            f64::NAN
        }),
        Cell::F64(fit_d[3]),
        Cell::F64(fit_lc[0]),
        Cell::F64(plateau(fit_lc[3])),
        Cell::F64(mobilized),
        Cell::F64(msd_a),
        Cell::F64(msd_ln_b),
        Cell::F64(msd_to),
        Cell::F64(tau_decorr),
        Cell::F64(tau_decorr_st),
        Cell::F64(ke_mean),
        Cell::F64(overlap_settled),
        Cell::F64(settled_ke),
        Cell::F64(overlap_max),
        Cell::F64(p.plateau_from),
    ])?;
    w.finish()?;
    (ctx.progress)(1.0);
    Ok(())
}
