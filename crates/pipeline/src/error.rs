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
    /// A stored object whose bytes no longer hash to its name: it must not
    /// be published or read; its task runs again to make it anew.
    #[error("stored object {hash} is corrupt: its bytes no longer match its hash")]
    Corrupt { hash: String },
}
