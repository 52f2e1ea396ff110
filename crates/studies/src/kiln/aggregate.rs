//! The kiln's aggregate stage: the published tables gathered over all runs.

use super::KilnParams;
use crate::row_cells;
use contract::TableDecl;
use contract::kiln::{
    FIT, exponent, profiles, profiles_all, series, series_all, setup, setup_all, summary,
    velocity_field, velocity_field_all,
};
use pipeline::{Input, Scope, Stage, StageContext, StageError};
use store::{Cell, TableWriter, read_table};

/// Gathers the per-run tables into `results/<experiment>/`: the summary (one
/// row per run), the D* exponent per (dim, J), and the series, profiles and
/// velocity fields of every run (each row led by task, dim, Fr, J).
pub struct Aggregate;

/// Concatenate the per-run table `per_run` of every run into `all`, each row
/// led by the run's identity (`contract::kiln::RUN_ID`).
fn gather(ctx: &StageContext, per_run: &TableDecl, all: &TableDecl) -> Result<(), StageError> {
    let mut w = TableWriter::create(&ctx.out_dir.join(all.file), all.schema(), &[])?;
    for input in ctx.inputs.iter().filter(|i| i.name == per_run.file) {
        let t = read_table(&input.path)?;
        let id = identity(input)?;
        for row in 0..t.rows() {
            let mut cells = id.clone();
            cells.extend(row_cells(&t, row, per_run.columns, &input.task)?);
            w.push(&cells)?;
        }
    }
    w.finish()?;
    Ok(())
}

fn identity(input: &Input) -> Result<Vec<Cell>, StageError> {
    let p = KilnParams::read(&input.params)?;
    Ok(vec![
        Cell::Str(input.task.clone()),
        Cell::U64(p.dim),
        Cell::F64(p.Fr),
        Cell::F64(p.J),
    ])
}

impl Stage for Aggregate {
    fn kind(&self) -> &'static str {
        "rotary_kiln.aggregate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["kiln/aggregate.rs"],
            &[crate::crate_code!(analysis), crate::crate_code!(store)],
            &[
                &FIT,
                &summary::TABLE,
                &exponent::TABLE,
                &series::TABLE,
                &series_all::TABLE,
                &profiles::TABLE,
                &profiles_all::TABLE,
                &velocity_field::TABLE,
                &velocity_field_all::TABLE,
                &setup::TABLE,
                &setup_all::TABLE,
            ],
        )
    }
    fn scope(&self) -> Scope {
        Scope::Aggregate
    }
    fn after(&self) -> &'static [&'static str] {
        // simulate for the recorded setup of every run (Ω among it)
        &["simulate", "analyse"]
    }
    fn published(&self) -> &'static [TableDecl] {
        contract::kiln::PUBLISHED
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let mut w = TableWriter::create(
            &ctx.out_dir.join(summary::TABLE.file),
            summary::TABLE.schema(),
            &[],
        )?;
        // (dim, J) → (Fr, D*) for the exponent of D* ∝ Ω^β. Decision: the fit
        // variable is the dimensionless drum speed Ω/√(g/R) = √Fr, not the
        // recorded Ω in rad/s: within a (dim, J) group R is fixed, so β is the
        // same, and the table stays bit-identical to the one published before
        // Ω was recorded (ln Ω and ln √Fr differ by a constant, not in their
        // rounding). Ω itself is in setup.parquet for whoever needs rad/s.
        // grouped by (dim, R/r̄, J): a drum of another size is another series
        let mut series: std::collections::BTreeMap<(u64, u64, u64), Vec<(f64, f64)>> =
            std::collections::BTreeMap::new();
        for input in ctx.inputs.iter().filter(|i| i.name == FIT.file) {
            let t = read_table(&input.path)?;
            for row in 0..t.rows() {
                w.push(&row_cells(&t, row, summary::TABLE.columns, &input.task)?)?;
                if let (Some(dim), Some(rr), Some(j), Some(fr), Some(ds)) = (
                    t.f64(summary::DIM.name),
                    t.f64(summary::R_OVER_R.name),
                    t.f64(summary::J.name),
                    t.f64(summary::FR.name),
                    t.f64(summary::D_STAR.name),
                ) {
                    series
                        .entry((dim[row] as u64, rr[row].to_bits(), j[row].to_bits()))
                        .or_default()
                        .push((fr[row], ds[row]));
                }
            }
        }
        w.finish()?;
        let mut e = TableWriter::create(
            &ctx.out_dir.join(exponent::TABLE.file),
            exponent::TABLE.schema(),
            &[],
        )?;
        for ((dim, rbits, jbits), pts) in &series {
            let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|(_, d)| d.is_finite()).collect();
            // an exponent needs two drum speeds (replicates at one Fr give none)
            let mut speeds: Vec<u64> = pts.iter().map(|(fr, _)| fr.to_bits()).collect();
            speeds.sort_unstable();
            speeds.dedup();
            if speeds.len() < 2 {
                continue;
            }
            let omega: Vec<f64> = pts.iter().map(|(fr, _)| fr.sqrt()).collect();
            let ds: Vec<f64> = pts.iter().map(|(_, d)| *d).collect();
            let (beta, err, r2) = analysis::power_law_exponent(&omega, &ds)
                .map_err(|x| StageError::Failed(x.to_string()))?;
            e.push(&[
                Cell::U64(*dim),
                Cell::F64(f64::from_bits(*rbits)),
                Cell::F64(f64::from_bits(*jbits)),
                Cell::U64(pts.len() as u64),
                Cell::F64(beta),
                Cell::F64(err),
                Cell::F64(r2),
            ])?;
        }
        e.finish()?;
        gather(ctx, &series::TABLE, &series_all::TABLE)?;
        gather(ctx, &profiles::TABLE, &profiles_all::TABLE)?;
        gather(ctx, &velocity_field::TABLE, &velocity_field_all::TABLE)?;
        gather(ctx, &setup::TABLE, &setup_all::TABLE)?;
        Ok(())
    }
}
