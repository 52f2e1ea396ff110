//! The generated report: the figures and tables of the source papers,
//! regenerated from `results/**/*.parquet` (and the `.provenance.json` beside
//! each table) and nothing else.
//!
//! [`render`] writes `index.html` (one self-contained page, inline SVG, no
//! network), `figures/<id>.svg` and `.png`, and `README.md` (Markdown tables,
//! figure links). A study whose results are missing gets a section that says
//! so; the report never fails as a whole because one study has not been run.
//! The output depends only on the result files, so the pipeline can cache it.

pub mod figure;
mod kiln;
mod page;
mod results;
pub mod table;
mod walkers;

pub use figure::{Arrows, Band, Figure, Mark, Panel, Series};
pub use results::{Provenance, Results};
pub use table::ReportTable;

use std::path::{Path, PathBuf};

pub const CODE_FINGERPRINT: &str = env!("CODE_FINGERPRINT");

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

/// The sections of the report, built from `results/`.
pub fn sections(results: &Results) -> Vec<Section> {
    vec![
        kiln::section(results),
        pending(
            "stirrer",
            "Study 2: screw-conveyor stirrer (Hertz–Mindlin)",
            "results/stirrer/",
            "mixing index Γ(t), τ_mix, MSD power law and VACF",
        ),
        pending(
            "azema",
            "Study 3: binary disk / rounded-cap rectangle mixtures under biaxial compression (Azéma et al. 2016)",
            "results/azema/",
            "strength, packing fraction, fabric and force anisotropies, stress partition",
        ),
        pending(
            "kruyt",
            "Study 4: 2D biaxial tests of disks at various friction (Kruyt)",
            "results/kruyt/",
            "strength, dilatancy, stress–force–fabric relation, energy and dissipation",
        ),
        walkers::section(results),
    ]
}

fn pending(id: &str, title: &str, dir: &str, what: &str) -> Section {
    Section {
        id: id.into(),
        title: title.into(),
        provenance: None,
        blocks: vec![Block::Missing {
            what: format!("all figures and tables of this study ({what})"),
            reason: format!(
                "no results: {dir} holds no tables (the study is not part of this pipeline yet)"
            ),
        }],
    }
}

/// Render the report of `results_dir` into `out` (created if needed).
pub fn render(results_dir: &Path, out: &Path) -> Result<Rendered, ReportError> {
    let results = Results::new(results_dir);
    let sections = sections(&results);
    page::write(&sections, out)
}
