//! The pipeline's typed errors.

use crate::stage::StageError;

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Stage(#[from] StageError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error(transparent)]
    Store(#[from] store::StoreError),
    /// A stored object is missing or its bytes do not match its hash.
    #[error("object {hash}: {message}")]
    Object { hash: String, message: String },
    #[error(transparent)]
    Lock(#[from] crate::cache::LockError),
}
