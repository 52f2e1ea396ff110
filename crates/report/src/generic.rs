//! The section of a study that has no renderer of its own: each declared
//! table as it is (the first rows, with units), so a new study shows its
//! results from the day it lands, with no report code.

use crate::table::sig;
use crate::{Block, ReportTable, Section, SectionInput};
use store::ColumnData;

/// Rows shown per table; larger tables say how many there are.
const MAX_ROWS: usize = 20;

pub fn section(input: &SectionInput) -> Section {
    let mut s = Section {
        id: input.experiment.to_string(),
        title: input.decl.title.to_string(),
        provenance: input
            .decl
            .tables
            .iter()
            .find_map(|t| input.results.provenance(t.file)),
        blocks: vec![],
    };
    for decl in input.decl.tables {
        let t = match input.results.table(decl) {
            Ok(t) => t,
            Err(reason) => {
                s.blocks.push(Block::Missing {
                    what: format!("table {}", decl.file),
                    reason,
                });
                continue;
            }
        };
        let header = decl
            .columns
            .iter()
            .map(|c| {
                if c.unit.is_empty() {
                    c.name.to_string()
                } else {
                    format!("{} ({})", c.name, c.unit)
                }
            })
            .collect();
        let rows = (0..t.rows().min(MAX_ROWS))
            .map(|r| {
                decl.columns
                    .iter()
                    .map(|c| match t.columns.get(c.name) {
                        Some(ColumnData::F64(v)) => sig(v[r], 4),
                        Some(ColumnData::I64(v)) => v[r].to_string(),
                        Some(ColumnData::U64(v)) => v[r].to_string(),
                        Some(ColumnData::U32(v)) => v[r].to_string(),
                        Some(ColumnData::Bool(v)) => v[r].to_string(),
                        Some(ColumnData::Str(v)) => v[r].clone(),
                        None => "—".into(),
                    })
                    .collect()
            })
            .collect();
        s.blocks.push(Block::Table(ReportTable {
            id: format!("{}-{}", input.experiment, decl.name),
            caption: format!(
                "{}: {}",
                input.results.path(decl.file),
                decl.description.trim()
            ),
            header,
            rows,
            note: (t.rows() > MAX_ROWS).then(|| format!("first {MAX_ROWS} of {} rows", t.rows())),
        }));
    }
    s
}
