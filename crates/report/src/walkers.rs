//! The random-walker check study: fitted D against the true D.

use crate::table::{ReportTable, plus_minus};
use crate::{Block, Figure, Mark, Panel, Section, SectionInput, Series};
use contract::walkers::summary;

pub fn section(input: &SectionInput) -> Section {
    let results = &input.results;
    let rel = summary::TABLE.file;
    let mut s = Section {
        id: input.experiment.to_string(),
        title: input.decl.title.to_string(),
        provenance: results.provenance(rel),
        blocks: vec![Block::Text(
            "Not a paper figure: Brownian walkers with a known D run through the same fit code as the kiln's D (MSD slope, argmin). The fitted D must lie on the identity line.".into(),
        )],
    };
    let t = match results.table(&summary::TABLE) {
        Ok(t) => t,
        Err(reason) => {
            s.blocks.push(Block::Missing {
                what: "D_fit vs D_true".into(),
                reason,
            });
            return s;
        }
    };
    let nan = |c: &str| t.f64(c).unwrap_or_else(|| vec![f64::NAN; t.rows()]);
    let (d_true, d_fit, d_err, rel_err) = (
        nan(summary::D_TRUE.name),
        nan(summary::D_FIT.name),
        nan(summary::D_FIT_STDERR.name),
        nan(summary::RELATIVE_ERROR.name),
    );
    let pts: Vec<(f64, f64)> = d_true.iter().copied().zip(d_fit.iter().copied()).collect();
    let lo = d_true.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = d_true.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    s.blocks.push(Block::Figure(Figure {
        id: "walkers_d_fit".into(),
        regenerates: "no paper figure (a check of the fitting code)".into(),
        caption: "Fitted D against the D the walkers were given, with standard errors; the identity line is exact.".into(),
        panels: vec![Panel {
            title: "Random walkers: fitted vs true D".into(),
            x_label: "D_true (m²/s)".into(),
            y_label: "D_fit (m²/s)".into(),
            x_log: true,
            y_log: true,
            series: vec![
                Series::ours("ours: D_fit", pts, Mark::Points).with_errors(d_err.clone()),
                Series::reference("exact: D_fit = D_true", vec![(lo, lo), (hi, hi)], Mark::Dashed),
            ],
            ..Default::default()
        }],
    }));
    let seeds = t.f64("seed").unwrap_or_default();
    s.blocks.push(Block::Table(ReportTable {
        id: "walkers-fits".into(),
        caption: "Random walkers: fitted D per run".into(),
        header: ["D_true (m²/s)", "seed", "D_fit (m²/s)", "relative error"]
            .map(String::from)
            .to_vec(),
        rows: (0..t.rows())
            .map(|k| {
                vec![
                    format!("{:e}", d_true[k]),
                    seeds.get(k).map_or("–".into(), |v| format!("{v}")),
                    plus_minus(d_fit[k], d_err[k]),
                    format!("{:.2} %", 100.0 * rel_err[k]),
                ]
            })
            .collect(),
        note: None,
    }));
    s
}
