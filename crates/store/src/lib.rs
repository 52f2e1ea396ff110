//! `store` — every on-disk table of repro: Arrow/Parquet schemas (with units
//! in the field metadata and a schema version in the file metadata), atomic
//! streaming writers, and content hashing. It knows no physics: rows arrive
//! as plain numbers.

pub mod frames;
pub mod hash;
pub mod table;

pub use frames::{ContactRow, ParticleRow, SimWriter, contacts_schema, frames_schema};
pub use hash::{hash_bytes, hash_file};
pub use table::{
    Cell, ColType, Column, SCHEMA_VERSION, StoreError, TableSchema, TableWriter, col, write_atomic,
};
