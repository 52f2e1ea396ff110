//! The quick profile's trend checks (issue #4) on the kiln results, and for
//! a check that fails, the paragraph that explains what we found.

use super::{Run, by_task, col, dim_name, group, sweep, sweep_r};
use crate::Results;
use crate::table::{ReportTable, plus_minus, sig};
use contract::kiln::{exponent, series, series_all, summary};

/// Is `v` (ordered by x) decreasing, allowing `inversions` rises?
fn decreasing(v: &[f64], inversions: usize) -> bool {
    v.windows(2).filter(|w| w[1] >= w[0]).count() <= inversions
}

/// Range over the runs of `dim` of the mean M_random = M / (M/M_random) over
/// the second half of each run, as "a–b".
fn m_random_range(results: &Results, runs: &[Run], dim: u64) -> String {
    let Ok(t) = results.table(&series_all::TABLE) else {
        return "–".into();
    };
    let rows = by_task(&t);
    let (n, m, mr) = (
        col(&t, series::N.name),
        col(&t, series::M.name),
        col(&t, series::M_OVER_M_RANDOM.name),
    );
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

/// The same drum (R/r̄), filling, speed and seed: a 2D run and a 3D run that
/// S_2D > S_3D may compare.
fn same_condition(a: &Run, b: &Run) -> bool {
    a.fr == b.fr
        && a.j == b.j
        && a.get(summary::R_OVER_R.name) == b.get(summary::R_OVER_R.name)
        && a.get(summary::SEED.name) == b.get(summary::SEED.name)
}

/// (2D value of `column_2d`, 3D S) for every 3D run with a 2D run of the
/// same condition.
fn pairs_2d_3d(runs: &[Run], column_2d: &str) -> Vec<(f64, f64)> {
    runs.iter()
        .filter(|r| r.dim == 3)
        .filter_map(|r3| {
            runs.iter()
                .find(|r| r.dim == 2 && same_condition(r, r3))
                .map(|r2| (r2.get(column_2d), r3.get(summary::S.name)))
        })
        .collect()
}

/// "k of n conditions" where S of M/M_random in 2D exceeds S in 3D.
fn pairs_random(runs: &[Run]) -> String {
    let pairs = pairs_2d_3d(runs, summary::S_VS_RANDOM.name);
    format!(
        "{} of {} conditions",
        pairs.iter().filter(|(a, b)| a > b).count(),
        pairs.len()
    )
}

/// The trends the issue asks the quick profile to show, checked on these
/// results; a failed check comes with what we found about it.
pub(super) fn trend_checks(results: &Results, runs: &[Run]) -> (ReportTable, Vec<String>) {
    let mut rows: Vec<Vec<String>> = vec![];
    let mut notes = vec![];
    let mut check = |name: &str, found: String, ok: Option<bool>| {
        rows.push(vec![name.to_string(), found, crate::verdict(ok)]);
        ok
    };
    // β: its 95 % interval contains 1, and D varies by less than 1.5× over Fr
    // (3D, J = 30 %; spec §6.3 kiln quick, revision)
    let beta = results.table(&exponent::TABLE).ok().and_then(|t| {
        let (d, j, b, e, n) = (
            col(&t, summary::DIM.name),
            col(&t, exponent::J.name),
            col(&t, exponent::BETA.name),
            col(&t, exponent::BETA_STDERR.name),
            col(&t, exponent::POINTS.name),
        );
        let rr = col(&t, exponent::R_OVER_R.name);
        let r3 = sweep_r(runs, 3);
        (0..t.rows())
            .find(|&k| d[k] == 3.0 && rr[k] == r3 && (j[k] - 0.3).abs() < 1e-9)
            .map(|k| (b[k], e[k], n[k] as usize))
    });
    let interval = beta.map(|(b, e, n)| {
        let h = student_t95(n.saturating_sub(2)) * e;
        (b - h, b + h, n)
    });
    let ok = check(
        "D* ∝ Ω^β: the 95 % interval of β contains 1 (3D, J 30 %)",
        match (beta, interval) {
            (Some((b, e, _)), Some((lo, hi, n))) => {
                format!(
                    "β = {} from {n} runs, 95 %: [{}, {}]",
                    plus_minus(b, e),
                    sig(lo, 3),
                    sig(hi, 3)
                )
            }
            _ => "–".into(),
        },
        interval
            .filter(|(lo, hi, n)| *n >= 3 && lo.is_finite() && hi.is_finite())
            .map(|(lo, hi, _)| lo <= 1.0 && 1.0 <= hi),
    );
    let g = group(runs, 3);
    let d30: Vec<(f64, f64)> = g.get(&30).map_or(vec![], |v| {
        v.iter()
            .map(|r| (r.fr, r.get(summary::D_OVER_SMALL_R2.name)))
            .collect()
    });
    // mean over seeds per Fr
    let mut per_fr: Vec<(f64, f64, usize)> = vec![];
    for (fr, d) in d30.iter().filter(|(_, d)| d.is_finite()) {
        match per_fr.iter_mut().find(|(f, _, _)| f == fr) {
            Some(e) => {
                e.1 += d;
                e.2 += 1;
            }
            None => per_fr.push((*fr, *d, 1)),
        }
    }
    let means: Vec<f64> = per_fr.iter().map(|(_, s, n)| s / *n as f64).collect();
    let (dmin, dmax) = (
        means.iter().copied().fold(f64::INFINITY, f64::min),
        means.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let ok_d = check(
        "D varies by less than 1.5× over Fr (3D, J 30 %)",
        if means.is_empty() {
            "–".into()
        } else {
            format!(
                "D/r̄² {} at Fr {}: max/min = {}",
                means
                    .iter()
                    .map(|d| sig(*d, 3))
                    .collect::<Vec<_>>()
                    .join(", "),
                per_fr
                    .iter()
                    .map(|(f, _, _)| format!("{f:.2}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                sig(dmax / dmin, 3)
            )
        },
        (means.len() >= 3).then_some(dmax / dmin < 1.5),
    );
    if ok == Some(false) || ok_d == Some(false) {
        notes.push(format!(
            "Why the D* exponent check fails: β = 1 means D independent of Fr. Our D/r̄² at J 30 % is {} (Fig. 7, right). These runs have R/r̄ = {}; the paper's flat D(Fr) is for R/r̄ = 40 (the reference pipeline runs one such cell).",
            d30.iter().map(|(f, d)| format!("{} at Fr {f:.2}", sig(*d, 3))).collect::<Vec<_>>().join(", "),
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
        // the mean over the seeds of a condition
        let at = |fr: f64, j: f64| {
            let v: Vec<f64> = sweep(runs, dim)
                .filter(|r| (r.fr - fr).abs() < 1e-9 && (r.j - j).abs() < 1e-9)
                .map(|r| r.get(summary::S.name))
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let mut frs: Vec<f64> = sweep(runs, dim)
            .filter(|r| (r.j - 0.3).abs() < 1e-9)
            .map(|r| r.fr)
            .collect();
        frs.sort_by(f64::total_cmp);
        frs.dedup();
        let by_fr: Vec<f64> = frs.iter().filter_map(|&fr| at(fr, 0.3)).collect();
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
    // S_2D > S_3D: a comparison at equal R/r̄, J and Fr (spec §6.3 revision);
    // a profile without such pairs cannot make it
    let pairs = pairs_2d_3d(runs, summary::S.name);
    let wins = pairs.iter().filter(|(a, b)| a > b).count();
    let ok = check(
        "S_2D > S_3D (equal R/r̄, J, Fr)",
        if pairs.is_empty() {
            "no 2D and 3D runs at equal R/r̄, J and Fr".into()
        } else {
            format!("{wins} of {} conditions", pairs.len())
        },
        (!pairs.is_empty()).then_some(wins * 5 >= pairs.len() * 4),
    );
    if ok == Some(false) {
        let m_random = |dim: u64| m_random_range(results, runs, dim);
        notes.push(format!(
            "Why S_2D ≤ S_3D here: {wins} of {} pairs. M_random over the second half of the runs: {} in 2D, {} in 3D; with M/M_random (dashed in Fig. 10) the 2D S wins in {}.",
            pairs.len(),
            m_random(2),
            m_random(3),
            pairs_random(runs)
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
                "Fr = {fr} is not classified as pure {want} everywhere: the fraction of particles in a cataract (no contact for a free fall over R/2, our CHOICE) is {} against the thresholds these results used (the parameters regime_rolling_below and regime_cataracting_above in the provenance; experiments/kiln.yaml freezes them from the calibration experiment). A mixed regime still counts as agreeing with either neighbour in Tables 1–2 (spec A.6), not here.",
                fk.join(", ")
            ));
        }
    }
    (
        ReportTable {
            id: "kiln-checks".into(),
            caption: "What the quick profile must show (issues #4 and #10), checked on these results; a check the profile cannot make says so".into(),
            header: ["trend", "found", "holds"].map(String::from).to_vec(),
            rows,
            note: None,
        },
        notes,
    )
}

/// The two-sided 95 % quantile of Student's t with `dof` degrees of freedom
/// (table for 1–30; 1.96 beyond); NaN for 0.
fn student_t95(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::NAN,
        d if d <= 30 => T[d - 1],
        _ => 1.96,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_t_quantiles() {
        assert_eq!(student_t95(8), 2.306);
        assert_eq!(student_t95(1), 12.706);
        assert_eq!(student_t95(100), 1.96);
        assert!(student_t95(0).is_nan());
    }

    #[test]
    fn monotonicity_with_inversions() {
        assert!(decreasing(&[3.0, 2.0, 1.0], 0));
        assert!(!decreasing(&[3.0, 3.5, 1.0], 0));
        assert!(decreasing(&[3.0, 3.5, 1.0], 1));
    }
}

/// Whether a run is the paper's Fr = 1, J = 30 % 3D cell at full scale
/// (R/r̄ = 40, at least 40 revolutions), which the paper's numbers describe.
fn paper_scale_cell(r: &Run) -> bool {
    r.dim == 3
        && (r.fr - 1.0).abs() < 1e-9
        && (r.j - 0.3).abs() < 1e-9
        && r.get(summary::R_OVER_R.name) >= 40.0 - 1e-9
        && r.get(summary::REVOLUTIONS.name) >= 40.0 - 1e-9
}

/// The paper-scale cell against the paper's numbers (issue #10): ⟨c⟩ at
/// n = 40 in the range Fig. 5 prints, D/R² within ×1.5 of 1.4×10⁻³ (A.6),
/// S inside the paper's 3D range (Fig. 9) and the regime of Table 1. `None`
/// when these results hold no such cell (then there is nothing to compare).
pub(super) fn paper_scale_checks(results: &Results, runs: &[Run]) -> Option<ReportTable> {
    let cells: Vec<&Run> = runs.iter().filter(|r| paper_scale_cell(r)).collect();
    if cells.is_empty() {
        return None;
    }
    let series = results.table(&series_all::TABLE).ok();
    let mut rows = vec![];
    for r in cells {
        // ⟨c⟩ at the last recorded n ≤ 40 + ½ (the series is per frame)
        let c40 = series.as_ref().and_then(|t| {
            let ks = by_task(t).get(&r.task)?.clone();
            let (n, c) = (col(t, series::N.name), col(t, series::MEAN_C.name));
            ks.iter()
                .copied()
                .filter(|&k| n[k] <= 40.5)
                .max_by(|&a, &b| n[a].total_cmp(&n[b]))
                .filter(|&k| (n[k] - 40.0).abs() < 0.5)
                .map(|k| c[k])
        });
        let (lo, hi) = (
            0.25 - super::paper::MEAN_C_FALL_BY_N40[1].0,
            0.25 - super::paper::MEAN_C_FALL_BY_N40[0].0,
        );
        let mut row = |what: String, ours: String, paper: String, ok: Option<bool>| {
            rows.push(vec![what, ours, paper, crate::verdict(ok)]);
        };
        row(
            "⟨c⟩ at n = 40 (Fig. 5)".into(),
            c40.map_or("–".into(), |c| sig(c, 4)),
            format!("{lo:.3}–{hi:.3}"),
            c40.map(|c| (lo - 1e-12..=hi + 1e-12).contains(&c)),
        );
        let d = r.get(summary::D_OVER_R2.name);
        let d7 = r.get(summary::D_OVER_R2_EQ7.name);
        let paper_d = 1.4e-3;
        row(
            "D/R² (eq. 8; eq. 7 beside it), 1/rev (A.6)".into(),
            format!(
                "{} (eq. 7: {}); ×{:.2} the paper's",
                sig(d, 3),
                sig(d7, 3),
                d / paper_d
            ),
            "1.4×10⁻³, within ×1.5".into(),
            d.is_finite()
                .then(|| d / paper_d <= 1.5 && paper_d / d <= 1.5),
        );
        let s = r.get(summary::S.name);
        let top = super::paper::s_axis_top(3);
        row(
            "S, 1/rev (Fig. 9)".into(),
            sig(s, 3),
            format!("(0, {top}]"),
            s.is_finite().then(|| s > 0.0 && s <= top),
        );
        let paper_regime = super::paper::paper_regime(3, r.j, r.fr);
        row(
            "regime (Table 1)".into(),
            r.regime.clone(),
            paper_regime.unwrap_or("–").to_string(),
            paper_regime.map(|p| super::paper::regimes_agree(&r.regime, p)),
        );
    }
    Some(ReportTable {
        id: "kiln-paper-scale".into(),
        caption: "The paper-scale cell (3D, Fr = 1, J = 30 %, R/r̄ = 40, 40 revolutions) against the paper's numbers (issue #10); the CHOICE values behind it are listed with this section".into(),
        header: ["quantity", "ours", "paper", "agrees"].map(String::from).to_vec(),
        rows,
        note: None,
    })
}
