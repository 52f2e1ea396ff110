//! The Kruyt study's aggregate stage: the published summary (one row per
//! test), the gathered series, and the strength–dilatancy fit per state.

use crate::row_cells;
use contract::TableDecl;
use contract::kruyt::{TEST_ROW, dilatancy, series, summary};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{Cell, TableWriter, read_table};

pub struct Aggregate;

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "kruyt.aggregate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["kruyt/aggregate.rs"],
            &[crate::crate_code!(analysis), crate::crate_code!(store)],
            &[
                &TEST_ROW,
                &summary::TABLE,
                &series::TABLE,
                &dilatancy::TABLE,
            ],
        )
    }
    fn scope(&self) -> Scope {
        Scope::Aggregate
    }
    fn after(&self) -> &'static [&'static str] {
        &["simulate", "analyse"]
    }
    fn published(&self) -> &'static [TableDecl] {
        contract::kruyt::PUBLISHED
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let mut w = TableWriter::create(
            &ctx.out_dir.join(summary::TABLE.file),
            summary::TABLE.schema(),
            &[],
        )?;
        // state → (x = (q/p)_peak − (q/p)_∞, y = (−dε_V/dε_S)_peak) per test
        let mut points: std::collections::BTreeMap<String, Vec<(f64, f64)>> = Default::default();
        for input in ctx.inputs.iter().filter(|i| i.name == TEST_ROW.file) {
            let t = read_table(&input.path)?;
            for row in 0..t.rows() {
                let cells = row_cells(&t, row, summary::TABLE.columns, &input.task)?;
                let get = |c: store::Column| t.f64(c.name).map(|v| v[row]);
                if let (Some(Cell::Str(state)), Some(pk), Some(inf), Some(d)) = (
                    cells.get(2),
                    get(summary::QP_PEAK),
                    get(summary::QP_INF),
                    get(summary::DILATANCY_PEAK),
                ) && (pk - inf).is_finite()
                    && d.is_finite()
                {
                    points.entry(state.clone()).or_default().push((pk - inf, d));
                }
                w.push(&cells)?;
            }
        }
        w.finish()?;
        let mut fit = TableWriter::create(
            &ctx.out_dir.join(dilatancy::TABLE.file),
            dilatancy::TABLE.schema(),
            &[],
        )?;
        for (state, pts) in &points {
            let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
            if let Some((alpha, err, r2)) = analysis::biaxial::fit_through_origin(&x, &y) {
                fit.push(&[
                    Cell::Str(state.clone()),
                    Cell::U64(pts.len() as u64),
                    Cell::F64(alpha),
                    Cell::F64(err),
                    Cell::F64(r2),
                ])?;
            }
        }
        fit.finish()?;
        let mut all = TableWriter::create(
            &ctx.out_dir.join(series::TABLE.file),
            series::TABLE.schema(),
            &[],
        )?;
        for input in ctx.inputs.iter().filter(|i| i.name == series::TABLE.file) {
            let t = read_table(&input.path)?;
            for row in 0..t.rows() {
                all.push(&row_cells(&t, row, series::TABLE.columns, &input.task)?)?;
            }
        }
        all.finish()?;
        Ok(())
    }
}
