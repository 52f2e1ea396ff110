//! The Azéma study's aggregate stage: the published summary (one row per
//! test) and the gathered series.

use crate::row_cells;
use contract::TableDecl;
use contract::azema::{TEST_ROW, series, summary};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{TableWriter, read_table};

pub struct Aggregate;

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "azema.aggregate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["azema/aggregate.rs"],
            &[crate::crate_code!(store)],
            &[&TEST_ROW, &summary::TABLE, &series::TABLE],
        )
    }
    fn scope(&self) -> Scope {
        Scope::Aggregate
    }
    fn after(&self) -> &'static [&'static str] {
        &["simulate", "analyse"]
    }
    fn published(&self) -> &'static [TableDecl] {
        contract::azema::PUBLISHED
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        for (from, to) in [
            (&TEST_ROW, &summary::TABLE),
            (&series::TABLE, &series::TABLE),
        ] {
            let mut w = TableWriter::create(&ctx.out_dir.join(to.file), to.schema(), &[])?;
            for input in ctx.inputs.iter().filter(|i| i.name == from.file) {
                let t = read_table(&input.path)?;
                for row in 0..t.rows() {
                    w.push(&row_cells(&t, row, to.columns, &input.task)?)?;
                }
            }
            w.finish()?;
        }
        Ok(())
    }
}
