//! The stirrer section (seed 002, spec §3): the settled bed's overlaps
//! (Fig. 2A), Γ(t) (2B), Γ_max against λ and ω (2C), τ_mix against λ (2D),
//! Γ_max against the mobilized fraction (2E/F), the MSD (3B/C), the VACF
//! (3D), the power law's a and ln b against λ (4), the correlations (5A–D),
//! the quick checks and a table per run. The seed's figures are not
//! available (spec B.5): its statements are written beside ours, and drawn
//! where they are numbers.

use crate::table::{ReportTable, plus_minus, sig};
use crate::{Block, Figure, Mark, Panel, Section, SectionInput, Series};
use contract::stirrer::{overlap_profile, series, summary, vacf};
use store::Table;

/// One run of the summary.
struct Run {
    task: String,
    lambda: f64,
    omega: f64,
    d: f64,
    row: usize,
}

fn col(t: &Table, name: &str) -> Vec<f64> {
    t.f64(name).unwrap_or_else(|| vec![f64::NAN; t.rows()])
}

fn label(r: &Run) -> String {
    format!(
        "λ = {}, {} rpm, d = {} mm",
        sig(r.lambda, 3),
        sig(r.omega, 3),
        sig(1e3 * r.d, 2)
    )
}

/// The simulate task of an analyse row (`…/analyse` → `…/simulate`).
fn simulate_task(task: &str) -> String {
    task.strip_suffix("/analyse")
        .map_or(task.to_string(), |p| format!("{p}/simulate"))
}

/// Rows of a gathered table whose `run` column is `task`.
fn rows_of(t: &Table, run_col: &str, task: &str) -> Vec<usize> {
    let names = t.strings(run_col).unwrap_or(&[]);
    (0..t.rows()).filter(|&k| names[k] == task).collect()
}

/// One line per run of `y` against `x` over the rows of `t` whose
/// `run_col` is the run's `task(run)`, where y is finite.
fn per_run(
    t: &Table,
    run_col: &str,
    runs: &[Run],
    task: &dyn Fn(&Run) -> String,
    x: &[f64],
    y: &[f64],
) -> Vec<Series> {
    runs.iter()
        .map(|r| {
            let ks = rows_of(t, run_col, &task(r));
            Series::ours(
                label(r),
                ks.iter()
                    .filter(|&&k| y[k].is_finite())
                    .map(|&k| (x[k], y[k]))
                    .collect(),
                Mark::Line,
            )
        })
        .collect()
}

/// The smallest and largest finite λ of the runs.
fn lambda_range(runs: &[Run]) -> Option<(f64, f64)> {
    let lam = runs.iter().map(|r| r.lambda).filter(|l| l.is_finite());
    let lo = lam.clone().fold(f64::INFINITY, f64::min);
    let hi = lam.fold(f64::NEG_INFINITY, f64::max);
    lo.is_finite().then_some((lo, hi))
}

/// The speeds present, ascending.
fn speeds(runs: &[Run]) -> Vec<f64> {
    let mut w: Vec<f64> = runs.iter().map(|r| r.omega).collect();
    w.sort_by(f64::total_cmp);
    w.dedup();
    w
}

pub fn section(input: &SectionInput) -> Section {
    let results = &input.results;
    let mut s = Section {
        id: input.experiment.to_string(),
        title: input.decl.title.to_string(),
        provenance: results.provenance(summary::TABLE.file),
        blocks: vec![],
    };
    let sum = match results.table(&summary::TABLE) {
        Ok(t) => t,
        Err(reason) => {
            s.blocks.push(Block::Missing {
                what: "every stirrer figure and table (seed Figs 2–5)".into(),
                reason: format!("{reason}; run `repro run pipeline.yaml`"),
            });
            return s;
        }
    };
    let tasks = sum.strings(summary::RUN.name).unwrap_or(&[]).to_vec();
    let (lam, om, d) = (
        col(&sum, summary::LAMBDA.name),
        col(&sum, summary::OMEGA_RPM.name),
        col(&sum, summary::D_PARTICLE.name),
    );
    let mut runs: Vec<Run> = (0..sum.rows())
        .map(|row| Run {
            task: tasks.get(row).cloned().unwrap_or_default(),
            lambda: lam[row],
            omega: om[row],
            d: d[row],
            row,
        })
        .collect();
    runs.sort_by(|a, b| {
        (a.d, a.omega, a.lambda)
            .partial_cmp(&(b.d, b.omega, b.lambda))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    if let Some(p) = &s.provenance {
        let lines = crate::choices_used(input.decl, p);
        let young = col(&sum, summary::YOUNGS_MODULUS.name);
        let t_run = col(&sum, summary::ROTATION_TIME.name);
        s.blocks.push(Block::Text(format!(
            "{} runs of {} Hertz–Mindlin spheres lifted by a rotating single-flight helicoid screw (a triangle mesh: `screw.stl` in results/{}/) in a vertical vessel; Y = {} Pa, {} s of rotation after a step start. Γ is shown for both readings of the seed's g (spec B.4): g = 1/L_c as written cannot exceed ≈ 0.03, g = 1/d is the one that can reach the paper's Γ_max ≈ 0.7; τ_mix and the fitted a are for g = 1/d. The seed's figures are not available: its statements (spec B.5) stand beside ours. CHOICE values (ours, not the paper's; spec B.1–B.6): {}.",
            runs.len(),
            col(&sum, summary::N_P.name).first().map_or("–".into(), |n| format!("{n}")),
            input.experiment,
            young.first().map_or("–".into(), |y| sig(*y, 2)),
            t_run.first().map_or("–".into(), |t| sig(*t, 3)),
            lines.join("; ")
        )));
    }
    let all = results.table(&series::TABLE).ok();
    s.blocks.push(overlap_figure(
        results.table(&overlap_profile::TABLE).ok().as_ref(),
        &runs,
    ));
    s.blocks.push(gamma_figure(all.as_ref(), &runs));
    s.blocks.push(gamma_max_figure(&sum, &runs));
    s.blocks.push(msd_figure(all.as_ref(), &runs));
    s.blocks.push(vacf_figure(
        all.as_ref(),
        results.table(&vacf::TABLE).ok().as_ref(),
        &runs,
    ));
    s.blocks.push(power_law_figure(&sum, &runs));
    s.blocks.push(correlation_figure(&sum, &runs));
    s.blocks.push(Block::Table(checks(&sum, &runs)));
    s.blocks.push(Block::Table(run_table(&sum, &runs)));
    s
}

fn missing(what: &str, file: &str) -> Block {
    Block::Missing {
        what: what.into(),
        reason: format!("{file} missing"),
    }
}

fn overlap_figure(t: Option<&Table>, runs: &[Run]) -> Block {
    let Some(t) = t else {
        return missing(
            "the settled bed's overlaps by height (Fig. 2A)",
            overlap_profile::TABLE.file,
        );
    };
    let (h, o) = (
        col(t, overlap_profile::HEIGHT.name),
        col(t, overlap_profile::OVERLAP_MEAN.name),
    );
    let mut series: Vec<Series> = runs
        .iter()
        .map(|r| {
            let ks = rows_of(t, overlap_profile::RUN.name, &simulate_task(&r.task));
            Series::ours(
                label(r),
                ks.iter().map(|&k| (100.0 * o[k], h[k])).collect(),
                Mark::Line,
            )
        })
        .collect();
    let top = h.iter().copied().fold(0.0, f64::max);
    series.push(Series::reference(
        "seed: mean overlap well below 1 % of d",
        vec![(1.0, 0.0), (1.0, top)],
        Mark::Dashed,
    ));
    Block::Figure(Figure {
        id: "stirrer_overlap".into(),
        regenerates: "seed 002, Fig. 2A: particle overlap in the settled bed".into(),
        caption: "Mean overlap δ/d of the contacts of the settled bed (before the screw starts) by height of the contact point, in bins of one diameter. The seed shows the overlap against Young's modulus; one Y per profile here, so the check is the seed's bound of 1 %.".into(),
        panels: vec![Panel {
            title: "Overlap in the settled bed".into(),
            x_label: "mean δ/d (%)".into(),
            y_label: "height Y (m)".into(),
            series,
            ..Default::default()
        }],
    })
}

fn gamma_figure(all: Option<&Table>, runs: &[Run]) -> Block {
    let Some(t) = all else {
        return missing("Γ(t) (Fig. 2B)", series::TABLE.file);
    };
    let time = col(t, series::TIME.name);
    let panel = |name: &str, title: &str| {
        let g = col(t, name);
        Panel {
            title: title.into(),
            x_label: "t (s) since the screw's start".into(),
            y_label: "Γ".into(),
            series: per_run(t, series::RUN.name, runs, &|r| r.task.clone(), &time, &g),
            ..Default::default()
        }
    };
    Block::Figure(Figure {
        id: "stirrer_gamma".into(),
        regenerates: "seed 002, Fig. 2B: the mixing index Γ(t)".into(),
        caption: "Γ(t) = M(t)/M_max (R = 0.87) for g = 1/d and g = 1/L_c. Seed: Γ starts at 0, rises quickly and is stationary \"after a few seconds\".".into(),
        panels: vec![
            panel(series::GAMMA_D.name, "g = 1/d"),
            panel(series::GAMMA_LC.name, "g = 1/L_c (as written)"),
        ],
    })
}

/// One series per speed of `y` against `x` (points, joined in x order).
fn per_speed(runs: &[Run], x: &dyn Fn(&Run) -> f64, y: &[f64], what: &str) -> Vec<Series> {
    speeds(runs)
        .into_iter()
        .map(|w| {
            let mut pts: Vec<(f64, f64)> = runs
                .iter()
                .filter(|r| r.omega == w && y[r.row].is_finite())
                .map(|r| (x(r), y[r.row]))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            Series::ours(format!("{what}, {} rpm", sig(w, 3)), pts, Mark::LinePoints)
        })
        .collect()
}

fn gamma_max_figure(sum: &Table, runs: &[Run]) -> Block {
    let (gd, glc, tau, mob) = (
        col(sum, summary::GAMMA_MAX_D.name),
        col(sum, summary::GAMMA_MAX_LC.name),
        col(sum, summary::TAU_MIX.name),
        col(sum, summary::MOBILIZED.name),
    );
    let lam = |r: &Run| r.lambda;
    let mut gmax = per_speed(runs, &lam, &gd, "g = 1/d");
    gmax.extend(per_speed(runs, &lam, &glc, "g = 1/L_c"));
    let mut mobil: Vec<Series> = speeds(runs)
        .into_iter()
        .map(|w| {
            Series::ours(
                format!("{} rpm", sig(w, 3)),
                runs.iter()
                    .filter(|r| r.omega == w)
                    .map(|r| (mob[r.row], gd[r.row]))
                    .collect(),
                Mark::Points,
            )
        })
        .collect();
    mobil.push(Series::reference(
        "seed: Γ_max ≈ 0.7 where mobilization rises steeply (small λ)",
        vec![(0.0, 0.7), (1.0, 0.7)],
        Mark::Dashed,
    ));
    Block::Figure(Figure {
        id: "stirrer_gamma_max".into(),
        regenerates: "seed 002, Figs 2C–F: Γ_max against λ and ω, τ_mix against λ, Γ_max against the mobilized fraction".into(),
        caption: "Γ_max (mean of Γ over the plateau window) against the gap λ per speed; τ_mix of the fit Γ = a(1 − b e^{−t/τ}) (g = 1/d; absent where the plateau is not reached within the run); Γ_max against the fraction of particles that ever rose above L_c/2. Seed: Γ_max higher for higher ω and lower λ, roughly linear in both; τ_mix decreases with ω (much faster at low ω) and is non-monotonic in λ.".into(),
        panels: vec![
            Panel {
                title: "Γ_max against λ".into(),
                x_label: "λ = (D − D_s)/2d".into(),
                y_label: "Γ_max".into(),
                series: gmax,
                ..Default::default()
            },
            Panel {
                title: "τ_mix against λ (g = 1/d)".into(),
                x_label: "λ".into(),
                y_label: "τ_mix (s)".into(),
                series: per_speed(runs, &lam, &tau, "τ_mix"),
                ..Default::default()
            },
            Panel {
                title: "Γ_max against mobilization".into(),
                x_label: "mobilized fraction".into(),
                y_label: "Γ_max (g = 1/d)".into(),
                series: mobil,
                ..Default::default()
            },
        ],
    })
}

fn msd_figure(all: Option<&Table>, runs: &[Run]) -> Block {
    let Some(t) = all else {
        return missing("the MSD (Figs 3B/C)", series::TABLE.file);
    };
    let time = col(t, series::TIME.name);
    let (x, y, z) = (
        col(t, series::MSD_X.name),
        col(t, series::MSD_Y.name),
        col(t, series::MSD_Z.name),
    );
    let mut ss: Vec<Series> = runs
        .iter()
        .map(|r| {
            let ks = rows_of(t, series::RUN.name, &r.task);
            Series::ours(
                label(r),
                ks.iter()
                    .filter(|&&k| time[k] > 0.0 && x[k] + y[k] + z[k] > 0.0)
                    .map(|&k| (time[k], x[k] + y[k] + z[k]))
                    .collect(),
                Mark::Line,
            )
        })
        .collect();
    // slopes 1 and 2 through a common point, for the eye
    let anchor = runs
        .first()
        .and_then(|r| {
            rows_of(t, series::RUN.name, &r.task)
                .into_iter()
                .find(|&k| (time[k] - 0.1).abs() < 0.006)
        })
        .map(|k| (time[k], x[k] + y[k] + z[k]));
    if let Some((t0, m0)) = anchor.filter(|a| a.1 > 0.0) {
        for (a, name) in [(1.0, "slope 1 (diffusive)"), (2.0, "slope 2 (ballistic)")] {
            ss.push(Series::reference(
                name,
                vec![
                    (0.01, m0 * (0.01 / t0).powf(a)),
                    (1.0, m0 * (1.0 / t0).powf(a)),
                ],
                Mark::Dashed,
            ));
        }
    }
    Block::Figure(Figure {
        id: "stirrer_msd".into(),
        regenerates: "seed 002, Figs 3B/C: MSD against time for several ω and λ".into(),
        caption: "MSDr = Σ_α MSD_α from the screw's start (one time origin: the process is not stationary). Seed: superdiffusive (local exponent > 1, > 1.5 for MSDr), flattening before ≈ 1 s; larger at higher ω and smaller at larger λ.".into(),
        panels: vec![Panel {
            title: "MSDr".into(),
            x_label: "t (s)".into(),
            y_label: "MSDr (m²)".into(),
            x_log: true,
            y_log: true,
            series: ss,
            ..Default::default()
        }],
    })
}

fn vacf_figure(all: Option<&Table>, st: Option<&Table>, runs: &[Run]) -> Block {
    let Some(t) = all else {
        return missing("the VACF (Fig. 3D)", series::TABLE.file);
    };
    let time = col(t, series::TIME.name);
    let (cx, cy) = (col(t, series::VACF_X.name), col(t, series::VACF_Y.name));
    let paper = |c: &[f64], title: &str| Panel {
        title: title.into(),
        x_label: "t (s)".into(),
        y_label: "C(τ = t − t₀)".into(),
        series: per_run(t, series::RUN.name, runs, &|r| r.task.clone(), &time, c),
        ..Default::default()
    };
    let mut panels = vec![
        paper(&cx, "C_X, paper-like (t₀ = 0.1 s)"),
        paper(&cy, "C_Y (vertical), paper-like"),
    ];
    if let Some(st) = st {
        let (tau, sx) = (col(st, vacf::TAU.name), col(st, vacf::VACF_X.name));
        panels.push(Panel {
            title: "C_X, stationary (averaged over t₀)".into(),
            x_label: "τ (s)".into(),
            y_label: "C_X(τ)".into(),
            series: per_run(st, vacf::RUN.name, runs, &|r| r.task.clone(), &tau, &sx),
            ..Default::default()
        });
    }
    Block::Figure(Figure {
        id: "stirrer_vacf".into(),
        regenerates: "seed 002, Fig. 3D: velocity autocorrelation (d = 12 mm, 360 rpm)".into(),
        caption: "Velocity autocorrelation per axis. Seed: it drops to 0 \"in split seconds\"; the horizontal components alternate weak (anti)correlations until ≈ 3 s; the vertical has one anticorrelation dip and is flat after 2 s.".into(),
        panels,
    })
}

fn power_law_figure(sum: &Table, runs: &[Run]) -> Block {
    let (a, lnb) = (
        col(sum, summary::MSD_A.name),
        col(sum, summary::MSD_LN_B.name),
    );
    let lam = |r: &Run| r.lambda;
    let mut pa = per_speed(runs, &lam, &a, "a");
    if let Some((lo, hi)) = lambda_range(runs) {
        for y in [1.5, 2.05] {
            pa.push(Series::reference(
                format!("seed: a = {y} (bound at 180 and 360 rpm)"),
                vec![(lo, y), (hi.max(lo + 1e-3), y)],
                Mark::Dashed,
            ));
        }
    }
    Block::Figure(Figure {
        id: "stirrer_power_law".into(),
        regenerates: "seed 002, Fig. 4: the exponent a and ln b of MSDr = b t^a against λ".into(),
        caption: "The power law MSDr = b t^a fitted on the spec's window (first frame to the earlier of 1 s or where the local slope drops below 1). Seed: a decreases with λ and tends to 2 (ballistic) as λ → 1; ln b decreases linearly with λ and increases with ω.".into(),
        panels: vec![
            Panel {
                title: "exponent a".into(),
                x_label: "λ".into(),
                y_label: "a".into(),
                series: pa,
                ..Default::default()
            },
            Panel {
                title: "prefactor".into(),
                x_label: "λ".into(),
                y_label: "ln b".into(),
                series: per_speed(runs, &lam, &lnb, "ln b"),
                ..Default::default()
            },
        ],
    })
}

/// Pearson's r of the finite pairs (None below 3 pairs or with no spread).
fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in &pts {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

fn correlation_figure(sum: &Table, runs: &[Run]) -> Block {
    let (g, lnb, ke, td) = (
        col(sum, summary::GAMMA_MAX_D.name),
        col(sum, summary::MSD_LN_B.name),
        col(sum, summary::KE_MEAN.name),
        col(sum, summary::TAU_DECORR.name),
    );
    let lnke: Vec<f64> = ke.iter().map(|k| k.ln()).collect();
    let scatter = |x: &[f64], y: &[f64]| -> Vec<Series> {
        speeds(runs)
            .into_iter()
            .map(|w| {
                Series::ours(
                    format!("{} rpm", sig(w, 3)),
                    runs.iter()
                        .filter(|r| r.omega == w)
                        .map(|r| (x[r.row], y[r.row]))
                        .collect(),
                    Mark::Points,
                )
            })
            .collect()
    };
    let r_text = |x: &[f64], y: &[f64]| {
        pearson(x, y).map_or("r: –".into(), |r| format!("r = {}", sig(r, 2)))
    };
    let lam: Vec<f64> = (0..sum.rows())
        .map(|k| {
            runs.iter()
                .find(|r| r.row == k)
                .map_or(f64::NAN, |r| r.lambda)
        })
        .collect();
    let mut tds = scatter(&lam, &td);
    for (lo, hi, what) in [(0.1, 0.25, "180/360 rpm"), (0.45, 1.0, "36 rpm")] {
        if let Some((l, h)) = lambda_range(runs) {
            for y in [lo, hi] {
                tds.push(Series::reference(
                    format!("seed range, {what}: {lo}–{hi} s"),
                    vec![(l, y), (h.max(l + 1e-3), y)],
                    Mark::Dashed,
                ));
            }
        }
    }
    Block::Figure(Figure {
        id: "stirrer_correlations".into(),
        regenerates: "seed 002, Fig. 5A–D: Γ_max against ln b and ln E_kin, ln E_kin against ln b, τ_decorr against λ".into(),
        caption: "Correlations over the runs (g = 1/d; E_kin the mean total kinetic energy, translational + rotational, over the stationary window). Seed: Γ_max linear in ln b (5A) and in ln E_kin (5B), ln E_kin linear in ln b (5C); τ_decorr without a systematic λ dependence (5D), 0.1–0.25 s at 180 and 360 rpm and 0.45–1 s at 36 rpm.".into(),
        panels: vec![
            Panel {
                title: format!("5A: Γ_max against ln b ({})", r_text(&lnb, &g)),
                x_label: "ln b".into(),
                y_label: "Γ_max".into(),
                series: scatter(&lnb, &g),
                ..Default::default()
            },
            Panel {
                title: format!("5B: Γ_max against ln E_kin ({})", r_text(&lnke, &g)),
                x_label: "ln E_kin (J)".into(),
                y_label: "Γ_max".into(),
                series: scatter(&lnke, &g),
                ..Default::default()
            },
            Panel {
                title: format!("5C: ln E_kin against ln b ({})", r_text(&lnb, &lnke)),
                x_label: "ln b".into(),
                y_label: "ln E_kin (J)".into(),
                series: scatter(&lnb, &lnke),
                ..Default::default()
            },
            Panel {
                title: "5D: τ_decorr against λ".into(),
                x_label: "λ".into(),
                y_label: "τ_decorr (s)".into(),
                series: tds,
                ..Default::default()
            },
        ],
    })
}

fn checks(sum: &Table, runs: &[Run]) -> ReportTable {
    let g = |c: &str| col(sum, c);
    let (gd, a, td, tau, mob) = (
        g(summary::GAMMA_MAX_D.name),
        g(summary::MSD_A.name),
        g(summary::TAU_DECORR.name),
        g(summary::TAU_MIX.name),
        g(summary::MOBILIZED.name),
    );
    let (ov, ovmax, lnb, ke) = (
        g(summary::OVERLAP_MEAN.name),
        g(summary::OVERLAP_MAX.name),
        g(summary::MSD_LN_B.name),
        g(summary::KE_MEAN.name),
    );
    let mut rows = vec![];
    let mut check = |name: &str, found: String, ok: Option<bool>| {
        rows.push(vec![name.to_string(), found, crate::verdict(ok)])
    };
    let ws = speeds(runs);
    let (w_lo, w_hi) = (ws.first().copied(), ws.last().copied());
    let at = |lambda: f64, w: f64| {
        runs.iter()
            .find(|r| (r.lambda - lambda).abs() < 1e-6 && r.omega == w)
            .map(|r| r.row)
    };
    let mut lambdas: Vec<f64> = runs.iter().map(|r| r.lambda).collect();
    lambdas.sort_by(f64::total_cmp);
    lambdas.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    // the same comparison at every λ (or every ω), "–" where a pair is missing
    let pairs =
        |f: &dyn Fn(f64) -> Option<(usize, usize)>, keys: &[f64]| -> Vec<(f64, usize, usize)> {
            keys.iter()
                .filter_map(|&k| f(k).map(|(x, y)| (k, x, y)))
                .collect()
        };
    let speed_pairs = match (w_lo, w_hi) {
        (Some(lo), Some(hi)) if hi > lo => pairs(&|l| Some((at(l, hi)?, at(l, lo)?)), &lambdas),
        _ => vec![],
    };
    let gap_pairs = match (lambdas.first(), lambdas.last(), w_hi) {
        (Some(&l0), Some(&l1), Some(w)) if l1 > l0 => vec![(w, at(l0, w), at(l1, w))]
            .into_iter()
            .filter_map(|(w, x, y)| Some((w, x?, y?)))
            .collect(),
        _ => vec![],
    };
    let list = |ps: &[(f64, usize, usize)], v: &[f64], key: &str| {
        ps.iter()
            .map(|(k, x, y)| {
                format!(
                    "{key} {}: {} vs {}",
                    sig(*k, 3),
                    sig(v[*x], 3),
                    sig(v[*y], 3)
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    let all = |ps: &[(f64, usize, usize)], v: &[f64]| {
        (!ps.is_empty()).then(|| ps.iter().all(|(_, x, y)| v[*x] > v[*y]))
    };
    check(
        "Γ_max(highest ω) > Γ_max(lowest ω) at each λ (g = 1/d)",
        list(&speed_pairs, &gd, "λ"),
        all(&speed_pairs, &gd),
    );
    check(
        "Γ_max(smallest λ) > Γ_max(largest λ) at the highest ω",
        list(&gap_pairs, &gd, "rpm"),
        all(&gap_pairs, &gd),
    );
    let fast: Vec<&Run> = runs
        .iter()
        .filter(|r| Some(r.omega) == w_hi && r.omega >= 180.0)
        .collect();
    check(
        "MSD exponent a > 1.5 at 360 rpm",
        fast.iter()
            .map(|r| format!("λ {}: {}", sig(r.lambda, 3), sig(a[r.row], 3)))
            .collect::<Vec<_>>()
            .join("; "),
        (!fast.is_empty()).then(|| fast.iter().all(|r| a[r.row] > 1.5)),
    );
    check(
        "a(smallest λ) > a(largest λ) at the highest ω",
        list(&gap_pairs, &a, "rpm"),
        all(&gap_pairs, &a),
    );
    let decorr: Vec<(f64, usize, usize)> =
        speed_pairs.iter().map(|&(l, hi, lo)| (l, lo, hi)).collect();
    check(
        "τ_decorr(lowest ω) > τ_decorr(highest ω) at each λ",
        list(&decorr, &td, "λ"),
        all(&decorr, &td),
    );
    let fast_tau: Vec<&Run> = runs.iter().filter(|r| Some(r.omega) == w_hi).collect();
    check(
        "τ_mix found (the plateau reached within the run) at the highest ω",
        fast_tau
            .iter()
            .map(|r| format!("λ {}: {} s", sig(r.lambda, 3), sig(tau[r.row], 3)))
            .collect::<Vec<_>>()
            .join("; "),
        (!fast_tau.is_empty()).then(|| fast_tau.iter().all(|r| tau[r.row].is_finite())),
    );
    // τ_mix(36) > τ_mix(180) ≥ τ_mix(360) needs all three speeds
    let three = [36.0, 180.0, 360.0];
    let trip: Vec<(f64, usize, usize, usize)> = lambdas
        .iter()
        .filter_map(|&l| Some((l, at(l, three[0])?, at(l, three[1])?, at(l, three[2])?)))
        .collect();
    check(
        "τ_mix(36 rpm) > τ_mix(180) ≥ τ_mix(360) at each λ",
        trip.iter()
            .map(|(l, x, y, z)| {
                format!(
                    "λ {}: {}, {}, {} s",
                    sig(*l, 3),
                    sig(tau[*x], 3),
                    sig(tau[*y], 3),
                    sig(tau[*z], 3)
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        (!trip.is_empty()).then(|| {
            trip.iter()
                .all(|(_, x, y, z)| tau[*x] > tau[*y] && tau[*y] >= tau[*z])
        }),
    );
    let worst = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
    };
    let w = worst(&ov);
    check(
        "mean overlap in the settled bed < 1 % of d (seed: well below 1 %)",
        w.map_or("–".into(), |w| format!("largest {} %", sig(100.0 * w, 3))),
        w.map(|w| w < 0.01),
    );
    let w = worst(&ovmax);
    check(
        "largest overlap during the rotation < 5 % of d",
        w.map_or("–".into(), |w| format!("largest {} %", sig(100.0 * w, 3))),
        w.map(|w| w < 0.05),
    );
    let lifting: Vec<&Run> = runs.iter().filter(|r| r.omega >= 180.0).collect();
    check(
        "particles lifted above L_c/2 (mobilized > 0) at 180 rpm and above",
        lifting
            .iter()
            .map(|r| {
                format!(
                    "λ {}, {} rpm: {}",
                    sig(r.lambda, 3),
                    sig(r.omega, 3),
                    sig(mob[r.row], 3)
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        (!lifting.is_empty()).then(|| lifting.iter().all(|r| mob[r.row] > 0.0)),
    );
    let lnke: Vec<f64> = ke.iter().map(|k| k.ln()).collect();
    for (name, x, y) in [
        ("Γ_max linear in ln b: Pearson r > 0.7 (Fig. 5A)", &lnb, &gd),
        (
            "Γ_max linear in ln E_kin: Pearson r > 0.7 (Fig. 5B)",
            &lnke,
            &gd,
        ),
    ] {
        // r of fewer than 6 runs is not a test of linearity
        let r = (runs.len() >= 6).then(|| pearson(x, y)).flatten();
        check(
            name,
            pearson(x, y).map_or("–".into(), |r| {
                format!("r = {} over {} runs", sig(r, 3), runs.len())
            }),
            r.map(|r| r > 0.7),
        );
    }
    ReportTable {
        id: "stirrer_checks".into(),
        caption: "Checks of the profile (spec §6.3 \"Stirrer\") and of the seed's statements (spec B.5) that its runs can make; \"not testable\" where the profile lacks the runs a comparison needs.".into(),
        header: vec!["check".into(), "found".into(), "verdict".into()],
        rows,
        note: None,
    }
}

fn run_table(sum: &Table, runs: &[Run]) -> ReportTable {
    let g = |c: &str| col(sum, c);
    let (glc, gd, fa, fae, tau, taue) = (
        g(summary::GAMMA_MAX_LC.name),
        g(summary::GAMMA_MAX_D.name),
        g(summary::GAMMA_FIT_A.name),
        g(summary::GAMMA_FIT_A_STDERR.name),
        g(summary::TAU_MIX.name),
        g(summary::TAU_MIX_STDERR.name),
    );
    let (mob, a, lnb, td, tds, ke, ov) = (
        g(summary::MOBILIZED.name),
        g(summary::MSD_A.name),
        g(summary::MSD_LN_B.name),
        g(summary::TAU_DECORR.name),
        g(summary::TAU_DECORR_STATIONARY.name),
        g(summary::KE_MEAN.name),
        g(summary::OVERLAP_MEAN.name),
    );
    ReportTable {
        id: "stirrer_runs".into(),
        caption: "One row per run (results/…/summary.parquet). Γ_max is the plateau mean; a and τ_mix from the fit with standard errors (g = 1/d); τ_mix is – where the plateau is not reached within the run.".into(),
        header: [
            "d (mm)", "λ", "ω (rpm)", "Γ_max (1/L_c)", "Γ_max (1/d)", "a (fit)", "τ_mix (s)",
            "mobilized", "MSD a", "ln b", "τ_decorr (s)", "τ_decorr stat. (s)", "E_kin (J)",
            "δ/d settled (%)",
        ]
        .map(String::from)
        .to_vec(),
        rows: runs
            .iter()
            .map(|r| {
                let k = r.row;
                vec![
                    sig(1e3 * r.d, 2),
                    sig(r.lambda, 3),
                    sig(r.omega, 3),
                    sig(glc[k], 3),
                    sig(gd[k], 3),
                    plus_minus(fa[k], fae[k]),
                    if tau[k].is_finite() {
                        plus_minus(tau[k], taue[k])
                    } else {
                        "–".into()
                    },
                    sig(mob[k], 3),
                    sig(a[k], 3),
                    sig(lnb[k], 3),
                    sig(td[k], 3),
                    sig(tds[k], 3),
                    sig(ke[k], 3),
                    sig(100.0 * ov[k], 2),
                ]
            })
            .collect(),
        note: None,
    }
}
