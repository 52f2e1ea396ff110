//! Finnie, Kruyt et al. 2005 (rotary kiln): Figs. 4–10, Tables 1–2 and the
//! D* exponent, from `results/<experiment>/*.parquet` of an experiment of the
//! `rotary_kiln` study (tables: `contract::kiln`). Reference values: spec §2 A.6.

use crate::table::{ReportTable, plus_minus, sig};
use crate::{Arrows, Band, Block, Figure, Mark, Panel, Results, Section, SectionInput, Series};
use contract::kiln::{
    exponent, profiles, profiles_all, series, series_all, setup, setup_all, summary,
    velocity_field, velocity_field_all,
};
use std::collections::BTreeMap;
use store::Table;

mod paper;

use paper::{LITERATURE, PAPER, paper_regime, regimes_agree};

/// One run of the summary table.
#[derive(Clone, Debug)]
struct Run {
    task: String,
    dim: u64,
    fr: f64,
    j: f64,
    /// The drum speed simulate recorded (rad/s; NaN when not recorded).
    omega: f64,
    v: BTreeMap<String, f64>,
    regime: String,
}

impl Run {
    fn get(&self, k: &str) -> f64 {
        self.v.get(k).copied().unwrap_or(f64::NAN)
    }
    fn label(&self) -> String {
        format!("Fr {:.2}, J {:.0} %", self.fr, self.j * 100.0)
    }
}

/// The run part of a task id (`kiln/dim=3,Fr=1.00/analyse` → `kiln/dim=3,Fr=1.00`).
fn run_of(task: &str) -> &str {
    task.rsplit_once('/').map_or(task, |(run, _)| run)
}

fn runs(t: &Table, setup: Option<&Table>) -> Vec<Run> {
    let mut omega_of = BTreeMap::new();
    if let Some(st) = setup {
        if let (Some(tasks), Some(om)) = (st.strings(summary::TASK.name), st.f64(setup::OMEGA.name)) {
            for (task, o) in tasks.iter().zip(om) {
                omega_of.insert(run_of(task).to_string(), o);
            }
        }
    }
    let tasks = t.strings(summary::TASK.name).map(|s| s.to_vec()).unwrap_or_default();
    let regimes = t.strings(summary::REGIME.name).map(|s| s.to_vec()).unwrap_or_default();
    let mut cols = BTreeMap::new();
    for name in &t.order {
        if let Some(v) = t.f64(name) {
            cols.insert(name.clone(), v);
        }
    }
    let mut out: Vec<Run> = (0..t.rows())
        .map(|k| Run {
            task: tasks.get(k).cloned().unwrap_or_default(),
            dim: cols.get(summary::DIM.name).map_or(0, |c| c[k] as u64),
            fr: cols.get(summary::FR.name).map_or(f64::NAN, |c| c[k]),
            j: cols.get(summary::J.name).map_or(f64::NAN, |c| c[k]),
            omega: tasks
                .get(k)
                .and_then(|t| omega_of.get(run_of(t)).copied())
                .unwrap_or(f64::NAN),
            v: cols.iter().map(|(n, c)| (n.clone(), c[k])).collect(),
            regime: regimes.get(k).cloned().unwrap_or_default(),
        })
        .collect();
    out.sort_by(|a, b| {
        (b.dim, a.j, a.fr)
            .partial_cmp(&(a.dim, b.j, b.fr))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    out
}

/// Rows of a gathered table (task column first) grouped by task.
fn by_task(t: &Table) -> BTreeMap<String, Vec<usize>> {
    let mut m: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    if let Some(tasks) = t.strings(summary::TASK.name) {
        for (k, id) in tasks.iter().enumerate() {
            m.entry(id.clone()).or_default().push(k);
        }
    }
    m
}

fn col(t: &Table, c: &str) -> Vec<f64> {
    t.f64(c).unwrap_or_else(|| vec![f64::NAN; t.rows()])
}

/// The run the paper's single-condition figures use (Fr = 1, J = 30 %), else the first.
fn reference_run(runs: &[Run], dim: u64) -> Option<&Run> {
    let of_dim: Vec<&Run> = runs.iter().filter(|r| r.dim == dim).collect();
    of_dim
        .iter()
        .find(|r| (r.fr - 1.0).abs() < 1e-9 && (r.j - 0.3).abs() < 1e-9)
        .or(of_dim.first())
        .copied()
}

fn dim_name(dim: u64) -> &'static str {
    if dim == 3 { "3D" } else { "2D" }
}

pub fn section(input: &SectionInput) -> Section {
    let results = &input.results;
    let mut s = Section {
        id: input.experiment.to_string(),
        title: input.decl.title.to_string(),
        provenance: results.provenance(summary::TABLE.file),
        blocks: vec![],
    };
    let summary = match results.table(summary::TABLE.file) {
        Ok(t) => t,
        Err(reason) => {
            s.blocks.push(Block::Missing {
                what: "every kiln figure and table (Figs. 4–10, Tables 1–2, the D* exponent)"
                    .into(),
                reason: format!("{reason}; run `repro run pipeline.yaml`"),
            });
            return s;
        }
    };
    let runs = runs(&summary, results.table(setup_all::TABLE.file).ok().as_ref());
    if let Some(p) = &s.provenance {
        // every CHOICE the study declares, with the value the results used
        let lines: Vec<String> = input
            .decl
            .params
            .iter()
            .filter(|d| d.origin == contract::Origin::Choice)
            .filter_map(|d| {
                p.parameters
                    .iter()
                    .find(|(n, _)| n == d.name)
                    .map(|(_, v)| format!("{} ({}) = {v}", d.description, d.name))
            })
            .collect();
        s.blocks.push(Block::Text(format!(
            "{} runs ({} in 3D, {} in 2D). CHOICE values (ours, not the paper's; spec A.7): {}; end walls co-rotate with the drum; rotation starts as a step at n = 0. 2D runs are spheres restricted to the transverse plane (spec A.4 CHOICE; the grid uses disk-area fractions). Grid-dependent quantities (M, S) use the slice/grid spacing above.",
            runs.len(),
            runs.iter().filter(|r| r.dim == 3).count(),
            runs.iter().filter(|r| r.dim == 2).count(),
            lines.join("; ")
        )));
    }
    s.blocks.extend(velocity_figures(results, &runs));
    s.blocks.push(mean_c_figure(results, &runs));
    s.blocks.push(profile_figure(results, &runs));
    s.blocks.push(d_figure(&runs));
    s.blocks.extend(exponent_blocks(results, &runs));
    s.blocks.push(m_figure(results, &runs));
    for dim in [3, 2] {
        s.blocks.push(s_figure(&runs, dim));
    }
    for dim in [3, 2] {
        s.blocks.push(Block::Table(regime_table(&runs, dim)));
    }
    s.blocks.push(Block::Table(fit_table(&runs)));
    let (checks, notes) = trend_checks(results, &runs);
    s.blocks.push(Block::Table(checks));
    s.blocks.extend(notes.into_iter().map(Block::Text));
    // figure ids are file names: prefixed by the experiment when it is not `kiln`
    if input.experiment != "kiln" {
        for b in &mut s.blocks {
            if let Block::Figure(f) = b {
                f.id = f.id.replacen("kiln", input.experiment, 1);
            }
        }
    }
    s
}

fn missing(what: &str, reason: String) -> Block {
    Block::Missing {
        what: what.into(),
        reason,
    }
}

/// Fig. 4: time-averaged velocity vectors in the transverse section, slowest
/// and fastest drum of one filling degree (the paper: J = 40 %).
fn velocity_figures(results: &Results, runs: &[Run]) -> Vec<Block> {
    let what = "Fig. 4 (velocity fields)";
    let t = match results.table(velocity_field_all::TABLE.file) {
        Ok(t) => t,
        Err(r) => return vec![missing(what, r)],
    };
    let rows = by_task(&t);
    let (y, z, vy, vz) = (
        col(&t, velocity_field::Y_OVER_R.name),
        col(&t, velocity_field::Z_OVER_R.name),
        col(&t, velocity_field::VY_OVER_WALL.name),
        col(&t, velocity_field::VZ_OVER_WALL.name),
    );
    let mut out = vec![];
    for dim in [3u64, 2] {
        // the filling degree with the widest Fr span, J = 40 % first
        let mut js: Vec<f64> = runs.iter().filter(|r| r.dim == dim).map(|r| r.j).collect();
        js.sort_by(|a, b| b.total_cmp(a));
        js.dedup();
        let span = |j: f64| {
            let frs: Vec<f64> = runs
                .iter()
                .filter(|r| r.dim == dim && r.j == j)
                .map(|r| r.fr)
                .collect();
            frs.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - frs.iter().copied().fold(f64::INFINITY, f64::min)
        };
        let Some(j) = js
            .iter()
            .copied()
            .max_by(|a, b| span(*a).total_cmp(&span(*b)))
        else {
            out.push(missing(
                &format!("{what}, {}", dim_name(dim)),
                "no runs of this dimension".into(),
            ));
            continue;
        };
        let mut sel: Vec<&Run> = runs.iter().filter(|r| r.dim == dim && r.j == j).collect();
        sel.sort_by(|a, b| a.fr.total_cmp(&b.fr));
        let picks: Vec<&Run> = if sel.len() > 1 {
            vec![sel[0], sel[sel.len() - 1]]
        } else {
            sel
        };
        let circle: Vec<(f64, f64)> = (0..=96)
            .map(|k| {
                let a = k as f64 / 96.0 * std::f64::consts::TAU;
                (a.cos(), a.sin())
            })
            .collect();
        const SCALE: f64 = 0.15;
        let panels: Vec<Panel> = picks
            .iter()
            .map(|r| {
                let items: Vec<(f64, f64, f64, f64)> = rows
                    .get(&r.task)
                    .map(|ks| {
                        ks.iter()
                            .map(|&k| (y[k], z[k], SCALE * vy[k], SCALE * vz[k]))
                            .collect()
                    })
                    .unwrap_or_default();
                Panel {
                    title: format!("{} {} ({})", dim_name(dim), r.label(), r.regime),
                    x_label: "y / R".into(),
                    y_label: "z / R".into(),
                    x_range: Some((-1.5, 1.5)),
                    y_range: Some((-1.05, 1.05)),
                    series: vec![Series::reference("drum wall", circle.clone(), Mark::Line)],
                    arrows: vec![Arrows {
                        label: format!("ours: mean velocity, arrow {SCALE} R per ΩR"),
                        items,
                    }],
                    ..Default::default()
                }
            })
            .collect();
        out.push(Block::Figure(Figure {
            id: format!("kiln_fig4_velocity_{}", dim_name(dim).to_lowercase()),
            regenerates: format!(
                "{PAPER}, Fig. 4: velocity field in a transverse section (paper: 3D, J = 40 %, Fr = 0.25 rolling and Fr = 2.25 cataracting); here {}, J = {:.0} %",
                dim_name(dim),
                j * 100.0
            ),
            caption: "Velocity averaged over all frames after the first revolution on the M(n) grid, all axial positions projected; the drum turns counter-clockwise seen along +x.".into(),
            panels,
        }));
    }
    out
}

/// Fig. 5: ⟨c⟩(n), 3D.
fn mean_c_figure(results: &Results, runs: &[Run]) -> Block {
    let what = "Fig. 5 (⟨c⟩ vs n)";
    let t = match results.table(series_all::TABLE.file) {
        Ok(t) => t,
        Err(r) => return missing(what, r),
    };
    let rows = by_task(&t);
    let (n, c) = (col(&t, series::N.name), col(&t, series::MEAN_C.name));
    let mut series: Vec<Series> = runs
        .iter()
        .filter(|r| r.dim == 3)
        .filter_map(|r| {
            let ks = rows.get(&r.task)?;
            Some(Series::ours(
                format!("ours {}", r.label()),
                ks.iter().map(|&k| (n[k], c[k])).collect(),
                Mark::Line,
            ))
        })
        .collect();
    if series.is_empty() {
        return missing(what, format!("no 3D run in {}", results.path(series_all::TABLE.file)));
    }
    let n_max = n
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1.0);
    for (slope, lab) in [(0.025, "0.225"), (0.030, "0.220")] {
        series.push(Series::reference(
            format!("paper Fr 1, J 30 %, R/r_mean 40: 0.25 → {lab} at n = 40"),
            vec![(0.0, 0.25), (n_max, 0.25 - slope / 40.0 * n_max)],
            Mark::Dashed,
        ));
    }
    Block::Figure(Figure {
        id: "kiln_fig5_mean_c".into(),
        regenerates: format!("{PAPER}, Fig. 5: mean axial position ⟨c⟩ of the red particles vs revolutions n (3D)"),
        caption: "Slice estimator with fractional volumes (eq. 6). The paper's lines are for R/r̄ = 40: at smaller R/r̄ the slope, which is −2D/L², is steeper for the same D/r̄².".into(),
        panels: vec![Panel {
            title: "⟨c⟩(n), 3D".into(),
            x_label: "n (revolutions)".into(),
            y_label: "⟨c⟩ (–)".into(),
            series,
            ..Default::default()
        }],
    })
}

/// Fig. 6: c(x, n) against eq. (5) for one run.
fn profile_figure(results: &Results, runs: &[Run]) -> Block {
    let what = "Fig. 6 (concentration profiles vs eq. 5)";
    let t = match results.table(profiles_all::TABLE.file) {
        Ok(t) => t,
        Err(r) => return missing(what, r),
    };
    let Some(run) = reference_run(runs, 3) else {
        return missing(what, "no 3D run".into());
    };
    let rows = by_task(&t);
    let Some(ks) = rows.get(&run.task) else {
        return missing(what, format!("no profiles of {}", run.task));
    };
    let (n, x, c, th) = (
        col(&t, profiles::N.name),
        col(&t, profiles::X_OVER_L.name),
        col(&t, profiles::C.name),
        col(&t, profiles::C_THEORY.name),
    );
    let mut times: Vec<f64> = ks.iter().map(|&k| n[k]).collect();
    times.dedup();
    let mut series = vec![];
    for &tn in &times {
        let sel: Vec<usize> = ks.iter().copied().filter(|&k| n[k] == tn).collect();
        series.push(Series::ours(
            format!("ours n = {}", sig(tn, 3)),
            sel.iter().map(|&k| (x[k], c[k])).collect(),
            Mark::Points,
        ));
    }
    // one legend entry for the four theory lines (the legend merges equal labels)
    for &tn in &times {
        let sel: Vec<usize> = ks.iter().copied().filter(|&k| n[k] == tn).collect();
        series.push(Series::reference(
            "eq. (5) with our fitted D (one line per n)",
            sel.iter().map(|&k| (x[k], th[k])).collect(),
            Mark::Line,
        ));
    }
    Block::Figure(Figure {
        id: "kiln_fig6_profiles".into(),
        regenerates: format!(
            "{PAPER}, Fig. 6: axial concentration profiles c(x, n) with eq. (5) (paper: n = 10, 20, 30, 40)"
        ),
        caption: format!(
            "{} (3D). rms(c − eq. 5) = {} over all four times (paper tolerance < 0.05). Profiles at a quarter, half, three quarters and the end of the run.",
            run.label(),
            sig(run.get(summary::PROFILE_RMS.name), 2)
        ),
        panels: vec![Panel {
            title: format!("c(x, n), 3D {}", run.label()),
            x_label: "x / L".into(),
            y_label: "c (red volume fraction)".into(),
            y_range: Some((-0.05, 1.05)),
            series,
            ..Default::default()
        }],
    })
}

fn group<'a>(runs: &'a [Run], dim: u64) -> BTreeMap<i64, Vec<&'a Run>> {
    let mut m: BTreeMap<i64, Vec<&Run>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.dim == dim) {
        m.entry((r.j * 100.0).round() as i64).or_default().push(r);
    }
    for v in m.values_mut() {
        v.sort_by(|a, b| a.fr.total_cmp(&b.fr));
    }
    m
}

/// Fig. 7: D/R² (and D/r̄²) vs Fr, 3D.
fn d_figure(runs: &[Run]) -> Block {
    let g = group(runs, 3);
    if g.is_empty() {
        return missing("Fig. 7 (D/R² vs Fr)", "no 3D run".into());
    }
    let mut a = vec![];
    let mut b = vec![];
    for (j, rs) in &g {
        a.push(Series::ours(
            format!("ours J {j} %"),
            rs.iter().map(|r| (r.fr, r.get(summary::D_OVER_R2_EQ7.name))).collect(),
            Mark::LinePoints,
        ));
        b.push(Series::ours(
            format!("ours J {j} %"),
            rs.iter().map(|r| (r.fr, r.get(summary::D_OVER_SMALL_R2.name))).collect(),
            Mark::LinePoints,
        ));
    }
    let r_over_r = runs
        .iter()
        .find(|r| r.dim == 3)
        .map_or(f64::NAN, |r| r.get(summary::R_OVER_R.name));
    Block::Figure(Figure {
        id: "kiln_fig7_diffusion".into(),
        regenerates: format!("{PAPER}, Fig. 7: D/R² vs Fr for J = 20, 30, 40 % (3D)"),
        caption: format!(
            "D from the one-parameter fit of eq. (7) (valid at any Fourier number). Our runs have R/r̄ = {}; the paper's R/r̄ = 40, so D/R² is comparable only through D/r̄² (right), which survives a change of R/r̄ if D scales with particle size. Paper: all 15 values of D/R² in (0, 2e-3].",
            sig(r_over_r, 3)
        ),
        panels: vec![
            Panel {
                title: "D/R² vs Fr, 3D".into(),
                x_label: "Fr = Ω²R/g".into(),
                y_label: "D/R² (1/rev)".into(),
                series: a,
                bands: vec![Band {
                    label: "paper: D/R² = 1.25–1.5e-3 at Fr 1, J 30 % (R/r_mean 40)".into(),
                    x: (0.93, 1.07),
                    y: (1.25e-3, 1.5e-3),
                }],
                ..Default::default()
            },
            Panel {
                title: "D/r_mean² vs Fr, 3D".into(),
                x_label: "Fr = Ω²R/g".into(),
                y_label: "D/r_mean² (1/rev)".into(),
                series: b,
                bands: vec![Band {
                    label: "paper: D/r_mean² = 2.0–2.4 at Fr 1, J 30 %".into(),
                    x: (0.93, 1.07),
                    y: (2.0, 2.4),
                }],
                ..Default::default()
            },
        ],
    })
}

fn exponent_blocks(results: &Results, runs: &[Run]) -> Vec<Block> {
    let mut out = vec![];
    let g = group(runs, 3);
    let mut series = vec![];
    let mut all = vec![];
    for (j, rs) in &g {
        // Ω as simulate recorded it
        let pts: Vec<(f64, f64)> = rs
            .iter()
            .map(|r| (r.omega, r.get(summary::D_STAR.name)))
            .filter(|(o, d)| o.is_finite() && d.is_finite() && *d > 0.0)
            .collect();
        all.extend(pts.iter().copied());
        series.push(Series::ours(format!("ours J {j} %"), pts, Mark::LinePoints));
    }
    if all.len() >= 2 {
        let gx = (all.iter().map(|p| p.0.ln()).sum::<f64>() / all.len() as f64).exp();
        let gy = (all.iter().map(|p| p.1.ln()).sum::<f64>() / all.len() as f64).exp();
        let (x0, x1) = (
            all.iter().map(|p| p.0).fold(f64::INFINITY, f64::min),
            all.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max),
        );
        for (name, beta) in &LITERATURE[1..] {
            series.push(Series::reference(
                format!("{name}: β = {beta}"),
                vec![
                    (x0, gy * (x0 / gx).powf(*beta)),
                    (x1, gy * (x1 / gx).powf(*beta)),
                ],
                Mark::Dashed,
            ));
        }
        out.push(Block::Figure(Figure {
            id: "kiln_dstar_exponent".into(),
            regenerates: format!("{PAPER}, §4.2: D* ∝ Ω^β compared with the literature exponents"),
            caption: "D* = DΩ/2π against the drum speed, log–log; the literature slopes are drawn through the geometric mean of our points (their prefactors are not comparable).".into(),
            panels: vec![Panel {
                title: "D* vs Ω, 3D".into(),
                x_label: "Ω (rad/s)".into(),
                y_label: "D* (m²/s)".into(),
                x_log: true,
                y_log: true,
                series,
                ..Default::default()
            }],
        }));
    } else {
        out.push(missing(
            "D* exponent figure",
            "fewer than two 3D runs with a finite D".into(),
        ));
    }
    let mut rows = vec![];
    match results.table(exponent::TABLE.file) {
        Ok(t) => {
            let (dim, j, pts, beta, err) = (
                col(&t, summary::DIM.name),
                col(&t, summary::J.name),
                col(&t, exponent::POINTS.name),
                col(&t, exponent::BETA.name),
                col(&t, exponent::BETA_STDERR.name),
            );
            for k in 0..t.rows() {
                rows.push(vec![
                    format!(
                        "ours, {} J {:.0} % ({} Fr values)",
                        dim_name(dim[k] as u64),
                        j[k] * 100.0,
                        pts[k]
                    ),
                    plus_minus(beta[k], err[k]),
                    if (beta[k] - 1.0).abs() <= 0.3 {
                        "within 1.0 ± 0.3 ✔".into()
                    } else {
                        "outside 1.0 ± 0.3 ✘".into()
                    },
                ]);
            }
        }
        Err(r) => out.push(missing("D* exponent table (ours)", r)),
    }
    for (name, beta) in LITERATURE {
        rows.push(vec![
            format!("reference: {name}"),
            format!("{beta}"),
            String::new(),
        ]);
    }
    out.push(Block::Table(ReportTable {
        id: "kiln-dstar-exponent".into(),
        caption:
            "Exponent β of D* ∝ Ω^β: ours (least squares on log D* vs log Ω) and the literature"
                .into(),
        header: ["source", "β", "check (quick profile: 1.0 ± 0.3)"]
            .map(String::from)
            .to_vec(),
        rows,
        note: None,
    }));
    out
}

/// Fig. 8: M(n) with the fit, Fr = 1, J = 30 % (3D and 2D).
fn m_figure(results: &Results, runs: &[Run]) -> Block {
    let what = "Fig. 8 (M vs n with fit)";
    let t = match results.table(series_all::TABLE.file) {
        Ok(t) => t,
        Err(r) => return missing(what, r),
    };
    let rows = by_task(&t);
    let (n, m, mr) = (col(&t, series::N.name), col(&t, series::M.name), col(&t, series::M_OVER_M_RANDOM.name));
    let mut panels = vec![];
    for dim in [3, 2] {
        let Some(run) = reference_run(runs, dim) else {
            continue;
        };
        let Some(ks) = rows.get(&run.task) else {
            continue;
        };
        let n_max = ks.iter().map(|&k| n[k]).fold(0.0, f64::max);
        let fit = |s: f64| -> Vec<(f64, f64)> {
            (0..=100)
                .map(|i| {
                    let x = n_max * i as f64 / 100.0;
                    (x, 1.0 - (-s * x).exp())
                })
                .collect()
        };
        panels.push(Panel {
            title: format!("M(n), {} {}", dim_name(dim), run.label()),
            x_label: "n (revolutions)".into(),
            y_label: "M (–)".into(),
            y_range: Some((0.0, 1.05)),
            series: vec![
                Series::ours(
                    "ours M",
                    ks.iter().map(|&k| (n[k], m[k])).collect(),
                    Mark::Points,
                ),
                Series::ours(
                    format!(
                        "fit 1 − exp(−S n), S = {}",
                        plus_minus(run.get(summary::S.name), run.get(summary::S_STDERR.name))
                    ),
                    fit(run.get(summary::S.name)),
                    Mark::Line,
                ),
                Series::ours(
                    "ours M / M_random",
                    ks.iter().map(|&k| (n[k], mr[k])).collect(),
                    Mark::Points,
                ),
                Series::ours(
                    format!(
                        "fit of M / M_random, S = {}",
                        plus_minus(run.get(summary::S_VS_RANDOM.name), run.get(summary::S_VS_RANDOM_STDERR.name))
                    ),
                    fit(run.get(summary::S_VS_RANDOM.name)),
                    Mark::Dashed,
                ),
            ],
            ..Default::default()
        });
    }
    if panels.is_empty() {
        return missing(what, "no run with a series".into());
    }
    Block::Figure(Figure {
        id: "kiln_fig8_mixing_index".into(),
        regenerates: format!("{PAPER}, Fig. 8: transverse mixing index M(n) with the fit M = 1 − exp(−S n) (paper: Fr = 1, J = 30 %)"),
        caption: "Entropy mixing index on the transverse grid with fractional volumes (eqs. 11–12). M_random is M of the same positions coloured at random (ours, not the paper's): with few particles per cell M cannot reach 1, and M / M_random removes that ceiling.".into(),
        panels,
    })
}

/// Figs. 9 and 10: S vs Fr per J.
fn s_figure(runs: &[Run], dim: u64) -> Block {
    let (fig, top) = if dim == 3 { (9, 0.6) } else { (10, 1.0) };
    let g = group(runs, dim);
    if g.is_empty() {
        return missing(
            &format!("Fig. {fig} (S vs Fr, {})", dim_name(dim)),
            "no runs of this dimension".into(),
        );
    }
    let mut series = vec![];
    for (j, rs) in &g {
        series.push(
            Series::ours(
                format!("ours S, J {j} %"),
                rs.iter().map(|r| (r.fr, r.get(summary::S.name))).collect(),
                Mark::LinePoints,
            )
            .with_errors(rs.iter().map(|r| r.get(summary::S_STDERR.name)).collect()),
        );
    }
    for (j, rs) in &g {
        series.push(Series::ours(
            format!("ours S of M/M_random, J {j} %"),
            rs.iter().map(|r| (r.fr, r.get(summary::S_VS_RANDOM.name))).collect(),
            Mark::Dashed,
        ));
    }
    let frs: Vec<f64> = runs.iter().filter(|r| r.dim == dim).map(|r| r.fr).collect();
    let (lo, hi) = (
        frs.iter().copied().fold(f64::INFINITY, f64::min),
        frs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    Block::Figure(Figure {
        id: format!(
            "kiln_fig{fig}_mixing_speed_{}",
            dim_name(dim).to_lowercase()
        ),
        regenerates: format!(
            "{PAPER}, Fig. {fig}: transverse mixing speed S vs Fr for J = 20, 30, 40 % ({})",
            dim_name(dim)
        ),
        caption: format!(
            "S from the argmin fit of M = 1 − exp(−S n) with its standard error; dashed: the same fit of M / M_random. The paper's S all lie in (0, {top}] (its axis) and decrease with Fr and with J{}.",
            if dim == 2 { "; S_2D > S_3D" } else { "" }
        ),
        panels: vec![Panel {
            title: format!("S vs Fr, {}", dim_name(dim)),
            x_label: "Fr = Ω²R/g".into(),
            y_label: "S (1/rev)".into(),
            series,
            bands: vec![Band {
                label: format!("paper: all S in (0, {top}]"),
                x: (lo - 0.05, hi + 0.05),
                y: (0.0, top),
            }],
            ..Default::default()
        }],
    })
}

/// Tables 1 and 2: regimes, ours beside the paper's, with the agreement count.
fn regime_table(runs: &[Run], dim: u64) -> ReportTable {
    let table = if dim == 3 { 1 } else { 2 };
    let g = group(runs, dim);
    let mut frs: Vec<f64> = runs.iter().filter(|r| r.dim == dim).map(|r| r.fr).collect();
    frs.sort_by(f64::total_cmp);
    frs.dedup();
    let (mut agree, mut total) = (0, 0);
    let rows = g
        .iter()
        .map(|(j, rs)| {
            let mut row = vec![format!("{j} %")];
            for fr in &frs {
                row.push(match rs.iter().find(|r| r.fr == *fr) {
                    Some(r) => match paper_regime(dim, r.j, r.fr) {
                        Some(p) => {
                            total += 1;
                            let ok = regimes_agree(&r.regime, p);
                            agree += ok as usize;
                            format!("{} / {} {}", r.regime, p, if ok { "✔" } else { "✘" })
                        }
                        None => format!("{} / (not in the paper)", r.regime),
                    },
                    None => "not run".into(),
                });
            }
            row
        })
        .collect();
    let mut header = vec!["J".to_string()];
    header.extend(frs.iter().map(|f| format!("Fr = {f:.2}")));
    ReportTable {
        id: format!("kiln-regimes-{}", dim_name(dim).to_lowercase()),
        caption: format!(
            "{PAPER}, Table {table}: flow regimes, {} — ours / paper",
            dim_name(dim)
        ),
        header,
        rows,
        note: Some(format!(
            "Agreement: {agree} of {total} cells run (a mixed regime matches either neighbour; paper-profile tolerance ≥ 12 of 15). Ours: automatic classifier on the airborne and co-rotating fractions (spec A.5, CHOICE thresholds in the parameters)."
        )),
    }
}

fn fit_table(runs: &[Run]) -> ReportTable {
    let header = [
        "dim",
        "Fr",
        "J",
        "N_p",
        "D/R² (eq. 8, 1/rev)",
        "D/R² (eq. 7)",
        "D/r̄²",
        "D* (m²/s)",
        "⟨c⟩ R²",
        "rms(c − eq. 5)",
        "S (1/rev)",
        "S of M/M_random",
        "M fit rms",
        "airborne (hop ≥ 2r̄)",
        "in a cataract (flight ≥ R/2)",
        "co-rotating",
        "regime",
    ]
    .map(String::from)
    .to_vec();
    let rows = runs
        .iter()
        .map(|r| {
            vec![
                dim_name(r.dim).into(),
                format!("{:.2}", r.fr),
                format!("{:.0} %", r.j * 100.0),
                format!("{}", r.get(summary::N_P.name)),
                plus_minus(r.get(summary::D_OVER_R2.name), r.get(summary::D_OVER_R2_STDERR.name)),
                sig(r.get(summary::D_OVER_R2_EQ7.name), 3),
                sig(r.get(summary::D_OVER_SMALL_R2.name), 3),
                sig(r.get(summary::D_STAR.name), 3),
                sig(r.get(summary::MEAN_C_FIT_R2.name), 4),
                sig(r.get(summary::PROFILE_RMS.name), 2),
                plus_minus(r.get(summary::S.name), r.get(summary::S_STDERR.name)),
                plus_minus(r.get(summary::S_VS_RANDOM.name), r.get(summary::S_VS_RANDOM_STDERR.name)),
                sig(r.get(summary::M_FIT_RMS.name), 2),
                format!("{:.1} %", 100.0 * r.get(summary::AIRBORNE_FRACTION.name)),
                format!("{:.2} %", 100.0 * r.get(summary::CATARACT_FRACTION.name)),
                format!("{:.1} %", 100.0 * r.get(summary::COROTATING_FRACTION.name)),
                r.regime.clone(),
            ]
        })
        .collect();
    ReportTable {
        id: "kiln-fits".into(),
        caption: "Fitted D and S per run, with standard errors and fit diagnostics (D only in 3D: the 2D runs have no axis)".into(),
        header,
        rows,
        note: None,
    }
}

/// Is `v` (ordered by x) decreasing, allowing `inversions` rises?
fn decreasing(v: &[f64], inversions: usize) -> bool {
    v.windows(2).filter(|w| w[1] >= w[0]).count() <= inversions
}

/// Range over the runs of `dim` of the mean M_random = M / (M/M_random) over
/// the second half of each run, as "a–b".
fn m_random_range(results: &Results, runs: &[Run], dim: u64) -> String {
    let Ok(t) = results.table(series_all::TABLE.file) else {
        return "–".into();
    };
    let rows = by_task(&t);
    let (n, m, mr) = (col(&t, series::N.name), col(&t, series::M.name), col(&t, series::M_OVER_M_RANDOM.name));
    let means: Vec<f64> = runs
        .iter()
        .filter(|r| r.dim == dim)
        .filter_map(|r| {
            let ks = rows.get(&r.task)?;
            let half = r.get(summary::REVOLUTIONS.name) / 2.0;
            let v: Vec<f64> = ks
                .iter()
                .filter(|&&k| n[k] >= half && mr[k] > 0.0)
                .map(|&k| m[k] / mr[k])
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        })
        .collect();
    if means.is_empty() {
        return "–".into();
    }
    let lo = means.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = means.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{}–{}", sig(lo, 2), sig(hi, 2))
}

/// "k of n conditions" where S of M/M_random in 2D exceeds S in 3D.
fn pairs_random(runs: &[Run]) -> String {
    let pairs: Vec<(f64, f64)> = runs
        .iter()
        .filter(|r| r.dim == 3)
        .filter_map(|r3| {
            runs.iter()
                .find(|r| r.dim == 2 && r.fr == r3.fr && r.j == r3.j)
                .map(|r2| (r2.get(summary::S_VS_RANDOM.name), r3.get(summary::S.name)))
        })
        .collect();
    format!(
        "{} of {} conditions",
        pairs.iter().filter(|(a, b)| a > b).count(),
        pairs.len()
    )
}

/// The trends the issue asks the quick profile to show, checked on these
/// results; a failed check comes with what we found about it.
fn trend_checks(results: &Results, runs: &[Run]) -> (ReportTable, Vec<String>) {
    let mut rows: Vec<Vec<String>> = vec![];
    let mut notes = vec![];
    let mut check = |name: &str, found: String, ok: Option<bool>| {
        rows.push(vec![
            name.to_string(),
            found,
            match ok {
                Some(true) => "✔".into(),
                Some(false) => "✘".into(),
                None => "not enough runs".into(),
            },
        ]);
        ok
    };
    // β
    let beta = results
        .table(exponent::TABLE.file)
        .ok()
        .and_then(|t| {
            let (d, b, e) = (col(&t, summary::DIM.name), col(&t, exponent::BETA.name), col(&t, exponent::BETA_STDERR.name));
            (0..t.rows()).find(|&k| d[k] == 3.0).map(|k| (b[k], e[k]))
        });
    let ok = check(
        "D* ∝ Ω^(1.0 ± 0.3)",
        beta.map_or("–".into(), |(b, e)| format!("β = {}", plus_minus(b, e))),
        beta.map(|(b, _)| (b - 1.0).abs() <= 0.3),
    );
    if ok == Some(false) {
        let g = group(runs, 3);
        let d30: Vec<String> = g.get(&30).map_or(vec![], |v| {
            v.iter()
                .map(|r| format!("{} at Fr {:.2}", sig(r.get(summary::D_OVER_SMALL_R2.name), 3), r.fr))
                .collect()
        });
        notes.push(format!(
            "Why β is off 1.0: β = 1 means D independent of Fr. Our D/r̄² at J 30 % is {} (Fig. 7, right), so D grows with Fr somewhere in the range and D* = DΩ/2π rises faster than Ω. These runs have R/r̄ = {} and few drum speeds; the paper's flat D(Fr) is for R/r̄ = 40 with five speeds, which this profile does not run.",
            d30.join(", "),
            sig(runs.iter().find(|r| r.dim == 3).map_or(f64::NAN, |r| r.get(summary::R_OVER_R.name)), 3)
        ));
    }
    // ⟨c⟩ linear
    let r2: Vec<f64> = runs
        .iter()
        .filter(|r| r.dim == 3)
        .map(|r| r.get(summary::MEAN_C_FIT_R2.name))
        .collect();
    let min_r2 = r2.iter().copied().fold(f64::INFINITY, f64::min);
    check(
        "⟨c⟩(n) linear (R² > 0.98)",
        format!("smallest R² = {}", sig(min_r2, 4)),
        (!r2.is_empty()).then_some(min_r2 > 0.98),
    );
    let rms: Vec<f64> = runs
        .iter()
        .filter(|r| r.dim == 3)
        .map(|r| r.get(summary::PROFILE_RMS.name))
        .collect();
    let max_rms = rms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    check(
        "profiles c(x, n) fit eq. (5) (rms < 0.05)",
        format!("largest rms = {}", sig(max_rms, 2)),
        (!rms.is_empty()).then_some(max_rms < 0.05),
    );
    // S decreasing with Fr and J
    for dim in [3u64, 2] {
        let at = |fr: f64, j: f64| {
            runs.iter()
                .find(|r| r.dim == dim && (r.fr - fr).abs() < 1e-9 && (r.j - j).abs() < 1e-9)
                .map(|r| r.get(summary::S.name))
        };
        let g = group(runs, dim);
        let by_fr: Vec<f64> = g
            .get(&30)
            .map_or(vec![], |v| v.iter().map(|r| r.get(summary::S.name)).collect());
        check(
            &format!("S decreases with Fr ({}, J 30 %)", dim_name(dim)),
            by_fr
                .iter()
                .map(|v| sig(*v, 2))
                .collect::<Vec<_>>()
                .join(", "),
            (by_fr.len() >= 2).then(|| decreasing(&by_fr, 0)),
        );
        let by_j: Vec<f64> = [0.2, 0.3, 0.4].iter().filter_map(|&j| at(1.0, j)).collect();
        check(
            &format!("S decreases with J ({}, Fr 1)", dim_name(dim)),
            by_j.iter()
                .map(|v| sig(*v, 2))
                .collect::<Vec<_>>()
                .join(", "),
            (by_j.len() >= 2).then(|| decreasing(&by_j, 0)),
        );
    }
    // S_2D > S_3D
    let pairs: Vec<(f64, f64)> = runs
        .iter()
        .filter(|r| r.dim == 3)
        .filter_map(|r3| {
            runs.iter()
                .find(|r| r.dim == 2 && r.fr == r3.fr && r.j == r3.j)
                .map(|r2| (r2.get(summary::S.name), r3.get(summary::S.name)))
        })
        .collect();
    let wins = pairs.iter().filter(|(a, b)| a > b).count();
    let ok = check(
        "S_2D > S_3D",
        format!("{wins} of {} conditions", pairs.len()),
        (!pairs.is_empty()).then_some(wins * 5 >= pairs.len() * 4),
    );
    if ok == Some(false) {
        let r3 = runs
            .iter()
            .find(|r| r.dim == 3)
            .map_or(f64::NAN, |r| r.get(summary::R_OVER_R.name));
        let r2 = runs
            .iter()
            .find(|r| r.dim == 2)
            .map_or(f64::NAN, |r| r.get(summary::R_OVER_R.name));
        let wins_r = pairs_random(runs);
        let m_random = |dim: u64| m_random_range(results, runs, dim);
        notes.push(format!(
            "Why S_2D < S_3D here: in 2D, M is computed on the spec's 2.5 r̄ grid over a few hundred particles, about 1.5 per occupied cell, so even a random colouring of the same positions gives M well below 1 (M_random over the second half of the runs: {} in 2D against {} in 3D) and the fit of 1 − exp(−S n) returns a small S. With M / M_random instead (dashed in Fig. 10) the 2D S beats the 3D S in {wins_r}. The two are also not the same drum in particle sizes: R/r̄ = {} in 3D against {} in 2D in this profile; we have not run them at equal R/r̄.",
            m_random(2),
            m_random(3),
            sig(r3, 3),
            sig(r2, 3)
        ));
    }
    // regimes at the ends: strict (a mixed regime is not the pure one)
    for (fr, want) in [(0.25, "rolling"), (2.25, "cataracting")] {
        let got: Vec<&Run> = runs.iter().filter(|r| (r.fr - fr).abs() < 1e-9).collect();
        let ok = check(
            &format!("{want} at Fr = {fr}"),
            got.iter()
                .map(|r| format!("{} J {:.0} %: {}", dim_name(r.dim), r.j * 100.0, r.regime))
                .collect::<Vec<_>>()
                .join("; "),
            (!got.is_empty()).then(|| got.iter().all(|r| r.regime == want)),
        );
        if ok == Some(false) {
            let fk: Vec<String> = got
                .iter()
                .map(|r| {
                    format!(
                        "{} {:.2} %",
                        dim_name(r.dim),
                        100.0 * r.get(summary::CATARACT_FRACTION.name)
                    )
                })
                .collect();
            notes.push(format!(
                "Fr = {fr} is not classified as pure {want} everywhere: the fraction of particles in a cataract (no contact for a free fall over R/2, our CHOICE) is {} against the spec's thresholds 0.3 % (rolling below) and 1 % (cataracting above), which were not calibrated on reference runs. A mixed regime still counts as agreeing with either neighbour in Tables 1–2 (spec A.6), not here.",
                fk.join(", ")
            ));
        }
    }
    (
        ReportTable {
            id: "kiln-checks".into(),
            caption: "What the quick profile must show (issue #4), checked on these results".into(),
            header: ["trend", "found", "holds"].map(String::from).to_vec(),
            rows,
            note: None,
        },
        notes,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonicity_with_inversions() {
        assert!(decreasing(&[3.0, 2.0, 1.0], 0));
        assert!(!decreasing(&[3.0, 3.5, 1.0], 0));
        assert!(decreasing(&[3.0, 3.5, 1.0], 1));
    }
}
