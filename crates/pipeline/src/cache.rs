//! The content-addressed store under `.repro/` and the cache keys.
//!
//! key(task) = H(stage kind, schema version, code fingerprint, canonical
//! parameters (sorted, exact float text), seed, content hashes of the input
//! artifacts). Outputs live in `objects/<h[..2]>/<h>`; a task's record
//! `tasks/<key>.json` names them and is written last (atomically), so a task
//! whose record exists finished completely. `last/<H(id)>.json` keeps the most
//! recent record of every task id, which is what `status` and `explain`
//! compare against to say *why* a task is stale.

use crate::plan::Task;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The components of a key, kept for explanations.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyParts {
    pub kind: String,
    pub schema_version: u32,
    pub code: String,
    pub params: BTreeMap<String, String>,
    pub seed: u64,
    /// (upstream task id, output name) → content hash.
    pub inputs: BTreeMap<String, String>,
}

impl KeyParts {
    pub fn of(task: &Task, inputs: BTreeMap<String, String>) -> Self {
        KeyParts {
            kind: task.stage.kind().to_string(),
            schema_version: task.stage.schema_version(),
            code: task.stage.code_fingerprint(),
            params: task
                .params
                .iter()
                .map(|(k, v)| (k.clone(), v.canonical()))
                .collect(),
            seed: task.seed,
            inputs,
        }
    }

    pub fn key(&self) -> String {
        let mut s = format!(
            "kind={}\nschema={}\ncode={}\nseed={}\n",
            self.kind, self.schema_version, self.code, self.seed
        );
        for (k, v) in &self.params {
            s.push_str(&format!("param.{k}={v}\n"));
        }
        for (k, v) in &self.inputs {
            s.push_str(&format!("input.{k}={v}\n"));
        }
        store::hash_bytes(s.as_bytes())
    }

    pub fn to_json(&self) -> Value {
        json!({
            "kind": self.kind,
            "schema_version": self.schema_version,
            "code": self.code,
            "params": self.params,
            "seed": self.seed,
            "inputs": self.inputs,
        })
    }

    pub fn from_json(v: &Value) -> Option<Self> {
        let map = |x: &Value| -> BTreeMap<String, String> {
            x.as_object()
                .map(|o| {
                    o.iter()
                        .map(|(k, v)| (k.clone(), v.as_str().unwrap_or("").to_string()))
                        .collect()
                })
                .unwrap_or_default()
        };
        Some(KeyParts {
            kind: v["kind"].as_str()?.to_string(),
            schema_version: v["schema_version"].as_u64()? as u32,
            code: v["code"].as_str()?.to_string(),
            params: map(&v["params"]),
            seed: v["seed"].as_u64()?,
            inputs: map(&v["inputs"]),
        })
    }

    /// Field-by-field differences from `old`, as readable lines.
    pub fn diff(&self, old: &KeyParts) -> Vec<String> {
        let mut d = vec![];
        if self.kind != old.kind {
            d.push(format!("stage kind {} -> {}", old.kind, self.kind));
        }
        if self.schema_version != old.schema_version {
            d.push(format!(
                "schema version {} -> {}",
                old.schema_version, self.schema_version
            ));
        }
        if self.code != old.code {
            d.push(format!(
                "code changed ({} -> {})",
                &old.code[..12.min(old.code.len())],
                &self.code[..12.min(self.code.len())]
            ));
        }
        if self.seed != old.seed {
            d.push(format!("seed {} -> {}", old.seed, self.seed));
        }
        for (k, v) in &self.params {
            match old.params.get(k) {
                Some(o) if o == v => {}
                Some(o) => d.push(format!("parameter {k}: {o} -> {v}")),
                None => d.push(format!("parameter {k} added ({v})")),
            }
        }
        for k in old.params.keys() {
            if !self.params.contains_key(k) {
                d.push(format!("parameter {k} removed"));
            }
        }
        for (k, v) in &self.inputs {
            match old.inputs.get(k) {
                Some(o) if o == v => {}
                Some(_) => d.push(format!("input {k} changed")),
                None => d.push(format!("input {k} added")),
            }
        }
        for k in old.inputs.keys() {
            if !self.inputs.contains_key(k) {
                d.push(format!("input {k} removed"));
            }
        }
        d
    }
}

/// The `.repro/` directory.
pub struct Cache {
    pub dir: PathBuf,
}

impl Cache {
    pub fn open(root: &Path) -> std::io::Result<Cache> {
        let dir = root.join(".repro");
        for sub in ["objects", "tasks", "last", "failed", "tmp"] {
            std::fs::create_dir_all(dir.join(sub))?;
        }
        Ok(Cache { dir })
    }

    pub fn object_path(&self, hash: &str) -> PathBuf {
        self.dir.join("objects").join(&hash[..2]).join(hash)
    }

    fn record_path(&self, key: &str) -> PathBuf {
        self.dir.join("tasks").join(format!("{key}.json"))
    }

    fn last_path(&self, id: &str) -> PathBuf {
        self.dir
            .join("last")
            .join(format!("{}.json", &store::hash_bytes(id.as_bytes())[..32]))
    }

    pub fn failed_path(&self, key: &str) -> PathBuf {
        self.dir.join("failed").join(format!("{key}.log"))
    }

    /// The record of a completed task with this key, if its outputs are all present.
    pub fn record(&self, key: &str) -> Option<Value> {
        let text = std::fs::read_to_string(self.record_path(key)).ok()?;
        let v: Value = serde_json::from_str(&text).ok()?;
        let outs = v["outputs"].as_object()?;
        outs.values()
            .all(|h| h.as_str().is_some_and(|h| self.object_path(h).is_file()))
            .then_some(v)
    }

    /// The latest record of a task id (any key).
    pub fn last(&self, id: &str) -> Option<Value> {
        let text = std::fs::read_to_string(self.last_path(id)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Move every file of `dir` into the object store; returns name → hash.
    pub fn ingest(&self, dir: &Path) -> std::io::Result<BTreeMap<String, String>> {
        let mut out = BTreeMap::new();
        let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let path = e.path();
            if !path.is_file() {
                continue;
            }
            let name = e.file_name().to_string_lossy().to_string();
            if name.ends_with(".tmp") {
                continue;
            }
            let h = store::hash_file(&path)?;
            let dest = self.object_path(&h);
            if !dest.exists() {
                std::fs::create_dir_all(dest.parent().unwrap())?;
                std::fs::rename(&path, &dest)?;
            }
            out.insert(name, h);
        }
        Ok(out)
    }

    /// Write the record (last, atomically) and the per-id pointer.
    pub fn commit(&self, key: &str, id: &str, record: &Value) -> Result<(), store::StoreError> {
        let bytes = serde_json::to_vec_pretty(record).expect("json");
        store::write_atomic(&self.record_path(key), &bytes)?;
        store::write_atomic(&self.last_path(id), &bytes)?;
        let _ = std::fs::remove_file(self.failed_path(key));
        Ok(())
    }

    /// Every object hash referenced by a record.
    pub fn referenced(&self) -> std::collections::BTreeSet<String> {
        let mut set = std::collections::BTreeSet::new();
        if let Ok(rd) = std::fs::read_dir(self.dir.join("tasks")) {
            for e in rd.flatten() {
                if let Ok(t) = std::fs::read_to_string(e.path()) {
                    if let Ok(v) = serde_json::from_str::<Value>(&t) {
                        if let Some(o) = v["outputs"].as_object() {
                            set.extend(o.values().filter_map(|h| h.as_str().map(String::from)));
                        }
                    }
                }
            }
        }
        set
    }

    /// All stored objects (hash, path).
    pub fn objects(&self) -> Vec<(String, PathBuf)> {
        let mut v = vec![];
        if let Ok(rd) = std::fs::read_dir(self.dir.join("objects")) {
            for d in rd.flatten() {
                if let Ok(rd2) = std::fs::read_dir(d.path()) {
                    for e in rd2.flatten() {
                        v.push((e.file_name().to_string_lossy().to_string(), e.path()));
                    }
                }
            }
        }
        v.sort();
        v
    }
}

/// An exclusive lock on the store: `.repro/lock` holds "pid host".
pub struct Lock {
    path: PathBuf,
}

fn host() -> String {
    std::fs::read_to_string("/etc/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown-host".into())
}

impl Lock {
    /// Take the lock; if another live process holds it, say who.
    pub fn acquire(cache: &Cache) -> Result<Lock, String> {
        let path = cache.dir.join("lock");
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    let _ = writeln!(f, "{} {}", std::process::id(), host());
                    return Ok(Lock { path });
                }
                Err(_) => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    let mut it = text.split_whitespace();
                    let pid: Option<u32> = it.next().and_then(|p| p.parse().ok());
                    let h = it.next().unwrap_or("").to_string();
                    let alive = pid.is_some_and(|p| Path::new(&format!("/proc/{p}")).exists())
                        || h != host();
                    if alive {
                        return Err(format!(
                            "the store {} is locked by process {} on host {} (another `repro run`); wait for it to finish or remove {} if it is gone",
                            cache.dir.display(),
                            pid.map_or("?".into(), |p| p.to_string()),
                            if h.is_empty() { "?" } else { &h },
                            path.display()
                        ));
                    }
                    // stale lock of a dead process (e.g. kill -9): take it over
                    let _ = std::fs::remove_file(&path);
                }
            }
        }
        Err(format!("could not take the lock {}", path.display()))
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

pub fn hostname() -> String {
    host()
}
