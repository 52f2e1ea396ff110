use pipeline::{Scope, Stage, StageContext, StageError};
use store::{Cell, TableWriter, read_table, results::walkers_summary_schema};

/// One row per grid point, published as `results/<experiment>/summary.parquet`.
pub struct Aggregate;

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "random_walkers.aggregate"
    }
    fn code_fingerprint(&self) -> String {
        crate::stage_fingerprint(&["walkers/aggregate.rs"], &[store::CODE_FINGERPRINT])
    }
    fn scope(&self) -> Scope {
        Scope::Aggregate
    }
    fn after(&self) -> &'static [&'static str] {
        &["analyse"]
    }
    fn published(&self) -> &'static [&'static str] {
        &["summary.parquet"]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let mut w = TableWriter::create(
            &ctx.out_dir.join("summary.parquet"),
            walkers_summary_schema(),
            &[],
        )?;
        for input in ctx.inputs.iter().filter(|i| i.name == "diffusion.parquet") {
            let t = read_table(&input.path)?;
            let get = |c: &str| {
                t.f64(c)
                    .and_then(|v| v.first().copied())
                    .ok_or_else(|| StageError::Failed(format!("{}: no {c}", input.task)))
            };
            let (dt, df) = (get("D_true")?, get("D_fit")?);
            w.push(&[
                Cell::Str(input.task.clone()),
                Cell::U64(get("walkers")? as u64),
                Cell::U64(get("seed")? as u64),
                Cell::F64(dt),
                Cell::F64(df),
                Cell::F64(get("D_fit_stderr")?),
                Cell::F64(get("D_linear")?),
                Cell::F64(df / dt - 1.0),
            ])?;
        }
        w.finish()?;
        Ok(())
    }
}
