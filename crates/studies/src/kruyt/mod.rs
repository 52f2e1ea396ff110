//! Kruyt (& Rothenburg): 2D biaxial tests of polydisperse disks in a
//! periodic cell at various interparticle friction μ, dense and loose
//! (spec §5, seed 000 slides 1–12).
//!
//! `simulate`: a gas of lognormal disks in a periodic square cell
//! (`dem::domain`), compacted isotropically to p₀ with μ = 0 (dense) or
//! μ = 10 (loose), the test μ set and the packing relaxed by quenches, then a
//! biaxial test: ε̇₁ constant (I = ε̇₁√(m̄/p₀)), the lateral axis
//! servo-controlled so that p = p₀, to ε₁ = `eps1_end`, one output every
//! Δε₁ with the contact stress, the fabric and force anisotropies (tensor
//! method, `analysis::fabric`), the elastic energies, the work and the
//! dissipation (the engine's ledger), E_kin, Z and φ. `analyse`: peak and
//! steady strength, dilatancy at the peak, stress–force–fabric, U_t/U_n,
//! dU/dW, D/W, energy closure and the servo's error (`analysis::biaxial`).
//! `aggregate`: the published summary and series, and the strength–dilatancy
//! fit per state.
//!
//! Every CHOICE of spec D.1/D.4 is a parameter with the spec's default
//! (lognormal radii 0.25 truncated to [0.5, 2] r̄, k_t/k_n = 0.5, κ = 10³,
//! e = 0.5 with no tangential or global damping, μ = 10 for ∞, the
//! preparation); the servo is ours (feed-forward + PI, gains in params.rs).

mod aggregate;
mod analyse;
pub mod params;
mod simulate;

pub use params::KruytParams;
use pipeline::{Stage, Study};

/// The Kruyt study's declaration: name, parameters, published tables.
pub static DECL: contract::StudyDecl = contract::StudyDecl {
    name: "kruyt",
    title: "Study 4: 2D biaxial tests of disks at various friction (Kruyt)",
    summary: "strength, dilatancy, stress–force–fabric relation, energy and dissipation",
    params: KruytParams::DECLS,
    tables: contract::kruyt::PUBLISHED,
};

pub struct Kruyt;

impl Study for Kruyt {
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
