//! Rotary kiln mixing (Finnie, Kruyt et al. 2005; spec §2, A.1–A.7), 3D and 2D.
//!
//! `simulate`: a horizontal drum (axis x, centred at x = 0, length L = (L/R)·R)
//! with truncated-lognormal particles, filled on a jittered lattice, settled,
//! coloured at n = 0 (tag bit 0: red if x ≥ 0; bit 1: black if y ≥ 0), then
//! rotated for `revolutions` at Ω = √(Fr g/R) with frames every 1/`frames_per_rev`
//! revolution. `analyse`: ⟨c⟩(n) and M(n) per frame, D by eq. (8) and eq. (7),
//! S by M = 1 − exp(−S n), the flow regime. `aggregate`: one row per run.
//!
//! CHOICEs of the spec are parameters with the spec's defaults (ρ = 2500,
//! r̄ = 2.5 mm, κ = k_n r̄/(m̄ g), Δt = Δt_crit/S, end walls co-rotating, fill
//! on a lattice of spacing 2.2 r_max, rotation started as a step at n = 0).

mod aggregate;
mod analyse;
pub mod params;
mod simulate;

pub use params::KilnParams;
use pipeline::{Stage, Study};

/// The kiln's declaration: name, parameters, published tables.
pub static DECL: contract::StudyDecl = contract::StudyDecl {
    name: "rotary_kiln",
    title: "Study 1: mixing in a horizontal rotary kiln, 3D and 2D (Finnie, Kruyt et al. 2005)",
    summary: "longitudinal diffusion D, transverse mixing speed S, flow regimes, velocity fields",
    params: KilnParams::DECLS,
    tables: contract::kiln::PUBLISHED,
};

pub struct Kiln;

impl Study for Kiln {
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
