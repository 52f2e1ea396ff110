//! Reading `results/`: tables and their provenance sidecars.

use serde_json::Value;
use std::path::{Path, PathBuf};
use store::Table;

/// The published tables of one experiment: `results/<experiment>/`.
pub struct Results {
    root: PathBuf,
    experiment: String,
}

/// Where a published table came from (its `.provenance.json`).
#[derive(Clone, Debug, PartialEq)]
pub struct Provenance {
    pub file: String,
    pub task: String,
    /// The pipeline profile that produced it (`smoke`, `quick`, `paper`).
    pub profile: Option<String>,
    pub git_commit: Option<String>,
    pub code_fingerprint: String,
    pub parameters: Vec<(String, String)>,
    /// Wall time of this result and all its upstream tasks.
    pub pipeline_wall_seconds: Option<f64>,
    pub finished_utc: Option<String>,
    pub host: Option<String>,
    pub tool_version: Option<String>,
}

impl Results {
    /// The results of `experiment` under `results_dir`.
    pub fn new(results_dir: &Path, experiment: &str) -> Results {
        Results {
            root: results_dir.join(experiment),
            experiment: experiment.to_string(),
        }
    }

    /// How the page names a file of this experiment (`results/kiln/summary.parquet`).
    pub fn path(&self, file: &str) -> String {
        format!("results/{}/{file}", self.experiment)
    }

    /// A declared table, or why it cannot be used: missing, not a regular
    /// file (a FIFO or a device would hang the reader; a dangling link),
    /// unreadable, too large to lay out, or without the declared columns.
    pub fn table(&self, decl: &contract::TableDecl) -> Result<Table, String> {
        let path = self.root.join(decl.file);
        let shown = self.path(decl.file);
        let size = regular_file(&path).map_err(|why| format!("{shown} {why}"))?;
        if size > MAX_TABLE_BYTES {
            return Err(format!(
                "{shown} is {:.1} MB, more than the report reads ({:.0} MB): summarise it first",
                size as f64 / 1e6,
                MAX_TABLE_BYTES as f64 / 1e6
            ));
        }
        let t = store::read_table(&path).map_err(|e| format!("{shown} cannot be read: {e}"))?;
        let wrong: Vec<String> = decl
            .columns
            .iter()
            .filter(|c| !t.columns.get(c.name).is_some_and(|d| same_type(d, c.ty)))
            .map(|c| c.name.to_string())
            .collect();
        if !wrong.is_empty() {
            return Err(format!(
                "{shown} has columns {}; expected {} (missing or of another type: {})",
                t.order.join(", "),
                decl.columns
                    .iter()
                    .map(|c| c.name)
                    .collect::<Vec<_>>()
                    .join(", "),
                wrong.join(", ")
            ));
        }
        Ok(t)
    }

    pub fn provenance(&self, file: &str) -> Option<Provenance> {
        let rel = self.path(file);
        let sidecar = self.root.join(format!("{file}.provenance.json"));
        // (a FIFO here would hang read_to_string; a huge file is not ours)
        if regular_file(&sidecar).ok()? > MAX_PROVENANCE_BYTES {
            return None;
        }
        let text = std::fs::read_to_string(sidecar).ok()?;
        let v: Value = serde_json::from_str(&text).ok()?;
        let s = |x: &Value| x.as_str().map(String::from);
        let parameters = v["parameters"]
            .as_object()
            .map(|o| {
                o.iter()
                    .map(|(k, x)| {
                        (
                            k.clone(),
                            x.as_str().map_or_else(|| x.to_string(), String::from),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        Some(Provenance {
            file: rel,
            task: s(&v["task"]).unwrap_or_default(),
            profile: s(&v["profile"]),
            git_commit: s(&v["provenance"]["git_commit"]),
            code_fingerprint: s(&v["code_fingerprint"]).unwrap_or_default(),
            parameters,
            pipeline_wall_seconds: v["pipeline_wall_seconds"].as_f64(),
            finished_utc: v["provenance"]["finished_unix"].as_f64().map(utc),
            host: s(&v["provenance"]["host"]),
            tool_version: s(&v["provenance"]["tool_version"]),
        })
    }
}

/// Tables above this size are not laid out in the page.
const MAX_TABLE_BYTES: u64 = 256_000_000;
/// A provenance sidecar above this size is not one of ours.
const MAX_PROVENANCE_BYTES: u64 = 16_000_000;

/// The size of a regular file (following a symbolic link), or what it is
/// instead, worded to follow the file's name.
fn regular_file(path: &Path) -> Result<u64, String> {
    let link = std::fs::symlink_metadata(path).map_err(|_| "does not exist".to_string())?;
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(_) if link.file_type().is_symlink() => {
            let to = std::fs::read_link(path)
                .map(|t| t.display().to_string())
                .unwrap_or_default();
            return Err(format!("is a dangling symbolic link (to {to})"));
        }
        Err(e) => return Err(format!("cannot be read: {e}")),
    };
    if meta.is_file() {
        Ok(meta.len())
    } else if meta.is_dir() {
        Err("is a directory, not a table".into())
    } else {
        Err("is not a regular file (a FIFO, socket or device)".into())
    }
}

fn same_type(d: &store::ColumnData, ty: store::ColType) -> bool {
    use store::{ColType as T, ColumnData as D};
    matches!(
        (d, ty),
        (D::F64(_), T::F64)
            | (D::I64(_), T::I64)
            | (D::U64(_), T::U64)
            | (D::U32(_), T::U32)
            | (D::Bool(_), T::Bool)
            | (D::Str(_), T::Str)
    )
}

/// `2026-12-12 11:29 UTC` from Unix seconds (civil-from-days, proleptic Gregorian).
pub fn utc(unix: f64) -> String {
    let secs = unix.floor() as i64;
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_dates() {
        assert_eq!(super::utc(0.0), "1970-01-01 00:00 UTC");
        assert_eq!(super::utc(951_782_400.0), "2000-02-29 00:00 UTC");
        assert_eq!(super::utc(1_797_071_710.0), "2026-12-12 10:35 UTC");
    }
}
