//! Shareable run archives: `repro archive` and `repro verify --archive`.
//!
//! One zip file holds a finished run as a Workflow Run RO-Crate
//! (<https://w3id.org/ro/wfrun/workflow/0.5>): `ro-crate-metadata.json` at
//! its root describes the workflow (the pipeline file), the run (a
//! `CreateAction` with the experiment files as its objects and the published
//! results and report as its results), the software and the machine. Beside
//! it: the pipeline and experiment files, `results/` with provenance, the
//! report, `Cargo.lock`, `repro/tasks.json` (every task with its key, key
//! parts and output content hashes), `repro/code.json` (commit, dirty flag,
//! compiler) and `repro/machine.json`.
//!
//! `manifest-blake3.txt` lists the BLAKE3 hash of every other file in the
//! zip, one `<hash>  <path>` line each (BagIt's manifest layout, with the
//! hash the store uses); verification re-hashes every entry against it.
//! Entries carry a fixed time stamp, so two archives of the same run are the
//! same bytes.

use crate::cache::Cache;
use crate::exec::{State, git_commit, status};
use crate::plan::Plan;
use crate::spec::PipelineSpec;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The manifest's name inside the archive.
pub const MANIFEST: &str = "manifest-blake3.txt";
/// The RO-Crate metadata file's name (at the archive's root).
pub const RO_CRATE: &str = "ro-crate-metadata.json";

#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a readable zip archive: {message}")]
    Zip { path: String, message: String },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    #[error(
        "the run is not finished: {0} task(s) of profile `{1}` are not fresh (first: {2}); run it first"
    )]
    Unfinished(usize, String, String),
}

/// What [`write_archive`] put in the archive.
#[derive(Clone, Debug, Default)]
pub struct ArchiveSummary {
    pub files: usize,
    pub bytes: u64,
}

fn rel(root: &Path, p: &Path) -> String {
    p.strip_prefix(root)
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}

/// Every regular file under `dir`, sorted (symlinks and special files are
/// left out: an archive holds content, not links).
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let Ok(t) = e.file_type() else { continue };
            if t.is_dir() {
                out.extend(files_under(&e.path()));
            } else if t.is_file() {
                out.push(e.path());
            }
        }
    }
    out.sort();
    out
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ArchiveError + '_ {
    move |source| ArchiveError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The entries of an archive of `plan`'s finished run: (path in the zip,
/// bytes), sorted by path, without the manifest.
fn entries(
    spec: &PipelineSpec,
    plan: &Plan,
    cache: &Cache,
) -> Result<BTreeMap<String, Vec<u8>>, ArchiveError> {
    let root = &spec.root;
    let st = status(plan, cache);
    let unfinished: Vec<&str> = st
        .iter()
        .filter(|s| s.state != State::Fresh)
        .map(|s| s.id.as_str())
        .collect();
    if let Some(first) = unfinished.first() {
        return Err(ArchiveError::Unfinished(
            unfinished.len(),
            plan.profile.clone(),
            first.to_string(),
        ));
    }
    let mut out: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    let add_file = |out: &mut BTreeMap<String, Vec<u8>>, p: &Path| -> Result<(), ArchiveError> {
        out.insert(rel(root, p), std::fs::read(p).map_err(io(p))?);
        Ok(())
    };
    add_file(&mut out, &spec.file)?;
    for e in &spec.experiments {
        add_file(&mut out, &e.file)?;
    }
    let lock = root.join("Cargo.lock");
    if lock.is_file() {
        add_file(&mut out, &lock)?;
    }
    for p in files_under(&root.join("results")) {
        add_file(&mut out, &p)?;
    }
    if let Some(r) = plan.finale_dir.as_ref().or(spec.report.as_ref()) {
        let r = if r.is_absolute() {
            r.clone()
        } else {
            root.join(r)
        };
        for p in files_under(&r) {
            add_file(&mut out, &p)?;
        }
    }
    // the task graph: ids, stages, keys, key parts, dependencies, outputs
    let tasks: Vec<Value> = plan
        .tasks
        .iter()
        .zip(&st)
        .map(|(t, s)| {
            let rec = s.key.as_deref().and_then(|k| cache.record(k));
            json!({
                "id": t.id,
                "stage": s.stage,
                "key": s.key,
                "parts": s.parts.as_ref().map(|p| p.to_json()),
                "after": t.deps.iter().map(|&d| plan.tasks[d].id.clone()).collect::<Vec<_>>(),
                "outputs": rec.as_ref().map(|r| json!(r.outputs)),
                "provenance": rec.map(|r| r.provenance),
            })
        })
        .collect();
    let pretty = |v: &Value| serde_json::to_vec_pretty(v).unwrap_or_default();
    out.insert(
        "repro/tasks.json".into(),
        pretty(&json!({"profile": plan.profile, "tasks": tasks})),
    );
    let rustc = st
        .iter()
        .find_map(|s| s.parts.as_ref()?.linked.get("rustc"));
    out.insert(
        "repro/code.json".into(),
        pretty(&json!({
            "git_commit": git_commit(root),
            "repro_version": env!("CARGO_PKG_VERSION"),
            "rustc": rustc,
        })),
    );
    out.insert("repro/machine.json".into(), pretty(&machine()));
    let crate_json = ro_crate(spec, plan, &out);
    out.insert(RO_CRATE.into(), pretty(&crate_json));
    Ok(out)
}

fn machine() -> Value {
    json!({
        "hostname": crate::cache::hostname(),
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
        "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    })
}

/// The Workflow Run RO-Crate description of the archive's files.
fn ro_crate(spec: &PipelineSpec, plan: &Plan, files: &BTreeMap<String, Vec<u8>>) -> Value {
    let root = &spec.root;
    let workflow = rel(root, &spec.file);
    let experiments: Vec<String> = spec
        .experiments
        .iter()
        .map(|e| rel(root, &e.file))
        .collect();
    let results: Vec<&String> = files
        .keys()
        .filter(|k| **k != workflow && !experiments.contains(k))
        .collect();
    let id = |s: &str| json!({"@id": s});
    let mut graph = vec![
        json!({
            "@id": RO_CRATE,
            "@type": "CreativeWork",
            "about": id("./"),
            "conformsTo": [
                id("https://w3id.org/ro/crate/1.1"),
                id("https://w3id.org/workflowhub/workflow-ro-crate/1.0"),
            ],
        }),
        json!({
            "@id": "./",
            "@type": "Dataset",
            "name": format!("repro run of {workflow} (profile {})", plan.profile),
            "conformsTo": [
                id("https://w3id.org/ro/wfrun/process/0.5"),
                id("https://w3id.org/ro/wfrun/workflow/0.5"),
                id("https://w3id.org/workflowhub/workflow-ro-crate/1.0"),
            ],
            "mainEntity": id(&workflow),
            "mentions": id("#run"),
            "hasPart": files.keys().map(|k| id(k)).collect::<Vec<_>>(),
        }),
        json!({
            "@id": workflow,
            "@type": ["File", "SoftwareSourceCode", "ComputationalWorkflow"],
            "name": "repro pipeline",
            "programmingLanguage": id("#repro"),
            "encodingFormat": "application/yaml",
        }),
        json!({
            "@id": "#repro",
            "@type": ["ComputerLanguage", "SoftwareApplication"],
            "name": "repro",
            "version": env!("CARGO_PKG_VERSION"),
        }),
        json!({
            "@id": "#run",
            "@type": "CreateAction",
            "name": format!("repro run --profile {}", plan.profile),
            "instrument": id(&workflow),
            "object": experiments.iter().map(|e| id(e)).collect::<Vec<_>>(),
            "result": results.iter().map(|r| id(r)).collect::<Vec<_>>(),
        }),
    ];
    for (k, bytes) in files {
        if *k == workflow {
            continue;
        }
        let format = match k.rsplit('.').next() {
            Some("yaml") => "application/yaml",
            Some("json") => "application/json",
            Some("parquet") => "application/vnd.apache.parquet",
            Some("svg") => "image/svg+xml",
            Some("png") => "image/png",
            Some("html") => "text/html",
            Some("md") => "text/markdown",
            _ => "application/octet-stream",
        };
        graph.push(json!({
            "@id": k,
            "@type": "File",
            "contentSize": bytes.len().to_string(),
            "encodingFormat": format,
        }));
    }
    json!({
        "@context": "https://w3id.org/ro/crate/1.1/context",
        "@graph": graph,
    })
}

/// Write the archive of `plan`'s finished run to `out` (atomically).
pub fn write_archive(
    spec: &PipelineSpec,
    plan: &Plan,
    cache: &Cache,
    out: &Path,
) -> Result<ArchiveSummary, ArchiveError> {
    let files = entries(spec, plan, cache)?;
    let mut manifest = String::new();
    for (k, b) in &files {
        manifest.push_str(&format!("{}  {k}\n", store::hash_bytes(b)));
    }
    let zerr = |e: zip::result::ZipError| ArchiveError::Zip {
        path: out.display().to_string(),
        message: e.to_string(),
    };
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::DEFAULT);
    // the RO-Crate metadata first, then the manifest, then the rest in order
    let order = std::iter::once((RO_CRATE, &files[RO_CRATE]))
        .chain(std::iter::once((MANIFEST, &manifest.as_bytes().to_vec())))
        .chain(
            files
                .iter()
                .filter(|(k, _)| k.as_str() != RO_CRATE)
                .map(|(k, v)| (k.as_str(), v)),
        )
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect::<Vec<_>>();
    let mut bytes = 0u64;
    for (k, v) in &order {
        z.start_file(k.as_str(), opts).map_err(zerr)?;
        z.write_all(v).map_err(io(out))?;
        bytes += v.len() as u64;
    }
    let buf = z.finish().map_err(zerr)?.into_inner();
    store::write_atomic(out, &buf).map_err(|e| ArchiveError::Invalid {
        path: out.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(ArchiveSummary {
        files: order.len(),
        bytes,
    })
}

/// One problem found by [`verify_archive`].
#[derive(Clone, Debug, PartialEq)]
pub enum ArchiveProblem {
    /// The entry's content does not match its manifest hash.
    Differs { path: String },
    /// Listed in the manifest, absent from the zip.
    Missing { path: String },
    /// In the zip, not in the manifest.
    Unlisted { path: String },
    /// Named by the RO-Crate metadata, absent from the zip.
    NotInCrate { path: String },
}

impl std::fmt::Display for ArchiveProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ArchiveProblem::Differs { path } => write!(f, "{path}: content differs from its hash"),
            ArchiveProblem::Missing { path } => write!(f, "{path}: listed in {MANIFEST}, missing"),
            ArchiveProblem::Unlisted { path } => write!(f, "{path}: not listed in {MANIFEST}"),
            ArchiveProblem::NotInCrate { path } => {
                write!(f, "{path}: described in {RO_CRATE}, missing")
            }
        }
    }
}

/// Check every entry of an archive against its manifest. `Ok(problems)`
/// (empty: intact); `Err` when the file is not an archive of ours at all.
pub fn verify_archive(path: &Path) -> Result<(usize, Vec<ArchiveProblem>), ArchiveError> {
    let p = path.display().to_string();
    let f = std::fs::File::open(path).map_err(io(path))?;
    if !f.metadata().map_err(io(path))?.is_file() {
        return Err(ArchiveError::Invalid {
            path: p,
            message: "not a regular file".into(),
        });
    }
    let zerr = |e: zip::result::ZipError| ArchiveError::Zip {
        path: p.clone(),
        message: e.to_string(),
    };
    let mut z = zip::ZipArchive::new(f).map_err(zerr)?;
    let mut contents: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    for k in 0..z.len() {
        let mut e = z.by_index(k).map_err(zerr)?;
        if e.is_dir() {
            continue;
        }
        let name = e.name().map_err(zerr)?.to_string();
        let mut b = vec![];
        // a damaged deflate stream reads as an error: the entry differs
        if e.read_to_end(&mut b).is_err() {
            b = b"\0unreadable".to_vec();
        }
        contents.insert(name, b);
    }
    let manifest = contents
        .remove(MANIFEST)
        .ok_or_else(|| ArchiveError::Invalid {
            path: p.clone(),
            message: format!("no {MANIFEST}: not a repro archive"),
        })?;
    let manifest = String::from_utf8_lossy(&manifest);
    let mut listed: BTreeMap<&str, &str> = BTreeMap::new();
    for line in manifest.lines() {
        if let Some((h, name)) = line.split_once("  ") {
            listed.insert(name, h);
        }
    }
    let mut problems = vec![];
    for (name, h) in &listed {
        match contents.get(*name) {
            None => problems.push(ArchiveProblem::Missing {
                path: name.to_string(),
            }),
            Some(b) if store::hash_bytes(b) != *h => problems.push(ArchiveProblem::Differs {
                path: name.to_string(),
            }),
            Some(_) => {}
        }
    }
    for name in contents.keys() {
        if !listed.contains_key(name.as_str()) {
            problems.push(ArchiveProblem::Unlisted { path: name.clone() });
        }
    }
    if let Some(meta) = contents.get(RO_CRATE) {
        let v: Value = serde_json::from_slice(meta).unwrap_or(Value::Null);
        for e in v["@graph"].as_array().into_iter().flatten() {
            let is_file = match &e["@type"] {
                Value::String(s) => s == "File",
                Value::Array(a) => a.iter().any(|t| t == "File"),
                _ => false,
            };
            if let (true, Some(id)) = (is_file, e["@id"].as_str()) {
                if !contents.contains_key(id) {
                    problems.push(ArchiveProblem::NotInCrate { path: id.into() });
                }
            }
        }
    } else {
        problems.push(ArchiveProblem::Missing {
            path: RO_CRATE.into(),
        });
    }
    Ok((listed.len(), problems))
}
