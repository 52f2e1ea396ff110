//! Typed columnar tables written to Parquet (zstd), streamed in row groups and
//! published atomically (written to `<name>.tmp`, fsynced, renamed).

use arrow_array::builder::{
    BooleanBuilder, Float64Builder, Int64Builder, StringBuilder, UInt32Builder, UInt64Builder,
};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;
use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use thiserror::Error;

/// Version of every schema this crate writes; bump on incompatible change.
pub const SCHEMA_VERSION: u32 = 1;

#[derive(Debug, Error)]
pub enum StoreError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: parquet: {source}")]
    Parquet {
        path: String,
        source: parquet::errors::ParquetError,
    },
    #[error("{path}: arrow: {source}")]
    Arrow {
        path: String,
        source: arrow_schema::ArrowError,
    },
    #[error("{path}: column {column}: {message}")]
    Schema {
        path: String,
        column: String,
        message: String,
    },
    /// A file whose structure is broken in a way the Parquet reader does not
    /// report as an error (it panicked, or would have).
    #[error("{path}: damaged Parquet file: {message}")]
    Damaged { path: String, message: String },
}

/// Column type.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ColType {
    F64,
    I64,
    U64,
    U32,
    Bool,
    Str,
}

/// A column: name, type and unit (stored in the field metadata as `unit`).
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: &'static str,
    pub ty: ColType,
    pub unit: &'static str,
}

pub const fn col(name: &'static str, ty: ColType, unit: &'static str) -> Column {
    Column { name, ty, unit }
}

/// A named table layout (`frames`, `contacts`, …).
#[derive(Clone, Debug)]
pub struct TableSchema {
    pub name: &'static str,
    pub columns: Vec<Column>,
}

impl TableSchema {
    pub fn arrow(&self, extra_meta: &[(String, String)]) -> SchemaRef {
        let fields: Vec<Field> = self
            .columns
            .iter()
            .map(|c| {
                let dt = match c.ty {
                    ColType::F64 => DataType::Float64,
                    ColType::I64 => DataType::Int64,
                    ColType::U64 => DataType::UInt64,
                    ColType::U32 => DataType::UInt32,
                    ColType::Bool => DataType::Boolean,
                    ColType::Str => DataType::Utf8,
                };
                let mut md = HashMap::new();
                if !c.unit.is_empty() {
                    md.insert("unit".to_string(), c.unit.to_string());
                }
                Field::new(c.name, dt, false).with_metadata(md)
            })
            .collect();
        let mut md = HashMap::new();
        md.insert("repro.table".to_string(), self.name.to_string());
        md.insert(
            "repro.schema_version".to_string(),
            SCHEMA_VERSION.to_string(),
        );
        for (k, v) in extra_meta {
            md.insert(k.clone(), v.clone());
        }
        Arc::new(Schema::new_with_metadata(fields, md))
    }
}

/// One cell value pushed into a row.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    F64(f64),
    I64(i64),
    U64(u64),
    U32(u32),
    Bool(bool),
    Str(String),
}

enum Builder {
    F64(Float64Builder),
    I64(Int64Builder),
    U64(UInt64Builder),
    U32(UInt32Builder),
    Bool(BooleanBuilder),
    Str(StringBuilder),
}

impl Builder {
    fn new(t: ColType) -> Self {
        match t {
            ColType::F64 => Builder::F64(Float64Builder::new()),
            ColType::I64 => Builder::I64(Int64Builder::new()),
            ColType::U64 => Builder::U64(UInt64Builder::new()),
            ColType::U32 => Builder::U32(UInt32Builder::new()),
            ColType::Bool => Builder::Bool(BooleanBuilder::new()),
            ColType::Str => Builder::Str(StringBuilder::new()),
        }
    }
    fn finish(&mut self) -> ArrayRef {
        match self {
            Builder::F64(b) => Arc::new(b.finish()),
            Builder::I64(b) => Arc::new(b.finish()),
            Builder::U64(b) => Arc::new(b.finish()),
            Builder::U32(b) => Arc::new(b.finish()),
            Builder::Bool(b) => Arc::new(b.finish()),
            Builder::Str(b) => Arc::new(b.finish()),
        }
    }
}

/// Streams rows of one [`TableSchema`] into a Parquet file, atomically.
pub struct TableWriter {
    schema: TableSchema,
    arrow: SchemaRef,
    builders: Vec<Builder>,
    rows: usize,
    rows_total: u64,
    writer: Option<ArrowWriter<File>>,
    tmp: PathBuf,
    dest: PathBuf,
}

/// Rows buffered before a row group is written.
const ROW_GROUP: usize = 1 << 18;

impl TableWriter {
    /// Start writing `dest` (through `dest.tmp`); `meta` goes into the file's
    /// key-value metadata (provenance).
    pub fn create(
        dest: &Path,
        schema: TableSchema,
        meta: &[(String, String)],
    ) -> Result<Self, StoreError> {
        let path = dest.display().to_string();
        let tmp = dest.with_extension("parquet.tmp");
        if let Some(parent) = dest.parent() {
            std::fs::create_dir_all(parent).map_err(|source| StoreError::Io {
                path: path.clone(),
                source,
            })?;
        }
        let file = File::create(&tmp).map_err(|source| StoreError::Io {
            path: path.clone(),
            source,
        })?;
        let arrow = schema.arrow(meta);
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(
                ZstdLevel::try_new(3).expect("valid level"),
            ))
            .build();
        let writer = ArrowWriter::try_new(file, arrow.clone(), Some(props))
            .map_err(|source| StoreError::Parquet { path, source })?;
        let builders = schema.columns.iter().map(|c| Builder::new(c.ty)).collect();
        Ok(TableWriter {
            schema,
            arrow,
            builders,
            rows: 0,
            rows_total: 0,
            writer: Some(writer),
            tmp,
            dest: dest.to_path_buf(),
        })
    }

    fn path(&self) -> String {
        self.dest.display().to_string()
    }

    /// Append one row (cells in column order).
    pub fn push(&mut self, row: &[Cell]) -> Result<(), StoreError> {
        if row.len() != self.builders.len() {
            return Err(StoreError::Schema {
                path: self.path(),
                column: String::new(),
                message: format!(
                    "row has {} cells, schema {}",
                    row.len(),
                    self.builders.len()
                ),
            });
        }
        for (k, (b, c)) in self.builders.iter_mut().zip(row).enumerate() {
            match (b, c) {
                (Builder::F64(b), Cell::F64(v)) => b.append_value(*v),
                (Builder::I64(b), Cell::I64(v)) => b.append_value(*v),
                (Builder::U64(b), Cell::U64(v)) => b.append_value(*v),
                (Builder::U32(b), Cell::U32(v)) => b.append_value(*v),
                (Builder::Bool(b), Cell::Bool(v)) => b.append_value(*v),
                (Builder::Str(b), Cell::Str(v)) => b.append_value(v),
                _ => {
                    return Err(StoreError::Schema {
                        path: self.dest.display().to_string(),
                        column: self.schema.columns[k].name.to_string(),
                        message: format!("wrong cell type {c:?}"),
                    });
                }
            }
        }
        self.rows += 1;
        self.rows_total += 1;
        if self.rows >= ROW_GROUP {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), StoreError> {
        if self.rows == 0 {
            return Ok(());
        }
        let cols: Vec<ArrayRef> = self.builders.iter_mut().map(|b| b.finish()).collect();
        let path = self.path();
        let batch =
            RecordBatch::try_new(self.arrow.clone(), cols).map_err(|source| StoreError::Arrow {
                path: path.clone(),
                source,
            })?;
        self.writer
            .as_mut()
            .expect("open")
            .write(&batch)
            .map_err(|source| StoreError::Parquet { path, source })?;
        self.rows = 0;
        Ok(())
    }

    pub fn rows(&self) -> u64 {
        self.rows_total
    }

    /// Finish the file and rename it into place.
    pub fn finish(mut self) -> Result<PathBuf, StoreError> {
        self.flush()?;
        let path = self.path();
        let w = self.writer.take().expect("open");
        let file = w.into_inner().map_err(|source| StoreError::Parquet {
            path: path.clone(),
            source,
        })?;
        file.sync_all().map_err(|source| StoreError::Io {
            path: path.clone(),
            source,
        })?;
        drop(file);
        std::fs::rename(&self.tmp, &self.dest).map_err(|source| StoreError::Io { path, source })?;
        Ok(self.dest.clone())
    }
}

impl Drop for TableWriter {
    fn drop(&mut self) {
        // an unfinished table never appears under its final name
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write bytes atomically (temp file in the same directory, fsync, rename).
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    use std::io::Write;
    let path = dest.display().to_string();
    if let Some(parent) = dest.parent() {
        std::fs::create_dir_all(parent).map_err(|source| StoreError::Io {
            path: path.clone(),
            source,
        })?;
    }
    let tmp = dest.with_extension(format!(
        "{}.tmp",
        dest.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let mut f = File::create(&tmp).map_err(|source| StoreError::Io {
        path: path.clone(),
        source,
    })?;
    f.write_all(bytes).map_err(|source| StoreError::Io {
        path: path.clone(),
        source,
    })?;
    f.sync_all().map_err(|source| StoreError::Io {
        path: path.clone(),
        source,
    })?;
    std::fs::rename(&tmp, dest).map_err(|source| StoreError::Io { path, source })?;
    Ok(())
}
