//! `store` — every on-disk table of repro: Arrow/Parquet schemas (with units
//! in the field metadata and a schema version in the file metadata), atomic
//! streaming writers, and content hashing. It knows no physics: rows arrive
//! as plain numbers.

/// Fingerprint of this crate's source (comments and layout excluded), for cache keys.
pub const CODE_FINGERPRINT: &str = env!("CODE_FINGERPRINT");
/// The compiler and the locked versions of the registry crates this crate links
/// (`rustc 1.95.0 (…);nalgebra 0.34.2;…`), for cache keys.
pub const CODE_LINKED: &str = env!("CODE_LINKED");

pub mod frames;
pub mod hash;
pub mod read;
pub mod table;

pub use frames::{ContactRow, ParticleRow, SimWriter, contacts_schema, frames_schema};
pub use hash::{hash_bytes, hash_file};
pub use read::{ColumnData, Table, read_table};
pub use table::{
    Cell, ColType, Column, SCHEMA_VERSION, StoreError, TableMark, TableSchema, TableWriter, col,
    write_atomic,
};
