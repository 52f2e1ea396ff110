//! `scenario` — the single-simulation file format of `repro sim`.
//!
//! A scenario names the dimension, duration, time step, gravity, materials,
//! the contact law (with per-pair overrides), explicit particles and/or random
//! packings, walls and output intervals. [`load`] checks the whole file and
//! reports every problem at once (file, line, column, key); [`Scenario::build`]
//! turns it into a [`dem::World`], refusing a time step above the stability
//! limit and overlapping explicit particles with the same kind of message.
//!
//! ```yaml
//! dimension: 3
//! duration: 1.0e-4
//! dt: 2.0e-8                  # or {fraction_of_critical: 0.05}
//! gravity: [0.0, 0.0, 0.0]
//! materials:
//!   steel: {density: 7850.0, youngs_modulus: 2.1e11, poisson_ratio: 0.3}
//! contact: {model: hertz_mindlin, restitution: 1.0, friction: 0.0}
//! particles:
//!   - {id: 0, position: [-0.0051, 0, 0], velocity: [1.5, 0, 0], radius: 0.005, material: steel}
//! walls: []
//! output: {frames_every: 1.0e-7}
//! ```

/// Fingerprint of this crate's source (comments and layout excluded): part of
/// the identity of a `repro sim` checkpoint.
pub const CODE_FINGERPRINT: &str = env!("CODE_FINGERPRINT");
/// The compiler and the locked registry crates this crate links.
pub const CODE_LINKED: &str = env!("CODE_LINKED");

mod build;
mod spec;

pub use build::{AnyWorld, Built};
pub use spec::{
    ContactSpec, DtSpec, InteractionSpec, MaterialSpec, MeshData, OutputSpec, PackingSpec,
    ParticleSpec, Scenario, WallKind, WallSpec, load, load_str, read_stl,
};

use thiserror::Error;

#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{0}")]
    Invalid(yamlcheck::Problems),
    #[error(transparent)]
    Engine(#[from] dem::DemError),
}
