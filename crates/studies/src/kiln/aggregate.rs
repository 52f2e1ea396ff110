use pipeline::{Scope, Stage, StageContext, StageError};
use store::{Cell, TableWriter, read_table};

/// `results/<experiment>/summary.parquet`: one row per run (the fit tables concatenated).
pub struct Aggregate;

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "rotary_kiln.aggregate"
    }
    fn code_fingerprint(&self) -> String {
        crate::stage_fingerprint(&["kiln/aggregate.rs"], &[store::CODE_FINGERPRINT])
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
        let schema = store::results::kiln_summary_schema();
        let mut w = TableWriter::create(&ctx.out_dir.join("summary.parquet"), schema.clone(), &[])?;
        for input in ctx.inputs.iter().filter(|i| i.name == "fit.parquet") {
            let t = read_table(&input.path)?;
            for row in 0..t.rows() {
                let mut cells = vec![];
                for c in &schema.columns {
                    let cell = match (c.ty, t.columns.get(c.name)) {
                        (store::ColType::Str, Some(store::ColumnData::Str(v))) => {
                            Cell::Str(v[row].clone())
                        }
                        (store::ColType::U64, Some(store::ColumnData::U64(v))) => Cell::U64(v[row]),
                        (store::ColType::F64, Some(store::ColumnData::F64(v))) => Cell::F64(v[row]),
                        _ => {
                            return Err(StageError::Failed(format!(
                                "{}: column {} missing or mistyped",
                                input.task, c.name
                            )));
                        }
                    };
                    cells.push(cell);
                }
                w.push(&cells)?;
            }
        }
        w.finish()?;
        Ok(())
    }
}
