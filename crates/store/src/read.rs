//! Reading our Parquet tables back (analysis stages, report).

use crate::table::StoreError;
use arrow_array::{
    Array, BooleanArray, Float64Array, Int64Array, StringArray, UInt32Array, UInt64Array,
};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::collections::BTreeMap;
use std::path::Path;

/// One column of a table read back.
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnData {
    F64(Vec<f64>),
    I64(Vec<i64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
    Bool(Vec<bool>),
    Str(Vec<String>),
}

impl ColumnData {
    pub fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::I64(v) => v.len(),
            ColumnData::U64(v) => v.len(),
            ColumnData::U32(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Numeric columns as f64.
    pub fn as_f64(&self) -> Option<Vec<f64>> {
        Some(match self {
            ColumnData::F64(v) => v.clone(),
            ColumnData::I64(v) => v.iter().map(|&x| x as f64).collect(),
            ColumnData::U64(v) => v.iter().map(|&x| x as f64).collect(),
            ColumnData::U32(v) => v.iter().map(|&x| x as f64).collect(),
            _ => return None,
        })
    }
}

/// A whole table in memory, plus its key-value metadata.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub columns: BTreeMap<String, ColumnData>,
    pub order: Vec<String>,
    pub metadata: BTreeMap<String, String>,
}

impl Table {
    pub fn rows(&self) -> usize {
        self.columns.values().next().map_or(0, |c| c.len())
    }
    pub fn f64(&self, name: &str) -> Option<Vec<f64>> {
        self.columns.get(name).and_then(|c| c.as_f64())
    }
    pub fn strings(&self, name: &str) -> Option<&[String]> {
        match self.columns.get(name) {
            Some(ColumnData::Str(v)) => Some(v),
            _ => None,
        }
    }
}

/// Read every row of a Parquet file written by this crate. A damaged file is
/// an error: the parquet crate panics on some broken metadata (seen with
/// flipped bytes: "column start and length should not be negative"), so the
/// column ranges are checked first and any other panic of the reader is
/// caught and returned as [`StoreError::Damaged`].
pub fn read_table(path: &Path) -> Result<Table, StoreError> {
    match std::panic::catch_unwind(|| read_table_unguarded(path)) {
        Ok(r) => r,
        Err(panic) => Err(StoreError::Damaged {
            path: path.display().to_string(),
            message: panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "the reader failed".into()),
        }),
    }
}

fn read_table_unguarded(path: &Path) -> Result<Table, StoreError> {
    let p = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|source| StoreError::Io {
        path: p.clone(),
        source,
    })?;
    let b = ParquetRecordBatchReaderBuilder::try_new(f).map_err(|source| StoreError::Parquet {
        path: p.clone(),
        source,
    })?;
    // every column chunk must lie inside the file (the reader asserts it)
    let len = std::fs::metadata(path)
        .map(|m| m.len() as i64)
        .unwrap_or(i64::MAX);
    for rg in b.metadata().row_groups() {
        for c in rg.columns() {
            let start = c.dictionary_page_offset().unwrap_or(c.data_page_offset());
            let size = c.compressed_size();
            if start < 0 || size < 0 || start.checked_add(size).is_none_or(|end| end > len) {
                return Err(StoreError::Damaged {
                    path: p,
                    message: format!(
                        "column {} claims bytes {start}..+{size} of a {len}-byte file",
                        c.column_path()
                    ),
                });
            }
        }
    }
    let schema = b.schema().clone();
    let mut t = Table {
        order: schema.fields().iter().map(|f| f.name().clone()).collect(),
        metadata: schema.metadata().clone().into_iter().collect(),
        ..Default::default()
    };
    let reader = b.build().map_err(|source| StoreError::Parquet {
        path: p.clone(),
        source,
    })?;
    for batch in reader {
        let batch = batch.map_err(|source| StoreError::Arrow {
            path: p.clone(),
            source,
        })?;
        for (k, field) in schema.fields().iter().enumerate() {
            let col = batch.column(k);
            let name = field.name().clone();
            macro_rules! take {
                ($ty:ty, $variant:ident, $conv:expr) => {{
                    let a = col.as_any().downcast_ref::<$ty>().expect("type");
                    let entry = t
                        .columns
                        .entry(name.clone())
                        .or_insert_with(|| ColumnData::$variant(vec![]));
                    if let ColumnData::$variant(v) = entry {
                        for i in 0..a.len() {
                            v.push($conv(a, i));
                        }
                    }
                }};
            }
            use arrow_schema::DataType as T;
            match field.data_type() {
                T::Float64 => take!(Float64Array, F64, |a: &Float64Array, i| a.value(i)),
                T::Int64 => take!(Int64Array, I64, |a: &Int64Array, i| a.value(i)),
                T::UInt64 => take!(UInt64Array, U64, |a: &UInt64Array, i| a.value(i)),
                T::UInt32 => take!(UInt32Array, U32, |a: &UInt32Array, i| a.value(i)),
                T::Boolean => take!(BooleanArray, Bool, |a: &BooleanArray, i| a.value(i)),
                T::Utf8 => take!(StringArray, Str, |a: &StringArray, i| a
                    .value(i)
                    .to_string()),
                other => {
                    return Err(StoreError::Schema {
                        path: p,
                        column: name,
                        message: format!("unsupported type {other}"),
                    });
                }
            }
        }
    }
    Ok(t)
}
