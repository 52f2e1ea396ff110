//! `yamlcheck` — YAML documents with source positions, and a checked reader
//! that collects *every* problem (file, line, column, key path, message)
//! instead of stopping at the first.
//!
//! Parsing goes through serde-saphyr (a maintained, pure-Rust successor of
//! serde_yaml with span support): the document is read once into a [`Node`]
//! tree whose every value and key carries its line and column. Typed readers
//! ([`Map`]) then pull fields out of the tree, recording wrong types, missing
//! keys, out-of-range values and unknown keys (with a "did you mean") into
//! [`Problems`].

mod node;
mod reader;

pub use node::{Key, Node, Value, parse};
pub use reader::{Map, Problem, Problems, did_you_mean, suggest};
