//! The engine's errors: one enum, [`DemError`], for bad setups, refused time
//! steps, blow-ups and failed output.

use thiserror::Error;

/// Errors of the engine.
#[derive(Debug, Error)]
pub enum DemError {
    #[error(
        "time step {dt:.4e} s is above the stability limit {limit:.4e} s ({what}); use dt ≤ {limit:.4e} s, e.g. {{fraction_of_critical: 0.05}}"
    )]
    TimeStepTooLarge { dt: f64, limit: f64, what: String },
    #[error(
        "simulation blew up at step {step} (t = {time:.6e} s): particle {particle}: {what}; try a smaller time step, e.g. dt = {suggested_dt:.3e} s"
    )]
    BlowUp {
        step: u64,
        time: f64,
        particle: u64,
        what: String,
        suggested_dt: f64,
    },
    #[error("invalid setup: {0}")]
    Setup(String),
    #[error("the run was stopped after step {step} (a checkpoint was written)")]
    Interrupted { step: u64 },
    #[error("cannot resume: {0}")]
    Checkpoint(#[from] crate::checkpoint::CheckpointError),
    #[error("output sink failed: {0}")]
    Sink(#[from] Box<dyn std::error::Error + Send + Sync>),
}
