//! The walkers' simulate stage: Gaussian 1D walks written as frames.

use super::WalkerParams;
use pipeline::{Scope, Stage, StageContext, StageError};
use store::{ParticleRow, SimWriter};

/// Gaussian 1D walkers: x += √(2 D dt) ξ per step, frames every `frame_every` steps.
pub struct Simulate;

impl Stage for Simulate {
    fn kind(&self) -> &'static str {
        "random_walkers.simulate"
    }
    fn code(&self) -> pipeline::Code {
        crate::stage_code(
            &["walkers/simulate.rs"],
            &[crate::crate_code!(dem), crate::crate_code!(store)],
            &[],
        )
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &[]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        let p = WalkerParams::read(ctx.params)?;
        let (n, d, dt) = (p.walkers as usize, p.D, p.dt);
        let (steps, every) = (p.steps as usize, p.frame_every.max(1) as usize);
        let mut rng = dem::rng::Rng::new(ctx.seed);
        let mut x = vec![0.0f64; n];
        let mut w = SimWriter::create(
            ctx.out_dir,
            false,
            &[("repro.task".into(), ctx.task_id.into())],
        )?;
        let sigma = (2.0 * d * dt).sqrt();
        for s in 0..=steps {
            if s > 0 {
                for xi in x.iter_mut() {
                    *xi += sigma * rng.normal();
                }
            }
            if s % every == 0 {
                w.frame(
                    s as f64 * dt,
                    x.iter().enumerate().map(|(k, &xk)| ParticleRow {
                        id: k as u64,
                        position: [xk, 0.0, 0.0],
                        velocity: [0.0; 3],
                        omega: [0.0; 3],
                        radius: 0.0,
                        species: 0,
                        tag: 0,
                        angle: 0.0,
                        length: 0.0,
                    }),
                )?;
                (ctx.progress)(s as f64 / steps.max(1) as f64);
            }
        }
        w.finish()?;
        Ok(())
    }
}
