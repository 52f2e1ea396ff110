//! The Kruyt study's analyse stage: one test's series summarised (peak and
//! steady strength, dilatancy, stress–force–fabric, energies, servo error;
//! `analysis::biaxial`) into one row, `test.parquet`.

use super::KruytParams;
use analysis::biaxial::{BiaxialSeries, summarise};
use contract::kruyt::{TEST_ROW, series, setup};
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{Cell, Table, TableWriter, read_table};

pub struct Analyse;

fn column(t: &Table, c: store::Column, file: &str) -> Result<Vec<f64>, StageError> {
    t.f64(c.name)
        .ok_or_else(|| StageError::Failed(format!("{file}: no column {}", c.name)))
}

impl Stage for Analyse {
    fn kind(&self) -> &'static str {
        "kruyt.analyse"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["kruyt/analyse.rs", "kruyt/params.rs"],
            &[crate::crate_code!(analysis), crate::crate_code!(store)],
            &[&series::TABLE, &setup::TABLE, &TEST_ROW],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &["simulate"]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let p = KruytParams::read(ctx.params)?;
        let find = |name: &str| {
            ctx.inputs
                .iter()
                .find(|i| i.name == name)
                .ok_or_else(|| StageError::Failed(format!("no {name} input")))
        };
        let si = find(series::TABLE.file)?;
        let t = read_table(&si.path)?;
        let f = series::TABLE.file;
        let c = |col| column(&t, col, f);
        let (es, ev, pp, q) = (
            c(series::EPS_S)?,
            c(series::EPS_V)?,
            c(series::P)?,
            c(series::Q)?,
        );
        let qp: Vec<f64> = q.iter().zip(&pp).map(|(q, p)| q / p).collect();
        let (ac, an, at) = (c(series::A_C)?, c(series::A_N)?, c(series::A_T)?);
        let half: Vec<f64> = (0..ac.len())
            .map(|k| 0.5 * (ac[k] + an[k] + at[k]))
            .collect();
        let (df, dd) = (c(series::D_FRIC)?, c(series::D_DAMP)?);
        let diss: Vec<f64> = df.iter().zip(&dd).map(|(a, b)| a + b).collect();
        let (un, ut, w, ek) = (
            c(series::U_N)?,
            c(series::U_T)?,
            c(series::W)?,
            c(series::E_KIN)?,
        );
        let (phi, z, e1, pw) = (
            c(series::PHI)?,
            c(series::Z)?,
            c(series::EPS_1)?,
            c(series::P_WINDOW)?,
        );
        let sum = summarise(
            &BiaxialSeries {
                eps_s: &es,
                eps_v: &ev,
                qp: &qp,
                phi: &phi,
                z: &z,
                half_sum_a: &half,
                u_n: &un,
                u_t: &ut,
                work: &w,
                dissipation: &diss,
                e_kin: &ek,
            },
            p.steady_from_eps_s,
            p.peak_window as usize,
            p.slope_window as usize,
        )
        .map_err(|e| StageError::Failed(e.to_string()))?;
        // the servo's record: mean p per output interval, after its start-up
        // (the first two intervals, where the lateral rate settles from the
        // isotropic preparation to the test's)
        let p_error = e1
            .iter()
            .zip(&pw)
            .filter(|(e, _)| **e > 2.0 * p.output_strain * (1.0 + 1e-9))
            .map(|(_, x)| (x - p.p0).abs() / p.p0)
            .fold(0.0, f64::max);
        let st = read_table(&find(setup::TABLE.file)?.path)?;
        let phi0 = column(&st, setup::PHI0, setup::TABLE.file)?
            .first()
            .copied()
            .unwrap_or(f64::NAN);
        let mut out =
            TableWriter::create(&ctx.out_dir.join(TEST_ROW.file), TEST_ROW.schema(), &[])?;
        out.push(&[
            Cell::Str(ctx.task_id.to_string()),
            Cell::F64(p.mu),
            Cell::Str(p.state.clone()),
            Cell::U64(p.n_particles),
            Cell::U64(ctx.seed),
            Cell::F64(p.inertial_number),
            Cell::F64(sum.qp_peak),
            Cell::F64(sum.eps_s_peak),
            Cell::F64(sum.qp_inf),
            Cell::F64(sum.qp_inf_stderr),
            Cell::F64(sum.phi_inf),
            Cell::F64(sum.z_inf),
            Cell::F64(sum.dilatancy_peak),
            Cell::F64(sum.sfa_lhs),
            Cell::F64(sum.sfa_rhs),
            Cell::F64(sum.ut_over_un_mean),
            Cell::F64(sum.ut_over_un_cv),
            Cell::F64(sum.du_dw_late),
            Cell::F64(sum.d_over_w_late),
            Cell::F64(sum.energy_closure),
            Cell::F64(p_error),
            Cell::F64(p.steady_from_eps_s),
            Cell::F64(phi0),
        ])?;
        out.finish()?;
        (ctx.progress)(1.0);
        Ok(())
    }
}
