//! The kiln section's tables: the regimes ours beside the paper's (Tables
//! 1–2), the fits per run, and the D* exponent beside the literature.

use super::paper::{LITERATURE, PAPER, paper_regime, regimes_agree};
use super::{Run, col, dim_name, group, missing};
use crate::table::{ReportTable, plus_minus, sig};
use crate::{Block, Results};
use contract::kiln::{exponent, summary};

/// Tables 1 and 2: regimes, ours beside the paper's, with the agreement count.
pub(super) fn regime_table(runs: &[Run], dim: u64) -> ReportTable {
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

/// Fitted D and S per run with their standard errors and fit diagnostics.
pub(super) fn fit_table(runs: &[Run]) -> ReportTable {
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
        "S fit rms",
        "M grid (M_random)",
        "S of M/M_random",
        "eq. 7 n₀ (rev)",
        "slip ratio",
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
                plus_minus(
                    r.get(summary::D_OVER_R2.name),
                    r.get(summary::D_OVER_R2_STDERR.name),
                ),
                sig(r.get(summary::D_OVER_R2_EQ7.name), 3),
                sig(r.get(summary::D_OVER_SMALL_R2.name), 3),
                sig(r.get(summary::D_STAR.name), 3),
                sig(r.get(summary::MEAN_C_FIT_R2.name), 4),
                sig(r.get(summary::PROFILE_RMS.name), 2),
                plus_minus(r.get(summary::S.name), r.get(summary::S_STDERR.name)),
                sig(r.get(summary::S_FIT_RMS.name), 2),
                format!(
                    "{0}×{0} ({1})",
                    r.get(summary::GRID_CELLS.name),
                    sig(r.get(summary::M_RANDOM.name), 3)
                ),
                plus_minus(
                    r.get(summary::S_VS_RANDOM.name),
                    r.get(summary::S_VS_RANDOM_STDERR.name),
                ),
                sig(r.get(summary::D_EQ7_N0.name), 2),
                sig(r.get(summary::SLIP_RATIO.name), 2),
                format!("{:.1} %", 100.0 * r.get(summary::AIRBORNE_FRACTION.name)),
                format!("{:.2} %", 100.0 * r.get(summary::CATARACT_FRACTION.name)),
                format!("{:.1} %", 100.0 * r.get(summary::COROTATING_FRACTION.name)),
                r.regime.clone(),
            ]
        })
        .collect();
    ReportTable {
        id: "kiln-fits".into(),
        caption: "Fitted D and S per run, with standard errors and fit diagnostics (D only in 3D: the 2D runs have no axis). S from M = 1 − (1 − M₀)e^(−Sn) with the measured M₀, on the transverse grid chosen on the settled bed so that random colourings give M_random ≥ 0.95 (CHOICE, spec A.7); D by eq. 8 (linear, n ≥ 1) and eq. 7 (n ≥ 1, free time origin n₀). Slip ratio: orbital rate of the wall layer over Ω (1 = no slip; spheres without rolling resistance roll on the mantle).".into(),
        header,
        rows,
        note: None,
    }
}

/// The D* exponent table: our β per filling degree, then the literature.
pub(super) fn exponent_table(results: &Results) -> Vec<Block> {
    let mut out = vec![];
    let mut rows = vec![];
    match results.table(&exponent::TABLE) {
        Ok(t) => {
            let rr = col(&t, exponent::R_OVER_R.name);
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
                        "ours, {} R/r̄ {} J {:.0} % ({} runs)",
                        dim_name(dim[k] as u64),
                        rr[k],
                        j[k] * 100.0,
                        pts[k]
                    ),
                    plus_minus(beta[k], err[k]),
                    if (beta[k] - 1.0).abs() <= 0.3 {
                        "within 1.0 ± 0.3".into()
                    } else {
                        "outside 1.0 ± 0.3".into()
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
        header: [
            "source",
            "β",
            "against the literature band 1.0 ± 0.3 (the quick check is in the checks table)",
        ]
        .map(String::from)
        .to_vec(),
        rows,
        note: None,
    }));
    out
}

/// The regime calibration (spec A.5, issue #10), when this experiment ran the
/// two reference cells of Fig. 4 (3D, J = 40 %, Fr = 0.25 rolling and 2.25
/// cataracting): their fractions in a cataract f_r and f_c, and the thresholds
/// of the rule fixed before the calibration ran, rolling below
/// f_r + (f_c − f_r)/3 and cataracting above f_r + 2(f_c − f_r)/3, beside the
/// thresholds these results used.
pub(super) fn calibration_table(runs: &[Run], used: &[(String, String)]) -> Option<ReportTable> {
    let mean_at = |fr: f64| {
        let v: Vec<f64> = runs
            .iter()
            .filter(|r| r.dim == 3 && (r.j - 0.4).abs() < 1e-9 && (r.fr - fr).abs() < 1e-9)
            .map(|r| r.get(summary::CATARACT_FRACTION.name))
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let (f_r, f_c) = (mean_at(0.25)?, mean_at(2.25)?);
    let corot = runs
        .iter()
        .find(|r| r.dim == 3 && (r.j - 0.4).abs() < 1e-9 && (r.fr - 2.25).abs() < 1e-9)
        .map_or(f64::NAN, |r| r.get(summary::COROTATING_FRACTION.name));
    let used = |k: &str| {
        used.iter()
            .find(|(n, _)| n == k)
            .map_or("–".to_string(), |(_, v)| v.clone())
    };
    let pct = |x: f64| format!("{:.4} %", 100.0 * x);
    Some(ReportTable {
        id: "kiln-regime-calibration".into(),
        caption: "Regime classifier calibrated on the two reference cells of Fig. 4 (3D, J = 40 %); rule fixed before the run: rolling below f_r + (f_c − f_r)/3, cataracting above f_r + 2(f_c − f_r)/3. The thresholds are then frozen in experiments/kiln.yaml.".into(),
        header: ["quantity", "value"].map(String::from).to_vec(),
        rows: vec![
            vec!["f_r: in a cataract, Fr 0.25 (rolling reference)".into(), pct(f_r)],
            vec!["f_c: in a cataract, Fr 2.25 (cataracting reference)".into(), pct(f_c)],
            vec!["co-rotating at Fr 2.25".into(), format!("{:.1} %", 100.0 * corot)],
            vec!["calibrated: rolling below".into(), pct(f_r + (f_c - f_r) / 3.0)],
            vec!["calibrated: cataracting above".into(), pct(f_r + 2.0 * (f_c - f_r) / 3.0)],
            vec!["this experiment used: rolling below".into(), used("regime_rolling_below")],
            vec!["this experiment used: cataracting above".into(), used("regime_cataracting_above")],
        ],
        note: (f_c <= f_r).then(|| "f_c ≤ f_r: the references do not separate; no calibration".to_string()),
    })
}
