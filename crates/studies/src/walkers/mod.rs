//! A synthetic study that exercises the pipeline without the engine: 1D
//! random walkers with a known diffusion coefficient D. `simulate` writes
//! their positions as frames, `analyse` fits D from the mean squared
//! displacement (linear regression and an argmin fit), `aggregate` collects
//! one row per grid point into `results/<experiment>/summary.parquet`.

mod aggregate;
mod analyse;
mod simulate;

use pipeline::{Stage, Study};

pub struct RandomWalkers;

impl Study for RandomWalkers {
    fn name(&self) -> &'static str {
        "random_walkers"
    }
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
        vec![
            ("simulate", Box::new(simulate::Simulate)),
            ("analyse", Box::new(analyse::Analyse)),
            ("aggregate", Box::new(aggregate::Aggregate)),
        ]
    }
}
