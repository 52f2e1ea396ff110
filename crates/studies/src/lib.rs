//! `studies` — the studies that `repro run` knows, one module each. A study
//! maps experiment parameters to engine setups and implements its stages
//! (`pipeline::Stage`); the pipeline never sees physics.

pub mod azema;
pub mod kiln;
pub mod kruyt;
mod phases;
pub mod stirrer;
pub mod walkers;

mod fingerprints {
    include!(concat!(env!("OUT_DIR"), "/fingerprints.rs"));
}

/// The compiler and registry crates this crate links itself (not through
/// the workspace crates, which a stage names with [`crate_code!`]).
pub const CODE_LINKED: &str = env!("CODE_LINKED");

/// A workspace crate's code as its build script exported it: the fingerprint
/// of its source and what it links.
#[derive(Clone, Copy, Debug)]
pub struct CrateCode {
    pub fingerprint: &'static str,
    pub linked: &'static str,
}

/// The [`CrateCode`] of a workspace crate that exports `CODE_FINGERPRINT` and
/// `CODE_LINKED` (dem, analysis, store, report).
#[macro_export]
macro_rules! crate_code {
    ($c:ident) => {
        $crate::CrateCode {
            fingerprint: $c::CODE_FINGERPRINT,
            linked: $c::CODE_LINKED,
        }
    };
}

/// The code of a stage: the given source files of this crate (paths under
/// `src/`), the crates it calls (their fingerprints and what they link,
/// besides what this crate links) and the declarations of the tables it
/// writes or reads (each table on its own, so editing one table re-runs only
/// the stages that touch it).
pub fn stage_code(
    files: &[&str],
    crates: &[CrateCode],
    tables: &[&contract::TableDecl],
) -> pipeline::Code {
    let linked: Vec<&str> = std::iter::once(CODE_LINKED)
        .chain(crates.iter().map(|c| c.linked))
        .collect();
    pipeline::Code::new(stage_fingerprint(files, crates, tables), &linked)
}

fn stage_fingerprint(
    files: &[&str],
    crates: &[CrateCode],
    tables: &[&contract::TableDecl],
) -> String {
    let mut s = String::new();
    for f in files {
        let fp = fingerprints::FILES
            .iter()
            .find(|(p, _)| p == f)
            .map(|(_, h)| *h)
            .unwrap_or_else(|| panic!("no source file {f}"));
        s.push_str(f);
        s.push('=');
        s.push_str(fp);
        s.push('\n');
    }
    for c in crates {
        s.push_str(c.fingerprint);
        s.push('\n');
    }
    for t in tables {
        s.push_str(&format!("table {}={}\n", t.name, t.fingerprint()));
    }
    fingerprint::hash_hex(s.as_bytes())
}

/// The cells of row `row` of `t` in the order of `columns` (a column missing
/// from `t`, or of another type, is an error naming the task): how the
/// aggregates copy per-task rows into gathered tables.
pub(crate) fn row_cells(
    t: &store::Table,
    row: usize,
    columns: &[store::Column],
    task: &str,
) -> Result<Vec<store::Cell>, pipeline::StageError> {
    use store::{Cell, ColType, ColumnData};
    columns
        .iter()
        .map(|c| match (c.ty, t.columns.get(c.name)) {
            (ColType::Str, Some(ColumnData::Str(v))) => Ok(Cell::Str(v[row].clone())),
            (ColType::U64, Some(ColumnData::U64(v))) => Ok(Cell::U64(v[row])),
            (ColType::F64, Some(ColumnData::F64(v))) => Ok(Cell::F64(v[row])),
            _ => Err(pipeline::StageError::Failed(format!(
                "{task}: column {} missing or mistyped",
                c.name
            ))),
        })
        .collect()
}

/// The registry: every study of this build, in report order. The pipeline
/// takes its stage kinds from here and the report its sections; adding a
/// study is one module and one line here.
pub fn registry() -> Vec<Box<dyn pipeline::Study>> {
    vec![
        Box::new(kiln::Kiln),
        Box::new(stirrer::Stirrer),
        Box::new(azema::Azema),
        Box::new(kruyt::Kruyt),
        Box::new(walkers::RandomWalkers),
    ]
}
