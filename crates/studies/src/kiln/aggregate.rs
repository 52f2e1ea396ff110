use pipeline::{Scope, Stage, StageContext, StageError};
use store::{Cell, TableWriter, read_table};

/// `results/<experiment>/summary.parquet`: one row per run (the fit tables concatenated).
pub struct Aggregate;

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "rotary_kiln.aggregate"
    }
    fn code_fingerprint(&self) -> String {
        crate::stage_fingerprint(
            &["kiln/aggregate.rs"],
            &[analysis::CODE_FINGERPRINT, store::CODE_FINGERPRINT],
        )
    }
    fn scope(&self) -> Scope {
        Scope::Aggregate
    }
    fn after(&self) -> &'static [&'static str] {
        &["analyse"]
    }
    fn published(&self) -> &'static [&'static str] {
        &["summary.parquet", "dstar_exponent.parquet"]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let schema = store::results::kiln_summary_schema();
        let mut w = TableWriter::create(&ctx.out_dir.join("summary.parquet"), schema.clone(), &[])?;
        // (dim, J) → (Fr, D*) for the exponent of D* ∝ Ω^β (Ω ∝ √Fr)
        let mut series: std::collections::BTreeMap<(u64, u64), Vec<(f64, f64)>> =
            std::collections::BTreeMap::new();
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
                if let (Some(dim), Some(j), Some(fr), Some(ds)) =
                    (t.f64("dim"), t.f64("J"), t.f64("Fr"), t.f64("D_star"))
                {
                    series
                        .entry((dim[row] as u64, j[row].to_bits()))
                        .or_default()
                        .push((fr[row], ds[row]));
                }
                w.push(&cells)?;
            }
        }
        w.finish()?;
        let mut e = TableWriter::create(
            &ctx.out_dir.join("dstar_exponent.parquet"),
            store::results::kiln_exponent_schema(),
            &[],
        )?;
        for ((dim, jbits), pts) in &series {
            let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|(_, d)| d.is_finite()).collect();
            if pts.len() < 2 {
                continue;
            }
            let omega: Vec<f64> = pts.iter().map(|(fr, _)| fr.sqrt()).collect();
            let ds: Vec<f64> = pts.iter().map(|(_, d)| *d).collect();
            let (beta, err, r2) = analysis::power_law_exponent(&omega, &ds)
                .map_err(|x| StageError::Failed(x.to_string()))?;
            e.push(&[
                Cell::U64(*dim),
                Cell::F64(f64::from_bits(*jbits)),
                Cell::U64(pts.len() as u64),
                Cell::F64(beta),
                Cell::F64(err),
                Cell::F64(r2),
            ])?;
        }
        e.finish()?;
        Ok(())
    }
}
