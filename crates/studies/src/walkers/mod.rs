//! A synthetic study that exercises the pipeline without the engine: 1D
//! random walkers with a known diffusion coefficient D. `simulate` writes
//! their positions as frames, `analyse` fits D from the mean squared
//! displacement (linear regression and an argmin fit), `aggregate` collects
//! one row per grid point into `results/<experiment>/summary.parquet`.

mod aggregate;
mod analyse;
pub mod params;
mod simulate;

pub use params::WalkerParams;
use pipeline::{Stage, Study};

/// The walkers' declaration: name, parameters, published tables.
pub static DECL: contract::StudyDecl = contract::StudyDecl {
    name: "random_walkers",
    title: "Check study: random walkers with a known diffusion coefficient",
    summary: "the diffusion coefficient recovered by the MSD fits",
    params: WalkerParams::DECLS,
    tables: contract::walkers::PUBLISHED,
};

pub struct RandomWalkers;

impl Study for RandomWalkers {
    fn decl(&self) -> &'static contract::StudyDecl {
        &DECL
    }
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
        vec![
            ("simulate", Box::new(simulate::Simulate)),
            ("analyse", Box::new(analyse::Analyse)),
            ("aggregate", Box::new(aggregate::Aggregate)),
        ]
    }
}
