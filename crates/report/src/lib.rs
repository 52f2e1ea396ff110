//! The generated report: the figures and tables of the source papers,
//! regenerated from `results/**/*.parquet` (and the `.provenance.json` beside
//! each table) and nothing else.
//!
//! [`render`] writes `index.html` (one self-contained page, inline SVG, no
//! network), `figures/<id>.svg` and `.png`, and `README.md` (Markdown tables,
//! figure links). A study whose results are missing gets a section that says
//! so; the report never fails as a whole because one study has not been run.
//! The output depends only on the result files, so the pipeline can cache it.

mod azema;
pub mod figure;
mod generic;
mod kiln;
mod kruyt;
mod page;
mod results;
mod stirrer;
pub mod table;
mod walkers;

pub use figure::{Arrows, Band, Figure, Mark, Panel, Series};
pub use page::UNKNOWN_PROVENANCE;
pub use results::{Provenance, Results};
pub use table::ReportTable;

use std::path::{Path, PathBuf};

pub const CODE_FINGERPRINT: &str = env!("CODE_FINGERPRINT");
/// The compiler and the locked versions of the registry crates this crate links
/// (`rustc 1.95.0 (…);nalgebra 0.34.2;…`), for cache keys.
pub const CODE_LINKED: &str = env!("CODE_LINKED");

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("figure {figure}: {message}")]
    Plot { figure: String, message: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// One block of a section.
#[derive(Clone, Debug)]
pub enum Block {
    /// A paragraph (plain text).
    Text(String),
    Figure(Figure),
    Table(ReportTable),
    /// Something that could not be drawn: what it is and why (in place).
    Missing {
        what: String,
        reason: String,
    },
}

/// One study's part of the report.
#[derive(Clone, Debug)]
pub struct Section {
    pub id: String,
    pub title: String,
    /// Where the numbers come from (the profile among them); `None` when no
    /// result of the study exists.
    pub provenance: Option<Provenance>,
    pub blocks: Vec<Block>,
}

/// What [`render`] wrote.
#[derive(Debug)]
pub struct Rendered {
    pub index: PathBuf,
    pub figures: usize,
    pub missing: usize,
}

/// A study of the registry and the experiments of the pipeline that use it.
pub struct StudyEntry<'a> {
    pub decl: &'static contract::StudyDecl,
    /// Experiment names (`results/<name>/`), in pipeline order; empty when
    /// the pipeline does not use the study.
    pub experiments: &'a [String],
}

/// What a study's section renderer gets: its declaration, the experiment and
/// that experiment's published tables.
pub struct SectionInput<'a> {
    pub decl: &'static contract::StudyDecl,
    pub experiment: &'a str,
    pub results: Results,
}

/// The section renderer written for a study (`None`: the generic section,
/// which shows the study's declared tables as they are).
fn renderer(study: &str) -> Option<fn(&SectionInput) -> Section> {
    match study {
        "rotary_kiln" => Some(kiln::section),
        "kruyt" => Some(kruyt::section),
        "azema" => Some(azema::section),
        "stirrer" => Some(stirrer::section),
        "random_walkers" => Some(walkers::section),
        _ => None,
    }
}

/// The sections of the report, in registry order: one per experiment of each
/// study, or one saying that the study has no results.
pub fn sections(results_dir: &Path, studies: &[StudyEntry]) -> Vec<Section> {
    let mut out = vec![];
    for st in studies {
        if st.experiments.is_empty() {
            out.push(not_run(st.decl));
            continue;
        }
        for exp in st.experiments {
            let input = SectionInput {
                decl: st.decl,
                experiment: exp,
                results: Results::new(results_dir, exp),
            };
            out.push(match renderer(st.decl.name) {
                Some(render) => render(&input),
                None => generic::section(&input),
            });
        }
    }
    out
}

/// Every CHOICE the study declares, with the value the results used:
/// "description (name) = value" (what each section lists where results are
/// reported).
pub(crate) fn choices_used(decl: &contract::StudyDecl, p: &Provenance) -> Vec<String> {
    decl.params
        .iter()
        .filter(|d| d.origin == contract::Origin::Choice)
        .filter_map(|d| {
            p.parameters
                .iter()
                .find(|(n, _)| n == d.name)
                .map(|(_, v)| format!("{} ({}) = {v}", d.description, d.name))
        })
        .collect()
}

/// The verdict column of a checks table: ✔, ✘, or a check the profile
/// cannot make.
pub(crate) fn verdict(ok: Option<bool>) -> String {
    match ok {
        Some(true) => "✔".into(),
        Some(false) => "✘".into(),
        None => "not testable in this profile".into(),
    }
}

fn not_run(decl: &contract::StudyDecl) -> Section {
    Section {
        id: decl.name.into(),
        title: decl.title.into(),
        provenance: None,
        blocks: vec![Block::Missing {
            what: format!("all figures and tables of this study ({})", decl.summary),
            reason: if decl.tables.is_empty() {
                format!(
                    "no results: study `{}` is declared but not implemented yet (it is not part of this pipeline)",
                    decl.name
                )
            } else {
                format!(
                    "no results: no experiment of this pipeline uses study `{}`",
                    decl.name
                )
            },
        }],
    }
}

/// Render the report of `results_dir` into `out` (created if needed).
pub fn render(
    results_dir: &Path,
    studies: &[StudyEntry],
    out: &Path,
) -> Result<Rendered, ReportError> {
    let sections = sections(results_dir, studies);
    page::write(&sections, out)
}
