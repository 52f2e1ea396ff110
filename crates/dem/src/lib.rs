//! `dem` — the discrete element engine of repro.
//!
//! Spheres (3D) and disks (2D) from one source, generic over [`math::Dim`];
//! linear spring–dashpot and Hertz–Mindlin contact laws with tangential
//! history ([`contact`]); analytic walls and triangle meshes ([`mesh`]) behind the [`wall::Wall`]
//! trait;
//! cell + Verlet neighbour lists ([`neighbor`]); velocity-Verlet integration
//! and bitwise-deterministic parallel force evaluation ([`world`]); one
//! driver that runs every simulation and fires observers ([`driver`]); random
//! packings and settling ([`packing`]). The engine knows nothing about files,
//! YAML, Parquet or the pipeline: output leaves through [`sink::Sink`].

/// Fingerprint of this crate's source (comments and layout excluded), for cache keys.
pub const CODE_FINGERPRINT: &str = env!("CODE_FINGERPRINT");
/// The compiler and the locked versions of the registry crates this crate links
/// (`rustc 1.95.0 (…);nalgebra 0.34.2;…`), for cache keys.
pub const CODE_LINKED: &str = env!("CODE_LINKED");

pub mod checkpoint;
pub mod contact;
pub mod domain;
pub mod driver;
pub mod error;
pub mod isa;
pub mod lanes;
pub mod math;
pub mod mesh;
pub mod neighbor;
pub mod packing;
pub mod reference;
pub mod rng;
pub mod shape;
pub mod sink;
pub mod timestep;
pub mod wall;
pub mod world;

pub use contact::{ContactOptions, LawKind, Material, PairParams, PairTable, TangentialDamping};
pub use domain::{CellControl, Domain, EnergyLedger, PeriodicCell};
pub use error::DemError;
pub use math::{Dim, Dim2, Dim3, Rot2, Vector};
pub use mesh::{MeshError, MeshWall, TriangleMesh};
pub use shape::Shape;
pub use wall::{
    ControlledPlane, Cylinder, FeatureProbe, Plane, SurfaceMotion, Wall, WallControl, WallLoad,
};
pub use world::{ContactState, MassModel, ParticleInit, ParticleState, World, WorldConfig};
