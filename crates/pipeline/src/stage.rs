//! The contract between the pipeline and the studies: a [`Stage`] is a pure
//! function from parameters, a seed and input artifacts to output files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Parameter values and sets come from the study contract.
pub use contract::{Params, Value as Param};

#[derive(Debug, thiserror::Error)]
pub enum StageError {
    /// A stage's typed parameters disagree with what the plan gave it (a
    /// declaration bug: input values are checked when the spec is loaded).
    #[error(transparent)]
    Param(#[from] contract::ParamError),
    #[error("{0}")]
    Failed(String),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Store(#[from] store::StoreError),
    /// The stage checkpointed and stopped because the process was asked to
    /// stop: its temporary directory is kept for the next run to resume.
    #[error("interrupted after a checkpoint ({0}); the next run resumes from it")]
    Interrupted(String),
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
    /// Where and when a long stage checkpoints itself, and the checkpoint to
    /// resume from ([`crate::checkpoint`]); `None`: it runs from scratch
    /// without checkpoints (`verify --rerun`).
    pub checkpoint: Option<&'a crate::checkpoint::TaskCheckpoint<'a>>,
}

/// Where a stage sits in an experiment's DAG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// One task per grid point (and replicate).
    PerPoint,
    /// One task over all points of the experiment (e.g. a summary table).
    Aggregate,
    /// The pipeline's last node (the report): one task after every task that
    /// publishes, reading the published files under `results/` (tables and
    /// their provenance) as they are, and writing a tree that is published
    /// into the pipeline's report directory.
    Finale,
}

/// The compiler and locked crate versions a stage's code links, kept as one
/// canonical text (`name version` pairs sorted by name, `;`-separated: one
/// string to clone, hash and store per task, parsed only to explain a
/// change).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Linked(std::sync::Arc<str>);

impl Linked {
    pub fn from_map(map: &BTreeMap<String, String>) -> Self {
        let text: Vec<String> = map.iter().map(|(k, v)| format!("{k} {v}")).collect();
        Linked(text.join(";").into())
    }
    /// From the canonical text, as records store it (taken as it is: it was
    /// written by [`Linked::text`]).
    pub fn from_text(text: &str) -> Self {
        Linked(text.into())
    }
    pub fn text(&self) -> &str {
        &self.0
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// Name → version(s).
    pub fn map(&self) -> BTreeMap<String, String> {
        fingerprint::parse_linked(&self.0)
    }
    pub fn get(&self, name: &str) -> Option<String> {
        self.map().remove(name)
    }
}

/// What identifies a stage's code in its cache key: the fingerprint of its
/// source (comments and formatting excluded) and the compiler and locked
/// crate versions it links, by name (`rustc` → `1.95.0 (…)`, `nalgebra` →
/// `0.34.2`), so that `explain` can name what changed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Code {
    pub fingerprint: String,
    pub linked: Linked,
}

impl Code {
    /// A stage's code from its source fingerprint and the `CODE_LINKED`
    /// texts of the crates it calls (their union; a crate linked at two
    /// versions is listed with both).
    pub fn new(fingerprint: String, linked: &[&str]) -> Self {
        let mut all: BTreeMap<String, String> = BTreeMap::new();
        for text in linked {
            for (k, v) in fingerprint::parse_linked(text) {
                match all.get_mut(&k) {
                    Some(old) if old.split(", ").any(|x| x == v) => {}
                    Some(old) => {
                        let mut vs: Vec<&str> = old.split(", ").chain(v.split(", ")).collect();
                        vs.sort();
                        vs.dedup();
                        *old = vs.join(", ");
                    }
                    None => {
                        all.insert(k, v);
                    }
                }
            }
        }
        Code {
            fingerprint,
            linked: Linked::from_map(&all),
        }
    }
}

/// A kind of stage, implemented by the studies crate.
pub trait Stage: Send + Sync {
    /// Stage kind, e.g. `walkers.simulate`.
    fn kind(&self) -> &'static str;
    /// Bump when the meaning of the outputs changes without a code change.
    fn schema_version(&self) -> u32 {
        1
    }
    /// The code that implements this stage (see [`Code`]), computed at
    /// build time.
    fn code(&self) -> Code;
    fn scope(&self) -> Scope;
    /// Stage names (within the same study) whose outputs this one reads.
    fn after(&self) -> &'static [&'static str];
    /// Declared tables among the outputs that are published under
    /// `results/<experiment>/` (by their file names).
    fn published(&self) -> &'static [contract::TableDecl] {
        &[]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError>;
    /// Estimated particle-steps of a task with these parameters (simulations;
    /// `None`: negligible or unknown). `run --dry-run` turns it into a wall
    /// time with the engine speed measured on this store.
    fn particle_steps(&self, _params: &Params) -> Option<f64> {
        None
    }
}

/// A study: its declaration (name, parameters, result tables; see
/// [`contract::StudyDecl`]) and its stages.
pub trait Study: Send + Sync {
    fn decl(&self) -> &'static contract::StudyDecl;
    /// The `study:` key of an experiment.
    fn name(&self) -> &'static str {
        self.decl().name
    }
    /// Stage names in DAG order, and their implementations.
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)>;
    /// Problems of one grid point's parameters that no single declaration
    /// can see (a screw wider than its vessel, a rotation that would not
    /// lift): (parameter name, message) pairs. The loader checks every
    /// point of every profile, so such a point is an input error (exit 2)
    /// with the file and the key, before anything runs.
    fn check(&self, _params: &Params) -> Vec<(&'static str, String)> {
        vec![]
    }
}
