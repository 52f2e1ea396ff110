//! The screw-conveyor stirrer (seed 002, spec §3): 2,060 Hertz–Mindlin
//! spheres in a vertical cylinder, lifted by a rotating single-flight
//! helicoid screw (a triangle mesh, as LIGGGHTS' `fix mesh/surface` +
//! `fix move/mesh rotate`).
//!
//! `simulate`: rain fill in batches with the screw at rest, settling to
//! the kinetic-energy criterion, the screw started as a step, frames every
//! `frame_interval` (spec B.3); the screw is written as STL. `analyse`: Γ(t)
//! for g = 1/L_c and g = 1/d, τ_mix and Γ_max, mobilized fraction, MSD and
//! its power law, VACF and τ_decorr, kinetic energy, overlaps (spec B.4).
//! `aggregate`: the published tables.
//!
//! Every CHOICE of spec B.1–B.6 is a parameter with the spec's default (the
//! screw's shaft, pitch, thickness, turns, clearance, handedness and sense;
//! the lid; the fill; the frame interval; the windows of the plateau, the
//! kinetic energy, the MSD fit and the VACF).

mod aggregate;
mod analyse;
mod geometry;
pub mod params;
mod simulate;

pub use params::StirrerParams;
use pipeline::{Stage, Study};

/// The stirrer study's declaration: name, parameters, published tables.
pub static DECL: contract::StudyDecl = contract::StudyDecl {
    name: "stirrer",
    title: "Study 2: screw-conveyor stirrer (Hertz–Mindlin)",
    summary: "mixing index Γ(t), τ_mix, MSD power law and VACF",
    params: StirrerParams::DECLS,
    tables: contract::stirrer::PUBLISHED,
};

pub struct Stirrer;

impl Study for Stirrer {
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
    fn check(&self, params: &pipeline::Params) -> Vec<(&'static str, String)> {
        match StirrerParams::read(params) {
            Ok(p) => geometry::Geometry::of(p).problems(),
            // a value of the wrong type is the loader's own problem
            Err(_) => vec![],
        }
    }
}
