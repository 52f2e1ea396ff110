//! `store` — every on-disk table of repro: Arrow/Parquet schemas (with units
//! and a schema version in the metadata), atomic writers, and content hashing.
//! It knows no physics: rows arrive as plain numbers.

pub mod hash;

pub use hash::{hash_bytes, hash_file};
