//! The stirrer's aggregate stage: the published summary (one row per run),
//! the gathered series, stationary VACFs and settled-bed overlap profiles,
//! and the screw's STL.

use crate::row_cells;
use contract::TableDecl;
use contract::stirrer::{RUN_ROW, SCREW, overlap_profile, series, summary, vacf};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{TableWriter, read_table};

pub struct Aggregate;

/// Every row of the inputs named `from` (in input order) into `into`.
fn gather(ctx: &StageContext, from: &TableDecl, into: &TableDecl) -> Result<(), StageError> {
    let mut w = TableWriter::create(&ctx.out_dir.join(into.file), into.schema(), &[])?;
    for input in ctx.inputs.iter().filter(|i| i.name == from.file) {
        let t = read_table(&input.path)?;
        for row in 0..t.rows() {
            w.push(&row_cells(&t, row, into.columns, &input.task)?)?;
        }
    }
    w.finish()?;
    Ok(())
}

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "stirrer.aggregate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["stirrer/aggregate.rs"],
            &[crate::crate_code!(store)],
            &[
                &RUN_ROW,
                &summary::TABLE,
                &series::TABLE,
                &vacf::TABLE,
                &overlap_profile::TABLE,
                &SCREW,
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
        contract::stirrer::PUBLISHED
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        gather(ctx, &RUN_ROW, &summary::TABLE)?;
        gather(ctx, &series::TABLE, &series::TABLE)?;
        gather(ctx, &vacf::TABLE, &vacf::TABLE)?;
        gather(ctx, &overlap_profile::TABLE, &overlap_profile::TABLE)?;
        // the screw of the first run (the shipped grids share one screw;
        // each run's own is among its simulate task's outputs)
        if let Some(stl) = ctx.inputs.iter().find(|i| i.name == SCREW.file) {
            std::fs::copy(&stl.path, ctx.out_dir.join(SCREW.file))
                .map_err(|e| StageError::Failed(format!("{}: {e}", stl.path.display())))?;
        }
        Ok(())
    }
}
