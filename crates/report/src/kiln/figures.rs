//! The kiln section's figures: the velocity fields (Fig. 4), ⟨c⟩ (Fig. 5),
//! the concentration profiles (Fig. 6), D (Fig. 7), the D* exponent, M
//! (Fig. 8) and S (Figs. 9–10), ours beside the paper's reference values.

use super::paper::{
    D_OVER_R2_FR1_J30, D_OVER_SMALL_R2_FR1_J30, LITERATURE, MEAN_C_FALL_BY_N40, PAPER, s_axis_top,
};
use super::{Run, by_task, col, dim_name, group, missing};
use crate::table::{plus_minus, sig};
use crate::{Arrows, Band, Block, Figure, Mark, Panel, Results, Series};
use contract::kiln::{
    profiles, profiles_all, series, series_all, summary, velocity_field, velocity_field_all,
};

/// Fig. 4: time-averaged velocity vectors in the transverse section, slowest
/// and fastest drum of one filling degree (the paper: J = 40 %).
pub(super) fn velocity_figures(results: &Results, runs: &[Run]) -> Vec<Block> {
    let what = "Fig. 4 (velocity fields)";
    let t = match results.table(&velocity_field_all::TABLE) {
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
pub(super) fn mean_c_figure(results: &Results, runs: &[Run]) -> Block {
    let what = "Fig. 5 (⟨c⟩ vs n)";
    let t = match results.table(&series_all::TABLE) {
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
        return missing(
            what,
            format!("no 3D run in {}", results.path(series_all::TABLE.file)),
        );
    }
    let n_max = n
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1.0);
    for (slope, lab) in MEAN_C_FALL_BY_N40 {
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
pub(super) fn profile_figure(results: &Results, runs: &[Run]) -> Block {
    let what = "Fig. 6 (concentration profiles vs eq. 5)";
    let t = match results.table(&profiles_all::TABLE) {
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

/// The run the paper's single-condition figures use (Fr = 1, J = 30 %), else the first.
fn reference_run(runs: &[Run], dim: u64) -> Option<&Run> {
    let of_dim: Vec<&Run> = runs.iter().filter(|r| r.dim == dim).collect();
    of_dim
        .iter()
        .find(|r| (r.fr - 1.0).abs() < 1e-9 && (r.j - 0.3).abs() < 1e-9)
        .or(of_dim.first())
        .copied()
}

/// Fig. 7: D/R² (and D/r̄²) vs Fr, 3D.
pub(super) fn d_figure(runs: &[Run]) -> Block {
    let g = group(runs, 3);
    if g.is_empty() {
        return missing("Fig. 7 (D/R² vs Fr)", "no 3D run".into());
    }
    let mut a = vec![];
    let mut b = vec![];
    for (j, rs) in &g {
        a.push(Series::ours(
            format!("ours J {j} %"),
            rs.iter()
                .map(|r| (r.fr, r.get(summary::D_OVER_R2_EQ7.name)))
                .collect(),
            Mark::LinePoints,
        ));
        b.push(Series::ours(
            format!("ours J {j} %"),
            rs.iter()
                .map(|r| (r.fr, r.get(summary::D_OVER_SMALL_R2.name)))
                .collect(),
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
                bands: vec![D_OVER_R2_FR1_J30.band()],
                ..Default::default()
            },
            Panel {
                title: "D/r_mean² vs Fr, 3D".into(),
                x_label: "Fr = Ω²R/g".into(),
                y_label: "D/r_mean² (1/rev)".into(),
                series: b,
                bands: vec![D_OVER_SMALL_R2_FR1_J30.band()],
                ..Default::default()
            },
        ],
    })
}

/// The D* exponent (§4.2): D* against Ω, log–log, with the literature slopes.
pub(super) fn exponent_figure(runs: &[Run]) -> Block {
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
        Block::Figure(Figure {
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
        })
    } else {
        missing(
            "D* exponent figure",
            "fewer than two 3D runs with a finite D".into(),
        )
    }
}

/// Fig. 8: M(n) with the fit, Fr = 1, J = 30 % (3D and 2D).
pub(super) fn m_figure(results: &Results, runs: &[Run]) -> Block {
    let what = "Fig. 8 (M vs n with fit)";
    let t = match results.table(&series_all::TABLE) {
        Ok(t) => t,
        Err(r) => return missing(what, r),
    };
    let rows = by_task(&t);
    let (n, m, mr) = (
        col(&t, series::N.name),
        col(&t, series::M.name),
        col(&t, series::M_OVER_M_RANDOM.name),
    );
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
                        plus_minus(
                            run.get(summary::S_VS_RANDOM.name),
                            run.get(summary::S_VS_RANDOM_STDERR.name)
                        )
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
pub(super) fn s_figure(runs: &[Run], dim: u64) -> Block {
    let (fig, top) = (if dim == 3 { 9 } else { 10 }, s_axis_top(dim));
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
            rs.iter()
                .map(|r| (r.fr, r.get(summary::S_VS_RANDOM.name)))
                .collect(),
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
