//! The walkers' analyse stage: D from the mean squared displacement.

use super::WalkerParams;
use contract::walkers::diffusion;
use pipeline::{Scope, Stage, StageContext, StageError};
use store::frames::frame;
use store::{Cell, TableWriter, read_table};

/// D from the MSD of the frames: linear regression and an argmin fit.
pub struct Analyse;

impl Stage for Analyse {
    fn kind(&self) -> &'static str {
        "random_walkers.analyse"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["walkers/analyse.rs"],
            &[crate::crate_code!(analysis), crate::crate_code!(store)],
            &[&diffusion::TABLE],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &["simulate"]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let input = ctx
            .inputs
            .iter()
            .find(|i| i.name == store::frames::FRAMES_FILE)
            .ok_or_else(|| StageError::Failed("no frames input".into()))?;
        let t = read_table(&input.path)?;
        let time = t
            .f64(frame::TIME.name)
            .ok_or_else(|| StageError::Failed("frames without time".into()))?;
        let x = t
            .f64(frame::X.name)
            .ok_or_else(|| StageError::Failed("frames without x".into()))?;
        let p = WalkerParams::read(ctx.params)?;
        let n = p.walkers as usize;
        let frames = time.len() / n.max(1);
        let x0 = &x[..n];
        let mut ts = vec![];
        let mut msd = vec![];
        for f in 1..frames {
            ts.push(time[f * n]);
            msd.push(analysis::diffusion::msd(x0, &x[f * n..(f + 1) * n]) / n as f64);
        }
        let d_true = p.D;
        let fit = analysis::diffusion::fit_msd(&ts, &msd, 1, 100.0 * d_true)
            .map_err(|e| StageError::Failed(e.to_string()))?;
        let mut w = TableWriter::create(
            &ctx.out_dir.join(diffusion::TABLE.file),
            diffusion::TABLE.schema(),
            &[],
        )?;
        w.push(&[
            Cell::U64(n as u64),
            Cell::U64(ctx.seed),
            Cell::F64(d_true),
            Cell::F64(fit.d_linear),
            Cell::F64(fit.d_linear_stderr),
            Cell::F64(fit.d_fit.value),
            Cell::F64(fit.d_fit.stderr),
            Cell::F64(fit.d_fit.rms),
        ])?;
        w.finish()?;
        (ctx.progress)(1.0);
        Ok(())
    }
}
