//! The contract between the pipeline and the studies: a [`Stage`] is a pure
//! function from parameters, a seed and input artifacts to output files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A parameter value, with a canonical text form that enters cache keys.
#[derive(Clone, Debug, PartialEq)]
pub enum Param {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
}

impl Param {
    /// Exact, canonical text: integers in decimal, floats in Rust's shortest
    /// round-trip form (`1.0`, `0.3`, `1e-5`), strings as written.
    pub fn canonical(&self) -> String {
        match self {
            Param::Int(i) => i.to_string(),
            Param::Float(f) => format!("{f:?}"),
            Param::Str(s) => s.clone(),
            Param::Bool(b) => b.to_string(),
        }
    }
    /// Readable text for task ids: floats with at least two decimals
    /// (`1.00`, `0.25`, `0.125`), exact whenever the float needs more.
    pub fn label(&self) -> String {
        match self {
            Param::Float(f) => {
                let two = format!("{f:.2}");
                if two.parse::<f64>() == Ok(*f) {
                    two
                } else {
                    format!("{f:?}")
                }
            }
            other => other.canonical(),
        }
    }
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Param::Int(i) => Some(*i as f64),
            Param::Float(f) => Some(*f),
            _ => None,
        }
    }
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Param::Str(s) => Some(s),
            _ => None,
        }
    }
}

/// Parameters of one task, sorted by name.
pub type Params = BTreeMap<String, Param>;

/// Typed access to parameters for stage implementations.
pub trait ParamsExt {
    fn f64(&self, key: &str) -> Result<f64, StageError>;
    fn usize(&self, key: &str) -> Result<usize, StageError>;
    fn string(&self, key: &str) -> Result<String, StageError>;
}

impl ParamsExt for Params {
    fn f64(&self, key: &str) -> Result<f64, StageError> {
        self.get(key)
            .and_then(|p| p.as_f64())
            .ok_or_else(|| StageError::Param(key.to_string()))
    }
    fn usize(&self, key: &str) -> Result<usize, StageError> {
        match self.get(key) {
            Some(Param::Int(i)) if *i >= 0 => Ok(*i as usize),
            Some(Param::Float(f)) if *f >= 0.0 && f.fract() == 0.0 => Ok(*f as usize),
            _ => Err(StageError::Param(key.to_string())),
        }
    }
    fn string(&self, key: &str) -> Result<String, StageError> {
        self.get(key)
            .map(|p| p.canonical())
            .ok_or_else(|| StageError::Param(key.to_string()))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error("missing or ill-typed parameter `{0}`")]
    Param(String),
    #[error("{0}")]
    Failed(String),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Store(#[from] store::StoreError),
}

/// One input artifact of a task: the output `name` of upstream task `task`.
#[derive(Clone, Debug)]
pub struct Input {
    pub task: String,
    pub name: String,
    pub path: PathBuf,
    /// Parameters of the upstream task (aggregates read them).
    pub params: Params,
}

/// What a stage gets to run.
pub struct StageContext<'a> {
    pub task_id: &'a str,
    pub params: &'a Params,
    pub seed: u64,
    pub inputs: &'a [Input],
    /// Empty directory to write outputs into; every file there becomes an output.
    pub out_dir: &'a Path,
    /// Threads this task may use.
    pub threads: usize,
    /// Report progress in [0, 1].
    pub progress: &'a (dyn Fn(f64) + Sync),
}

/// Where a stage sits in an experiment's DAG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// One task per grid point (and replicate).
    PerPoint,
    /// One task over all points of the experiment (e.g. a summary table).
    Aggregate,
}

/// A kind of stage, implemented by the studies crate.
pub trait Stage: Send + Sync {
    /// Stage kind, e.g. `walkers.simulate`.
    fn kind(&self) -> &'static str;
    /// Bump when the meaning of the outputs changes without a code change.
    fn schema_version(&self) -> u32 {
        1
    }
    /// Fingerprint of the source code that implements this stage (comments and
    /// formatting excluded), computed at build time.
    fn code_fingerprint(&self) -> String;
    fn scope(&self) -> Scope;
    /// Stage names (within the same study) whose outputs this one reads.
    fn after(&self) -> &'static [&'static str];
    /// Outputs that are published under `results/<experiment>/` (file names).
    fn published(&self) -> &'static [&'static str] {
        &[]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError>;
}

/// A study: its name (the `study:` key of an experiment), parameters and stages.
pub trait Study: Send + Sync {
    fn name(&self) -> &'static str;
    /// Stage names in DAG order, and their implementations.
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)>;
}
