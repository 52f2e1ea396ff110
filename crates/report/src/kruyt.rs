//! The Kruyt section (seed 000 slides 1–12, spec §5): the stress–strain
//! and dilatancy curves per μ, strength against μ with the Horne and Bishop
//! correlations, the stress–force–fabric relation, energies and dissipation,
//! the strength–dilatancy fit, the quick checks, and a table per test.

use crate::table::{ReportTable, plus_minus, sig};
use crate::{Block, Figure, Mark, Panel, Section, SectionInput, Series};
use analysis::biaxial::{bishop_sin_phi_inf, horne_sin_phi_peak};
use contract::kruyt::{dilatancy, series, summary};
use store::Table;

/// One test of the summary.
struct Test {
    task: String,
    mu: f64,
    state: String,
    row: usize,
}

fn col(t: &Table, name: &str) -> Vec<f64> {
    t.f64(name).unwrap_or_else(|| vec![f64::NAN; t.rows()])
}

fn label(t: &Test) -> String {
    format!("μ = {} {}", sig(t.mu, 2), t.state)
}

/// The series' task of an analyse row (`…/analyse` → `…/simulate`).
fn series_task(task: &str) -> String {
    task.strip_suffix("/analyse")
        .map_or(task.to_string(), |p| format!("{p}/simulate"))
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
                what: "every Kruyt figure and table (slides 1–12)".into(),
                reason: format!("{reason}; run `repro run pipeline.yaml`"),
            });
            return s;
        }
    };
    let tasks = sum.strings(summary::TEST.name).unwrap_or(&[]).to_vec();
    let states = sum.strings(summary::STATE.name).unwrap_or(&[]).to_vec();
    let mu = col(&sum, summary::MU.name);
    let mut tests: Vec<Test> = (0..sum.rows())
        .map(|row| Test {
            task: tasks.get(row).cloned().unwrap_or_default(),
            mu: mu[row],
            state: states.get(row).cloned().unwrap_or_default(),
            row,
        })
        .collect();
    tests.sort_by(|a, b| {
        (a.state.as_str(), a.mu)
            .partial_cmp(&(b.state.as_str(), b.mu))
            .unwrap()
    });
    if let Some(p) = &s.provenance {
        let lines = crate::choices_used(input.decl, p);
        s.blocks.push(Block::Text(format!(
            "{} tests of {} disks in a periodic cell, constant p = p₀ (the lateral axis servo-controlled), strain-controlled along axis 1. Stresses compression positive; energies per unit initial cell area, so W/p₀ is a strain. CHOICE values (ours, not the paper's; spec D.1/D.4): {}.",
            tests.len(),
            col(&sum, summary::N_P.name).first().map_or("–".into(), |n| format!("{n}")),
            lines.join("; ")
        )));
    }
    let all = results.table(&series::TABLE).ok();
    s.blocks.push(curves(all.as_ref(), &tests));
    s.blocks.push(strength(&sum, &tests));
    s.blocks.push(fabric(&sum, &tests));
    s.blocks.push(energy(all.as_ref(), &tests));
    s.blocks.push(dilatancy_figure(&sum, &tests, results));
    s.blocks.push(Block::Table(checks(&sum, &tests)));
    s.blocks.push(Block::Table(test_table(&sum, &tests)));
    s
}

/// Rows of the gathered series by test.
fn rows_of<'t>(t: &'t Table, task: &str) -> Vec<usize> {
    let names = t.strings(series::TEST.name).unwrap_or(&[]);
    let want = series_task(task);
    (0..t.rows()).filter(|&k| names[k] == want).collect()
}

fn curves(all: Option<&Table>, tests: &[Test]) -> Block {
    let Some(t) = all else {
        return Block::Missing {
            what: "q/p and ε_V against ε_S".into(),
            reason: format!("{} missing", series::TABLE.file),
        };
    };
    let (es, ev, p, q) = (
        col(t, series::EPS_S.name),
        col(t, series::EPS_V.name),
        col(t, series::P.name),
        col(t, series::Q.name),
    );
    let mut qp_series = vec![];
    let mut ev_series = vec![];
    for test in tests {
        let ks = rows_of(t, &test.task);
        qp_series.push(Series::ours(
            label(test),
            ks.iter().map(|&k| (es[k], q[k] / p[k])).collect(),
            Mark::Line,
        ));
        ev_series.push(Series::ours(
            label(test),
            ks.iter().map(|&k| (es[k], ev[k])).collect(),
            Mark::Line,
        ));
    }
    Block::Figure(Figure {
        id: "kruyt_curves".into(),
        regenerates: "seed 000, slides on q/p and ε_V against ε_S for each μ (dense and loose)".into(),
        caption: "Stress ratio and volumetric strain (compaction positive; negative is dilation) against the shear strain, per test.".into(),
        panels: vec![
            Panel {
                title: "Stress ratio".into(),
                x_label: "ε_S = ε₁ − ε₂".into(),
                y_label: "q/p".into(),
                series: qp_series,
                ..Default::default()
            },
            Panel {
                title: "Volumetric strain".into(),
                x_label: "ε_S".into(),
                y_label: "ε_V = ε₁ + ε₂".into(),
                series: ev_series,
                ..Default::default()
            },
        ],
    })
}

fn strength(sum: &Table, tests: &[Test]) -> Block {
    let (peak, inf, inf_err) = (
        col(sum, summary::QP_PEAK.name),
        col(sum, summary::QP_INF.name),
        col(sum, summary::QP_INF_STDERR.name),
    );
    let x = |mu: f64| mu.atan().to_degrees();
    let mut series = vec![];
    for state in ["dense", "loose"] {
        let ts: Vec<&Test> = tests.iter().filter(|t| t.state == state).collect();
        if ts.is_empty() {
            continue;
        }
        series.push(Series::ours(
            format!("ours, {state}: (q/p) peak"),
            ts.iter().map(|t| (x(t.mu), peak[t.row])).collect(),
            Mark::Points,
        ));
        series.push(
            Series::ours(
                format!("ours, {state}: (q/p) ∞"),
                ts.iter().map(|t| (x(t.mu), inf[t.row])).collect(),
                Mark::Points,
            )
            .with_errors(ts.iter().map(|t| inf_err[t.row]).collect()),
        );
    }
    let grid: Vec<f64> = (0..=100)
        .map(|k| k as f64 * 0.01 * 10.0f64.atan())
        .collect();
    series.push(Series::reference(
        "Horne (S0 form): sin φ_peak (valid for μ < 1)",
        grid.iter()
            .filter_map(|&a| horne_sin_phi_peak(a.tan()).map(|s| (a.to_degrees(), s)))
            .collect(),
        Mark::Dashed,
    ));
    series.push(Series::reference(
        "Bishop: sin φ_∞ (≤ 1 for μ ≤ 0.833)",
        grid.iter()
            .filter_map(|&a| bishop_sin_phi_inf(a.tan()).map(|s| (a.to_degrees(), s)))
            .collect(),
        Mark::Dashed,
    ));
    Block::Figure(Figure {
        id: "kruyt_strength".into(),
        regenerates: "seed 000, slide on (q/p)_peak and (q/p)_∞ against μ with the Horne and Bishop predictions".into(),
        caption: "Peak and steady strength (q/p = sin φ in 2D) against the interparticle friction angle φ_μ = atan μ (μ = 10 stands for ∞ at 84°), with the micro–macro correlations of Horne (S0's form) and Bishop where they are defined. S0's point: the correlations predict a much stronger μ-dependence than the simulations.".into(),
        panels: vec![Panel {
            title: "Strength against interparticle friction".into(),
            x_label: "φ_μ = atan μ (°)".into(),
            y_label: "q/p".into(),
            y_range: Some((0.0, 1.0)),
            series,
            ..Default::default()
        }],
    })
}

fn fabric(sum: &Table, tests: &[Test]) -> Block {
    let (lhs, rhs) = (
        col(sum, summary::SFA_LHS.name),
        col(sum, summary::SFA_RHS.name),
    );
    let pts: Vec<(f64, f64)> = tests.iter().map(|t| (lhs[t.row], rhs[t.row])).collect();
    let hi = pts.iter().map(|p| p.0.max(p.1)).fold(0.0, f64::max) * 1.1 + 1e-3;
    Block::Figure(Figure {
        id: "kruyt_sff".into(),
        regenerates: "seed 000, slide on the stress–force–fabric relation (σ₁−σ₂)/(σ₁+σ₂) ≈ ½(a_c + a_n + a_t)".into(),
        caption: "Steady-state stress ratio against half the sum of the fabric, normal-force and tangential-force anisotropies (tensor method), one point per test; the line is S0's relation, the band ±10 %.".into(),
        panels: vec![Panel {
            title: "Stress–force–fabric".into(),
            x_label: "(σ₁−σ₂)/(σ₁+σ₂)".into(),
            y_label: "½(a_c + a_n + a_t)".into(),
            x_range: Some((0.0, hi)),
            y_range: Some((0.0, hi)),
            series: vec![
                Series::ours("ours: steady means", pts, Mark::Points),
                Series::reference("S0: equality", vec![(0.0, 0.0), (hi, hi)], Mark::Dashed),
                Series::reference("+10 %", vec![(0.0, 0.0), (hi, 1.1 * hi)], Mark::Dashed),
                Series::reference("−10 %", vec![(0.0, 0.0), (hi, 0.9 * hi)], Mark::Dashed),
            ],
            ..Default::default()
        }],
    })
}

fn energy(all: Option<&Table>, tests: &[Test]) -> Block {
    let Some(t) = all else {
        return Block::Missing {
            what: "energies against strain and work".into(),
            reason: format!("{} missing", series::TABLE.file),
        };
    };
    let (es, un, ut, w, df, dd) = (
        col(t, series::EPS_S.name),
        col(t, series::U_N.name),
        col(t, series::U_T.name),
        col(t, series::W.name),
        col(t, series::D_FRIC.name),
        col(t, series::D_DAMP.name),
    );
    let mut ratio = vec![];
    let mut dw = vec![];
    let mut wmax: f64 = 0.0;
    for test in tests {
        let ks = rows_of(t, &test.task);
        if test.mu > 0.0 {
            ratio.push(Series::ours(
                label(test),
                ks.iter()
                    .filter(|&&k| un[k] > 0.0)
                    .map(|&k| (es[k], ut[k] / un[k]))
                    .collect(),
                Mark::Line,
            ));
        }
        dw.push(Series::ours(
            label(test),
            ks.iter().map(|&k| (w[k], df[k] + dd[k])).collect(),
            Mark::Line,
        ));
        wmax = ks.iter().map(|&k| w[k]).fold(wmax, f64::max);
    }
    dw.push(Series::reference(
        "D = W (all work dissipated)",
        vec![(0.0, 0.0), (wmax, wmax)],
        Mark::Dashed,
    ));
    Block::Figure(Figure {
        id: "kruyt_energy".into(),
        regenerates: "seed 000, slides on U_t/U_n and on work and dissipation".into(),
        caption: "Left: tangential over normal elastic energy of the contacts (μ > 0). Right: dissipation (frictional + viscous, the engine's ledger) against the boundary work, per unit initial area; beyond the initial range all work is dissipated (S0).".into(),
        panels: vec![
            Panel {
                title: "Elastic energy ratio".into(),
                x_label: "ε_S".into(),
                y_label: "U_t/U_n".into(),
                series: ratio,
                ..Default::default()
            },
            Panel {
                title: "Dissipation against work".into(),
                x_label: "W (N/m)".into(),
                y_label: "D_fric + D_damp (N/m)".into(),
                series: dw,
                ..Default::default()
            },
        ],
    })
}

fn dilatancy_figure(sum: &Table, tests: &[Test], results: &crate::Results) -> Block {
    let (peak, inf, d) = (
        col(sum, summary::QP_PEAK.name),
        col(sum, summary::QP_INF.name),
        col(sum, summary::DILATANCY_PEAK.name),
    );
    let mut series = vec![];
    let fit = results.table(&dilatancy::TABLE).ok();
    for state in ["dense", "loose"] {
        let pts: Vec<(f64, f64)> = tests
            .iter()
            .filter(|t| t.state == state)
            .map(|t| (peak[t.row] - inf[t.row], d[t.row]))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let xmax = pts.iter().map(|p| p.0).fold(0.0, f64::max);
        series.push(Series::ours(format!("ours, {state}"), pts, Mark::Points));
        if let Some(f) = &fit {
            let st = f.strings(dilatancy::STATE.name).unwrap_or(&[]);
            let a = col(f, dilatancy::ALPHA.name);
            let r2 = col(f, dilatancy::R2.name);
            if let Some(k) = (0..f.rows()).find(|&k| st[k] == state) {
                series.push(Series::ours(
                    format!("fit, {state}: α = {}, R² = {}", sig(a[k], 3), sig(r2[k], 3)),
                    vec![(0.0, 0.0), (xmax, a[k] * xmax)],
                    Mark::Dashed,
                ));
            }
        }
    }
    Block::Figure(Figure {
        id: "kruyt_dilatancy".into(),
        regenerates: "seed 000, slide on the strength–dilatancy relation".into(),
        caption: "Dilatancy rate at the peak (total strains; plastic ≈ total near the peak, spec D.2 default) against the excess of peak over steady strength, with (−dε_V/dε_S)_peak = α[(q/p)_peak − (q/p)_∞] fitted through the origin over the μ set.".into(),
        panels: vec![Panel {
            title: "Strength–dilatancy".into(),
            x_label: "(q/p)_peak − (q/p)_∞".into(),
            y_label: "(−dε_V/dε_S)_peak".into(),
            series,
            ..Default::default()
        }],
    })
}

/// The checks of spec §6.3 "Kruyt" (smoke and quick) and D.3, each ✔, ✘ or
/// "not testable in this profile" with the numbers behind it.
fn checks(sum: &Table, tests: &[Test]) -> ReportTable {
    let g = |c: &str| col(sum, c);
    let (inf, inf_err, peak, perr, clos) = (
        g(summary::QP_INF.name),
        g(summary::QP_INF_STDERR.name),
        g(summary::QP_PEAK.name),
        g(summary::P_ERROR.name),
        g(summary::ENERGY_CLOSURE.name),
    );
    let (lhs, rhs, cv, dudw, dw, phi) = (
        g(summary::SFA_LHS.name),
        g(summary::SFA_RHS.name),
        g(summary::UT_OVER_UN_CV.name),
        g(summary::DU_DW_LATE.name),
        g(summary::D_OVER_W_LATE.name),
        g(summary::PHI_INF.name),
    );
    let mut rows = vec![];
    let mut check = |name: &str, found: String, ok: Option<bool>| {
        rows.push(vec![name.to_string(), found, crate::verdict(ok)])
    };
    let worst = |v: &[f64], f: &dyn Fn(&Test) -> bool| {
        tests
            .iter()
            .filter(|t| f(t))
            .map(|t| v[t.row])
            .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x))))
    };
    let w = worst(&perr, &|_| true);
    check(
        "servo: p = p₀ within 2 % (mean p per output interval, every test)",
        w.map_or("–".into(), |w| {
            format!("largest |⟨p⟩ − p₀|/p₀ = {} %", sig(100.0 * w, 3))
        }),
        w.map(|w| w < 0.02),
    );
    let w = worst(&clos, &|_| true);
    check(
        "energy balance: W − ΔU − ΔE_kin = D_fric + D_damp within 5 %",
        w.map_or("–".into(), |w| {
            format!("largest relative error {} %", sig(100.0 * w, 3))
        }),
        w.map(|w| w < 0.05),
    );
    let dense: Vec<&Test> = tests.iter().filter(|t| t.state == "dense").collect();
    let at = |m: f64| {
        dense
            .iter()
            .find(|t| (t.mu - m).abs() < 1e-9)
            .map(|t| t.row)
    };
    match (at(0.0), at(0.5)) {
        (Some(a), Some(b)) => check(
            "q/p(μ = 0.5) > q/p(μ = 0), steady (dense)",
            format!("{} vs {}", sig(inf[b], 3), sig(inf[a], 3)),
            Some(inf[b] > inf[a]),
        ),
        _ => check(
            "q/p(μ = 0.5) > q/p(μ = 0), steady (dense)",
            "–".into(),
            None,
        ),
    }
    // monotone within noise (2 standard errors of the difference) and saturating
    let mono = (dense.len() >= 3).then(|| {
        dense.windows(2).all(|p| {
            let (a, b) = (p[0].row, p[1].row);
            inf[b] - inf[a] >= -2.0 * (inf_err[a].powi(2) + inf_err[b].powi(2)).sqrt()
        })
    });
    let sat = match (at(0.0), at(0.5), dense.last()) {
        (Some(a), Some(b), Some(last)) if last.mu > 0.5 => {
            Some(inf[last.row] - inf[b] < inf[b] - inf[a])
        }
        _ => None,
    };
    check(
        "(q/p)_∞ rises with μ and saturates (dense)",
        dense
            .iter()
            .map(|t| {
                format!(
                    "{} at μ {}",
                    plus_minus(inf[t.row], inf_err[t.row]),
                    sig(t.mu, 2)
                )
            })
            .collect::<Vec<_>>()
            .join(", "),
        mono.zip(sat).map(|(m, s)| m && s),
    );
    check(
        "(q/p)_∞(μ = 0) > 0.05",
        at(0.0).map_or("–".into(), |a| sig(inf[a], 3)),
        at(0.0).map(|a| inf[a] > 0.05),
    );
    let sfa = worst(
        &lhs.iter()
            .zip(&rhs)
            .map(|(l, r)| (r / l - 1.0).abs())
            .collect::<Vec<_>>(),
        &|_| true,
    );
    check(
        "stress–force–fabric: ½(a_c+a_n+a_t) within 10 % of (σ₁−σ₂)/(σ₁+σ₂), steady",
        sfa.map_or("–".into(), |w| {
            format!("largest deviation {} %", sig(100.0 * w, 3))
        }),
        sfa.map(|w| w < 0.1),
    );
    let c = worst(&cv, &|t| t.mu > 0.0);
    check(
        "U_t/U_n constant for ε_S > 0.1: coefficient of variation < 15 % (μ > 0)",
        c.map_or("–".into(), |c| format!("largest {} %", sig(100.0 * c, 3))),
        c.map(|c| c < 0.15),
    );
    let d = worst(&dudw.iter().map(|x| x.abs()).collect::<Vec<_>>(), &|_| true);
    check(
        "dU/dW → 0: |dU/dW| < 0.05 for ε_S > 0.1",
        d.map_or("–".into(), |d| format!("largest |dU/dW| = {}", sig(d, 3))),
        d.map(|d| d < 0.05),
    );
    let r = worst(
        &dw.iter().map(|x| (x - 1.0).abs()).collect::<Vec<_>>(),
        &|_| true,
    );
    check(
        "D/W → 1 for ε_S > 0.1 (within 5 %)",
        r.map_or("–".into(), |r| {
            format!("largest |D/W − 1| = {}", sig(r, 3))
        }),
        r.map(|r| r < 0.05),
    );
    let pairs: Vec<(f64, usize, usize)> = tests
        .iter()
        .filter(|t| t.state == "loose")
        .filter_map(|l| {
            dense
                .iter()
                .find(|d| d.mu == l.mu)
                .map(|d| (l.mu, d.row, l.row))
        })
        .collect();
    check(
        "dense peak > loose peak (same μ)",
        pairs
            .iter()
            .map(|(m, d, l)| {
                format!(
                    "μ {}: {} vs {}",
                    sig(*m, 2),
                    sig(peak[*d], 3),
                    sig(peak[*l], 3)
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        (!pairs.is_empty()).then(|| pairs.iter().all(|(_, d, l)| peak[*d] > peak[*l])),
    );
    check(
        "same steady state dense and loose: |Δ(q/p)_∞| < 0.03 (noise ±0.02 at N = 3,000), |Δφ_∞| < 0.01",
        pairs
            .iter()
            .map(|(m, d, l)| {
                format!(
                    "μ {}: Δq/p = {}, Δφ = {}",
                    sig(*m, 2),
                    sig(inf[*d] - inf[*l], 2),
                    sig(phi[*d] - phi[*l], 2)
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        (!pairs.is_empty()).then(|| {
            pairs.iter().all(|(_, d, l)| {
                (inf[*d] - inf[*l]).abs() < 0.03 && (phi[*d] - phi[*l]).abs() < 0.01
            })
        }),
    );
    let below: Vec<(f64, f64, f64)> = dense
        .iter()
        .filter(|t| t.mu >= 0.25)
        .filter_map(|t| bishop_sin_phi_inf(t.mu).map(|b| (t.mu, inf[t.row], b)))
        .collect();
    check(
        "simulated (q/p)_∞ below Bishop for μ ≥ 0.25 (where Bishop ≤ 1)",
        below
            .iter()
            .map(|(m, q, b)| format!("μ {}: {} < {}", sig(*m, 2), sig(*q, 3), sig(*b, 3)))
            .collect::<Vec<_>>()
            .join("; "),
        (!below.is_empty()).then(|| below.iter().all(|(_, q, b)| q < b)),
    );
    let (m1, m10) = (at(1.0), at(10.0));
    check(
        "(q/p)_∞(μ = 10) − (q/p)_∞(μ = 1) < 0.03",
        match (m1, m10) {
            (Some(a), Some(b)) => sig(inf[b] - inf[a], 3),
            _ => "needs μ = 1 and μ = 10".into(),
        },
        m1.zip(m10).map(|(a, b)| inf[b] - inf[a] < 0.03),
    );
    ReportTable {
        id: "kruyt-checks".into(),
        caption: "Kruyt checks (spec §6.3 smoke/quick and D.3), from these results".into(),
        header: ["check", "found", "verdict"].map(String::from).to_vec(),
        rows,
        note: None,
    }
}

fn test_table(sum: &Table, tests: &[Test]) -> ReportTable {
    let g = |c: &str| col(sum, c);
    let cols = [
        (summary::QP_PEAK.name, "(q/p) peak"),
        (summary::QP_INF.name, "(q/p) ∞"),
        (summary::PHI_INF.name, "φ ∞"),
        (summary::Z_INF.name, "Z ∞"),
        (summary::DILATANCY_PEAK.name, "−dε_V/dε_S peak"),
        (summary::SFA_RHS.name, "½Σa ∞"),
        (summary::UT_OVER_UN_MEAN.name, "U_t/U_n"),
        (summary::DU_DW_LATE.name, "dU/dW"),
        (summary::D_OVER_W_LATE.name, "D/W"),
        (summary::ENERGY_CLOSURE.name, "energy closure"),
        (summary::P_ERROR.name, "servo error"),
        (summary::PHI0.name, "φ₀"),
    ];
    let data: Vec<Vec<f64>> = cols.iter().map(|(c, _)| g(c)).collect();
    let mut header = vec!["μ".to_string(), "state".to_string()];
    header.extend(cols.iter().map(|(_, h)| h.to_string()));
    ReportTable {
        id: "kruyt-tests".into(),
        caption: "Kruyt: one row per test (steady window ε_S ≥ the steady start)".into(),
        header,
        rows: tests
            .iter()
            .map(|t| {
                let mut r = vec![sig(t.mu, 3), t.state.clone()];
                r.extend(data.iter().map(|c| sig(c[t.row], 3)));
                r
            })
            .collect(),
        note: None,
    }
}
