//! The walkers' aggregate stage: one summary row per grid point.

use contract::walkers::{diffusion, summary};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{Cell, Column, TableWriter, read_table};

/// One row per grid point, published as `results/<experiment>/summary.parquet`.
pub struct Aggregate;

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "random_walkers.aggregate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["walkers/aggregate.rs"],
            &[crate::crate_code!(store)],
            &[&diffusion::TABLE, &summary::TABLE],
        )
    }
    fn scope(&self) -> Scope {
        Scope::Aggregate
    }
    fn after(&self) -> &'static [&'static str] {
        &["analyse"]
    }
    fn published(&self) -> &'static [contract::TableDecl] {
        contract::walkers::PUBLISHED
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let mut w = TableWriter::create(
            &ctx.out_dir.join(summary::TABLE.file),
            summary::TABLE.schema(),
            &[],
        )?;
        for input in ctx
            .inputs
            .iter()
            .filter(|i| i.name == diffusion::TABLE.file)
        {
            let t = read_table(&input.path)?;
            let get = |c: Column| {
                t.f64(c.name)
                    .and_then(|v| v.first().copied())
                    .ok_or_else(|| StageError::Failed(format!("{}: no {}", input.task, c.name)))
            };
            let (dt, df) = (get(diffusion::D_TRUE)?, get(diffusion::D_FIT)?);
            w.push(&[
                Cell::Str(input.task.clone()),
                Cell::U64(get(diffusion::WALKERS)? as u64),
                Cell::U64(get(diffusion::SEED)? as u64),
                Cell::F64(dt),
                Cell::F64(df),
                Cell::F64(get(diffusion::D_FIT_STDERR)?),
                Cell::F64(get(diffusion::D_LINEAR)?),
                Cell::F64(df / dt - 1.0),
            ])?;
        }
        w.finish()?;
        Ok(())
    }
}
