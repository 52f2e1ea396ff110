use super::tables;
use pipeline::{Input, ParamsExt, Scope, Stage, StageContext, StageError};
use store::{Cell, ColType, ColumnData, Table, TableSchema, TableWriter, read_table};

/// Gathers the per-run tables into `results/<experiment>/`: the summary (one
/// row per run), the D* exponent per (dim, J), and the series, profiles and
/// velocity fields of every run (each row led by task, dim, Fr, J).
pub struct Aggregate;

/// The cells of row `row` of `t` in the order of `schema` (columns missing from
/// `t` are an error naming the task).
fn row_cells(
    t: &Table,
    row: usize,
    schema: &TableSchema,
    task: &str,
) -> Result<Vec<Cell>, StageError> {
    schema
        .columns
        .iter()
        .map(|c| match (c.ty, t.columns.get(c.name)) {
            (ColType::Str, Some(ColumnData::Str(v))) => Ok(Cell::Str(v[row].clone())),
            (ColType::U64, Some(ColumnData::U64(v))) => Ok(Cell::U64(v[row])),
            (ColType::F64, Some(ColumnData::F64(v))) => Ok(Cell::F64(v[row])),
            _ => Err(StageError::Failed(format!(
                "{task}: column {} missing or mistyped",
                c.name
            ))),
        })
        .collect()
}

/// Concatenate the input `name` of every run, each row led by the run's identity.
fn gather(
    ctx: &StageContext,
    name: &str,
    per_run: TableSchema,
    out_name: &'static str,
) -> Result<(), StageError> {
    let schema = tables::gathered(&per_run, out_name);
    let mut w = TableWriter::create(
        &ctx.out_dir.join(format!("{out_name}.parquet")),
        schema,
        &[],
    )?;
    for input in ctx.inputs.iter().filter(|i| i.name == name) {
        let t = read_table(&input.path)?;
        let id = identity(input)?;
        for row in 0..t.rows() {
            let mut cells = id.clone();
            cells.extend(row_cells(&t, row, &per_run, &input.task)?);
            w.push(&cells)?;
        }
    }
    w.finish()?;
    Ok(())
}

fn identity(input: &Input) -> Result<Vec<Cell>, StageError> {
    let p = &input.params;
    Ok(vec![
        Cell::Str(input.task.clone()),
        Cell::U64(p.usize("dim")? as u64),
        Cell::F64(p.f64("Fr")?),
        Cell::F64(p.f64("J")?),
    ])
}

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "rotary_kiln.aggregate"
    }
    fn code_fingerprint(&self) -> String {
        crate::stage_fingerprint(
            &["kiln/aggregate.rs", "kiln/tables.rs"],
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
        &[
            "summary.parquet",
            "dstar_exponent.parquet",
            "series.parquet",
            "profiles.parquet",
            "velocity_field.parquet",
        ]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let schema = tables::summary();
        let mut w = TableWriter::create(&ctx.out_dir.join("summary.parquet"), schema.clone(), &[])?;
        // (dim, J) → (Fr, D*) for the exponent of D* ∝ Ω^β (Ω ∝ √Fr)
        let mut series: std::collections::BTreeMap<(u64, u64), Vec<(f64, f64)>> =
            std::collections::BTreeMap::new();
        for input in ctx.inputs.iter().filter(|i| i.name == "fit.parquet") {
            let t = read_table(&input.path)?;
            for row in 0..t.rows() {
                w.push(&row_cells(&t, row, &schema, &input.task)?)?;
                if let (Some(dim), Some(j), Some(fr), Some(ds)) =
                    (t.f64("dim"), t.f64("J"), t.f64("Fr"), t.f64("D_star"))
                {
                    series
                        .entry((dim[row] as u64, j[row].to_bits()))
                        .or_default()
                        .push((fr[row], ds[row]));
                }
            }
        }
        w.finish()?;
        let mut e = TableWriter::create(
            &ctx.out_dir.join("dstar_exponent.parquet"),
            tables::exponent(),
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
        gather(ctx, "series.parquet", tables::series(), "series")?;
        gather(ctx, "profiles.parquet", tables::profiles(), "profiles")?;
        gather(
            ctx,
            "velocity_field.parquet",
            tables::velocity_field(),
            "velocity_field",
        )?;
        Ok(())
    }
}
