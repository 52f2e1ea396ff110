//! `contract` — what a study declares once, read by the pipeline (checks and
//! `repro schema`), the studies (typed parameters, table writers) and the
//! report (columns, CHOICE lists, sections).
//!
//! * [`param`]: parameter values ([`Value`]), declarations ([`ParamDecl`]:
//!   type, unit, default, range, description, paper value or CHOICE) and the
//!   [`parameters!`] macro that turns one declaration list into a typed struct.
//! * [`table`]: result tables ([`TableDecl`], the [`table!`] macro): column
//!   names, types and units spelled once; each table fingerprinted on its own.
//! * [`StudyDecl`]: a study's name, title, parameters and tables — what the
//!   registry lists.
//! * one module per study with its result tables ([`walkers`], [`kiln`],
//!   [`stirrer`], [`kruyt`], [`azema`]).

pub mod azema;
pub mod kiln;
pub mod kruyt;
pub mod param;
pub mod stirrer;
pub mod table;
pub mod walkers;

pub use param::{FromParam, Origin, ParamDecl, ParamError, ParamType, Params, Value};
pub use table::TableDecl;

/// What a study declares: the registry's entry for it.
#[derive(Debug)]
pub struct StudyDecl {
    /// The `study:` key of an experiment file (`rotary_kiln`).
    pub name: &'static str,
    /// The report section's title.
    pub title: &'static str,
    /// What the study measures, one line (the report's "not run yet" text).
    pub summary: &'static str,
    pub params: &'static [ParamDecl],
    /// Published result tables (file name under `results/<experiment>/`).
    pub tables: &'static [TableDecl],
}

impl StudyDecl {
    pub fn param(&self, name: &str) -> Option<&'static ParamDecl> {
        self.params.iter().find(|p| p.name == name)
    }
    pub fn table(&self, file: &str) -> Option<&'static TableDecl> {
        self.tables.iter().find(|t| t.file == file)
    }
}
