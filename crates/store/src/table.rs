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
    /// Append rows `off..off + len` of a column read back from a part.
    fn extend(&mut self, a: &ArrayRef, off: usize, len: usize) -> Result<(), String> {
        use arrow_array::cast::AsArray;
        use arrow_array::types::{Float64Type, Int64Type, UInt32Type, UInt64Type};
        let wrong = || format!("a part has a {} column", a.data_type());
        match self {
            Builder::F64(b) => b.append_slice(
                &a.as_primitive_opt::<Float64Type>()
                    .ok_or_else(wrong)?
                    .values()[off..off + len],
            ),
            Builder::I64(b) => b.append_slice(
                &a.as_primitive_opt::<Int64Type>()
                    .ok_or_else(wrong)?
                    .values()[off..off + len],
            ),
            Builder::U64(b) => b.append_slice(
                &a.as_primitive_opt::<UInt64Type>()
                    .ok_or_else(wrong)?
                    .values()[off..off + len],
            ),
            Builder::U32(b) => b.append_slice(
                &a.as_primitive_opt::<UInt32Type>()
                    .ok_or_else(wrong)?
                    .values()[off..off + len],
            ),
            Builder::Bool(b) => {
                let v = a.as_boolean_opt().ok_or_else(wrong)?;
                (off..off + len).for_each(|k| b.append_value(v.value(k)));
            }
            Builder::Str(b) => {
                let v = a.as_string_opt::<i32>().ok_or_else(wrong)?;
                (off..off + len).for_each(|k| b.append_value(v.value(k)));
            }
        }
        Ok(())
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
///
/// A writer can be checkpointed ([`TableWriter::checkpoint`]): what it has
/// written since the last checkpoint is closed into a *part*, a complete
/// Parquet file in the checkpoint's directory, so that it survives a kill;
/// [`TableWriter::resume`] goes on after the last part. A table written in
/// parts is assembled at [`TableWriter::finish`] by streaming the parts'
/// rows, in order, through the same row batching as a table written in one
/// go, so the published file is byte-for-byte the one an uninterrupted
/// writer produces (tested): when and how often checkpoints were taken never
/// shows in the output. The parts are left in place: the checkpoint's owner
/// removes its directory once every output is published.
pub struct TableWriter {
    schema: TableSchema,
    arrow: SchemaRef,
    builders: Vec<Builder>,
    rows: usize,
    rows_total: u64,
    writer: Option<ArrowWriter<File>>,
    tmp: PathBuf,
    dest: PathBuf,
    /// Parts closed by checkpoints, in order.
    parts: Vec<PathBuf>,
}

/// Where a [`TableWriter`] stood at a checkpoint: the parts it had closed
/// and the rows they hold.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct TableMark {
    pub parts: u32,
    pub rows: u64,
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
        let arrow = schema.arrow(meta);
        let writer = open_stream(&tmp, &arrow, &path)?;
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
            parts: vec![],
        })
    }

    /// The file of part `k` of `dest` in `dir`.
    fn part_path(dest: &Path, dir: &Path, k: u32) -> PathBuf {
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        dir.join(format!("{name}.part{k:05}"))
    }

    /// Close the rows written since the last checkpoint into the next part
    /// in `dir` (written to a temporary name, fsynced, renamed) and go on in
    /// a new stream. The returned mark is what [`TableWriter::resume`] needs.
    pub fn checkpoint(&mut self, dir: &Path) -> Result<TableMark, StoreError> {
        let path = self.path();
        std::fs::create_dir_all(dir).map_err(|source| StoreError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let part = Self::part_path(&self.dest, dir, self.parts.len() as u32);
        self.close_stream(&part)?;
        self.parts.push(part);
        self.writer = Some(open_stream(&self.tmp, &self.arrow, &path)?);
        Ok(TableMark {
            parts: self.parts.len() as u32,
            rows: self.rows_total,
        })
    }

    /// Go on writing `dest` after the checkpoint `mark` whose parts are in
    /// `dir`: parts a later, unfinished checkpoint left behind are removed;
    /// a missing part is an error.
    pub fn resume(
        dest: &Path,
        schema: TableSchema,
        meta: &[(String, String)],
        dir: &Path,
        mark: TableMark,
    ) -> Result<Self, StoreError> {
        let mut w = TableWriter::create(dest, schema, meta)?;
        for k in 0..mark.parts {
            let part = Self::part_path(dest, dir, k);
            if !part.is_file() {
                return Err(StoreError::Io {
                    path: part.display().to_string(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "a part of the checkpoint is missing",
                    ),
                });
            }
            w.parts.push(part);
        }
        let mut k = mark.parts;
        loop {
            let stale = Self::part_path(dest, dir, k);
            if std::fs::remove_file(&stale).is_err() {
                break;
            }
            k += 1;
        }
        w.rows_total = mark.rows;
        Ok(w)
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

    /// Finish the file and rename it into place (a table written in parts
    /// is assembled from them first, see [`TableWriter`]).
    pub fn finish(mut self) -> Result<PathBuf, StoreError> {
        if !self.parts.is_empty() {
            self.assemble()?;
        }
        let dest = self.dest.clone();
        self.close_stream(&dest)?;
        Ok(dest)
    }

    /// Flush, finish the stream's Parquet file, fsync it and rename it to `to`.
    fn close_stream(&mut self, to: &Path) -> Result<(), StoreError> {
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
        std::fs::rename(&self.tmp, to).map_err(|source| StoreError::Io {
            path: to.display().to_string(),
            source,
        })
    }
}

impl TableWriter {
    /// Replace the stream by one holding every part's rows and then the
    /// current stream's, pushed through the same row batching as [`push`](Self::push).
    fn assemble(&mut self) -> Result<(), StoreError> {
        use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
        let dir = self.parts[0]
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        // the rows since the last checkpoint become the last part
        self.checkpoint(&dir)?;
        let parts = std::mem::take(&mut self.parts);
        let path = self.path();
        // a fresh stream (the one `checkpoint` opened holds nothing)
        self.writer = Some(open_stream(&self.tmp, &self.arrow, &path)?);
        let total = self.rows_total;
        self.rows_total = 0;
        for part in &parts {
            let pp = part.display().to_string();
            let file = File::open(part).map_err(|source| StoreError::Io {
                path: pp.clone(),
                source,
            })?;
            let reader = ParquetRecordBatchReaderBuilder::try_new(file)
                .and_then(|b| b.with_batch_size(ROW_GROUP).build())
                .map_err(|source| StoreError::Parquet {
                    path: pp.clone(),
                    source,
                })?;
            for batch in reader {
                let batch = batch.map_err(|source| StoreError::Arrow {
                    path: pp.clone(),
                    source,
                })?;
                if batch.num_columns() != self.builders.len() {
                    return Err(StoreError::Schema {
                        path: pp,
                        column: String::new(),
                        message: format!(
                            "part has {} columns, the table {}",
                            batch.num_columns(),
                            self.builders.len()
                        ),
                    });
                }
                let mut off = 0;
                while off < batch.num_rows() {
                    let len = (ROW_GROUP - self.rows).min(batch.num_rows() - off);
                    for (b, a) in self.builders.iter_mut().zip(batch.columns()) {
                        b.extend(a, off, len)
                            .map_err(|message| StoreError::Schema {
                                path: pp.clone(),
                                column: String::new(),
                                message,
                            })?;
                    }
                    off += len;
                    self.rows += len;
                    self.rows_total += len as u64;
                    if self.rows >= ROW_GROUP {
                        self.flush()?;
                    }
                }
            }
        }
        if self.rows_total != total {
            return Err(StoreError::Damaged {
                path,
                message: format!(
                    "its parts hold {} rows, {} were written",
                    self.rows_total, total
                ),
            });
        }
        // the parts stay until the checkpoint that names them is removed by
        // its owner (after everything is published): a kill between here and
        // there resumes from that checkpoint and finishes again, to the same bytes
        Ok(())
    }
}

/// A new Parquet stream at `tmp` (zstd level 3).
fn open_stream(tmp: &Path, arrow: &SchemaRef, path: &str) -> Result<ArrowWriter<File>, StoreError> {
    let file = File::create(tmp).map_err(|source| StoreError::Io {
        path: path.to_string(),
        source,
    })?;
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(
            ZstdLevel::try_new(3).expect("valid level"),
        ))
        .build();
    ArrowWriter::try_new(file, arrow.clone(), Some(props)).map_err(|source| StoreError::Parquet {
        path: path.to_string(),
        source,
    })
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
