//! `pipeline` — declarative experiments → task DAG → content-addressed cache
//! → executors. It knows no physics: studies plug in through [`stage::Study`]
//! and [`stage::Stage`].

pub mod archive;
pub mod cache;
pub mod checkpoint;
pub mod error;
pub mod exec;
pub mod maintain;
pub mod plan;
pub mod runner;
pub mod schema;
pub mod slurm;
pub mod spec;
pub mod stage;

pub use cache::{Cache, KeyParts, Lock};
pub use exec::{
    Executor, LocalExecutor, NoObserver, Observer, Outcome, RunOptions, RunSummary, State,
    TaskStatus, status,
};
pub use plan::{Plan, Task, plan};
pub use spec::{PipelineSpec, SpecError, load};
pub use stage::{
    Code, Input, Linked, Param, Params, Scope, Stage, StageContext, StageError, Study,
};
