//! The Azéma study's analyse stage: one test's outputs summarised into one
//! row (`test.parquet`, the summary's columns): the peak and steady (residual
//! state) means of the strength, packing fraction, coordination,
//! anisotropies by both methods, partials and stress partition by contact
//! type, and the checks' quantities (stress match, two-point share, I).

use super::AzemaParams;
use contract::azema::{TEST_ROW, detail, series, setup};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{Cell, Table, TableWriter, read_table};

pub struct Analyse;

fn column(t: &Table, c: store::Column, file: &str) -> Result<Vec<f64>, StageError> {
    t.f64(c.name)
        .ok_or_else(|| StageError::Failed(format!("{file}: no column {}", c.name)))
}

/// Mean of `v` over the rows of `steady`.
fn mean_over(v: &[f64], steady: &[bool]) -> f64 {
    let (s, n) = v
        .iter()
        .zip(steady)
        .filter(|(_, k)| **k)
        .fold((0.0, 0usize), |(s, n), (x, _)| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

impl Stage for Analyse {
    fn kind(&self) -> &'static str {
        "azema.analyse"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["azema/analyse.rs", "azema/params.rs"],
            &[crate::crate_code!(store)],
            &[&series::TABLE, &detail::TABLE, &setup::TABLE, &TEST_ROW],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &["simulate"]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let p = AzemaParams::read(ctx.params)?;
        let read = |name: &str| {
            let i = ctx
                .inputs
                .iter()
                .find(|i| i.name == name)
                .ok_or_else(|| StageError::Failed(format!("no {name} input")))?;
            Ok::<_, StageError>(read_table(&i.path)?)
        };
        let (se, de, st) = (
            read(series::TABLE.file)?,
            read(detail::TABLE.file)?,
            read(setup::TABLE.file)?,
        );
        let s = |c| column(&se, c, series::TABLE.file);
        let d = |c| column(&de, c, detail::TABLE.file);
        let eq = s(series::EPS_Q)?;
        let last = eq.last().copied().unwrap_or(f64::NAN);
        // the residual state: from steady_from on (or the last fifth of a
        // test that ends before it: smoke)
        let from = if last >= p.steady_from {
            p.steady_from
        } else {
            0.8 * last
        };
        let steady: Vec<bool> = eq.iter().map(|&e| e >= from - 1e-9).collect();
        if !steady.iter().any(|&k| k) {
            return Err(StageError::Failed("no output in the steady window".into()));
        }
        let m = |v: Vec<f64>| mean_over(&v, &steady);
        let sinphi = s(series::SINPHI)?;
        let peak = sinphi.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let max_of = |v: Vec<f64>| v.into_iter().fold(f64::NEG_INFINITY, f64::max);
        let setup_f =
            |c| column(&st, c, setup::TABLE.file).map(|v| v.first().copied().unwrap_or(f64::NAN));
        let mut row = vec![
            Cell::Str(ctx.task_id.to_string()),
            Cell::F64(p.alpha),
            Cell::F64(p.m_star),
            Cell::F64(setup_f(setup::M_REACHED)?),
            Cell::U64(p.n_particles),
            Cell::F64(setup_f(setup::RHO_ISO)?),
            Cell::F64(setup_f(setup::Z_ISO)?),
            Cell::F64(peak),
            Cell::F64(mean_over(&sinphi, &steady)),
            Cell::F64(m(s(series::RHO)?)),
            Cell::F64(m(s(series::Z)?)),
        ];
        for c in [
            series::A_C,
            series::A_LN,
            series::A_LT,
            series::A_FN,
            series::A_FT,
        ] {
            row.push(Cell::F64(m(s(c)?)));
        }
        for c in [
            detail::A_C_FIT,
            detail::A_LN_FIT,
            detail::A_LT_FIT,
            detail::A_FN_FIT,
            detail::A_FT_FIT,
        ] {
            row.push(Cell::F64(m(d(c)?)));
        }
        for c in [
            series::SINPHI_DD,
            series::SINPHI_DR,
            series::SINPHI_RR,
            series::K_DD,
            series::K_DR,
            series::K_RR,
        ] {
            row.push(Cell::F64(m(s(c)?)));
        }
        // the summary lists the partials by quantity, then type
        for q in [
            [detail::A_C_DD, detail::A_C_DR, detail::A_C_RR],
            [detail::A_LN_DD, detail::A_LN_DR, detail::A_LN_RR],
            [detail::A_LT_DD, detail::A_LT_DR, detail::A_LT_RR],
            [detail::A_FN_DD, detail::A_FN_DR, detail::A_FN_RR],
            [detail::A_FT_DD, detail::A_FT_DR, detail::A_FT_RR],
        ] {
            for c in q {
                row.push(Cell::F64(m(d(c)?)));
            }
        }
        row.extend([
            // the static packing's (the first output, before the top wall
            // has moved): in a sheared state at finite I the walls also
            // carry the particles' inertia
            Cell::F64(
                s(series::STRESS_MATCH)?
                    .first()
                    .copied()
                    .unwrap_or(f64::NAN),
            ),
            Cell::F64(m(d(detail::TWO_POINT)?)),
            Cell::F64(max_of(s(series::INERTIAL)?)),
            Cell::F64(from),
            Cell::F64(last),
        ]);
        let mut out =
            TableWriter::create(&ctx.out_dir.join(TEST_ROW.file), TEST_ROW.schema(), &[])?;
        out.push(&row)?;
        out.finish()?;
        (ctx.progress)(1.0);
        Ok(())
    }
}
