//! `export` — simulation outputs in the formats other tools read.
//!
//! [`vtk`]: a `repro sim` run directory (`frames.parquet`, `contacts.parquet`,
//! `run.json`) as ParaView files. The engine and the pipeline know nothing of
//! this crate; it reads the store's tables.

pub mod vtk;

pub use vtk::{ExportError, ExportSummary, RunFiles, WallGeometry, export_run};
