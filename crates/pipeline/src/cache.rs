//! The content-addressed store under `.repro/` and the cache keys.
//!
//! key(task) = H(stage kind, schema version, code fingerprint, compiler and
//! linked crate versions, canonical parameters (sorted, exact float text),
//! seed, content hashes of the input artifacts). Outputs live in `objects/<h[..2]>/<h>`; a task's record
//! `tasks/<key>.json` names them and is written last (atomically), so a task
//! whose record exists finished completely. `last/<H(id)>.json` keeps the most
//! recent record of every task id, which is what `status` and `explain`
//! compare against to say *why* a task is stale.
//!
//! **Record index** (`index/records`, a derived cache, never the truth). A
//! no-op run of 100,000 tasks spent half its time opening, reading and
//! parsing 100,000 record files and stat-ing their objects. The index lists
//! key → outputs for every record a run read, with the modification times of
//! `tasks/`, `objects/` and every object shard directory ([`DirStamp`]):
//! adding, replacing or removing any record or object changes one of them.
//! A later run trusts an entry only while every one of those times is the
//! same as when the index was written; otherwise it reads the record files
//! as before. The index is written only by a run (holding the store's lock)
//! during which none of the times changed, and which found them at least
//! [`QUIET`] old when it opened the store: a change in the same clock tick
//! as the stamp (coarse file-system timestamps) cannot hide behind it. So
//! after a run that ran tasks, the next no-op run reads the records and
//! writes the index, and the ones after it read the index.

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
    /// Compiler and locked crate versions the stage's code links.
    pub linked: crate::stage::Linked,
    pub params: BTreeMap<String, String>,
    pub seed: u64,
    /// (upstream task id, output name) → content hash.
    pub inputs: BTreeMap<String, String>,
}

impl KeyParts {
    pub fn of(task: &Task, inputs: BTreeMap<String, String>) -> Self {
        let code = &task.code;
        KeyParts {
            kind: task.stage.kind().to_string(),
            schema_version: task.stage.schema_version(),
            code: code.fingerprint.clone(),
            linked: code.linked.clone(),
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
        s.push_str("linked=");
        s.push_str(self.linked.text());
        s.push('\n');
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
            "linked": self.linked.text(),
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
            linked: match &v["linked"] {
                Value::String(s) => crate::stage::Linked::from_text(s),
                other => crate::stage::Linked::from_map(&map(other)),
            },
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
        if self.linked != old.linked {
            let (new, was) = (self.linked.map(), old.linked.map());
            if was.is_empty() {
                d.push(format!(
                    "compiler and {} linked crates recorded for the first time",
                    new.len().saturating_sub(1)
                ));
            } else {
                for (k, v) in &new {
                    match was.get(k) {
                        Some(o) if o == v => {}
                        Some(o) => d.push(format!("{k} {o} -> {v}")),
                        None => d.push(format!("now links {k} {v}")),
                    }
                }
                for (k, v) in &was {
                    if !new.contains_key(k) {
                        d.push(format!("no longer links {k} {v}"));
                    }
                }
            }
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

/// A completed task's record (`tasks/<key>.json`), read back typed.
#[derive(Clone, Debug)]
pub struct TaskRecord {
    pub id: String,
    pub key: String,
    pub parts: KeyParts,
    /// Output name → content hash.
    pub outputs: BTreeMap<String, String>,
    /// Where and when it ran (free-form JSON, copied into provenance files).
    pub provenance: Value,
}

/// Why a stored record cannot be read as one.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct CorruptRecord(pub String);

impl TaskRecord {
    pub fn parse(text: &str) -> Result<TaskRecord, CorruptRecord> {
        let raw: Value = serde_json::from_str(text).map_err(|e| CorruptRecord(e.to_string()))?;
        TaskRecord::from_json(raw)
    }
    pub fn from_json(raw: Value) -> Result<TaskRecord, CorruptRecord> {
        Self::read(raw).map_err(CorruptRecord)
    }
    fn read(raw: Value) -> Result<TaskRecord, String> {
        let s = |k: &str| {
            raw[k]
                .as_str()
                .map(String::from)
                .ok_or_else(|| format!("no `{k}`"))
        };
        let outputs = raw["outputs"]
            .as_object()
            .ok_or("no `outputs`")?
            .iter()
            .map(|(k, v)| {
                v.as_str()
                    .filter(|h| h.len() >= 2 && h.bytes().all(|b| b.is_ascii_hexdigit()))
                    .map(|h| (k.clone(), h.to_string()))
                    .ok_or_else(|| format!("output `{k}` has no content hash"))
            })
            .collect::<Result<_, String>>()?;
        Ok(TaskRecord {
            id: s("id")?,
            key: s("key")?,
            parts: KeyParts::from_json(&raw["parts"]).ok_or("no key parts")?,
            outputs,
            provenance: raw["provenance"].clone(),
        })
    }
}

/// The `.repro/` directory.
pub struct Cache {
    pub dir: PathBuf,
    /// The directories' times when the store was opened, and whether they
    /// were [`QUIET`] old then.
    opened: Option<(DirStamp, bool)>,
    index: std::sync::OnceLock<Option<RecordIndex>>,
    /// Records read through [`Cache::record`] in this process (key → outputs).
    seen: std::sync::Mutex<BTreeMap<String, BTreeMap<String, String>>>,
    /// Keys whose record this process wrote: their files, not the index, say
    /// what they hold.
    committed: std::sync::Mutex<std::collections::BTreeSet<String>>,
    /// Set when this process drops records (a corrupt object): the index is
    /// then not consulted any more (the files are).
    index_off: std::sync::atomic::AtomicBool,
}

/// How old the store's directories must be, when a run opens the store, for
/// that run to write the record index (coarse file-system clocks tick in
/// milliseconds; a second is far beyond any of them).
pub const QUIET: std::time::Duration = std::time::Duration::from_secs(1);

/// Modification times (ns since the epoch) of `tasks/`, `objects/` and each
/// object shard, by name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DirStamp(Vec<(String, u128)>);

impl DirStamp {
    fn of(dir: &Path) -> Option<DirStamp> {
        let mtime = |p: &Path| -> Option<u128> {
            let t = std::fs::metadata(p).ok()?.modified().ok()?;
            Some(t.duration_since(std::time::UNIX_EPOCH).ok()?.as_nanos())
        };
        let mut v = vec![
            ("tasks".to_string(), mtime(&dir.join("tasks"))?),
            ("objects".to_string(), mtime(&dir.join("objects"))?),
        ];
        let mut shards: Vec<(String, PathBuf)> = std::fs::read_dir(dir.join("objects"))
            .ok()?
            .flatten()
            .map(|e| {
                (
                    format!("objects/{}", e.file_name().to_string_lossy()),
                    e.path(),
                )
            })
            .collect();
        shards.sort();
        for (name, path) in shards {
            v.push((name, mtime(&path)?));
        }
        Some(DirStamp(v))
    }
    fn newest(&self) -> u128 {
        self.0.iter().map(|e| e.1).max().unwrap_or(0)
    }
    fn text(&self) -> String {
        let parts: Vec<String> = self.0.iter().map(|(n, t)| format!("{n}:{t}")).collect();
        parts.join(" ")
    }
    fn parse(text: &str) -> Option<DirStamp> {
        text.split(' ')
            .map(|p| {
                let (n, t) = p.rsplit_once(':')?;
                Some((n.to_string(), t.parse().ok()?))
            })
            .collect::<Option<Vec<_>>>()
            .map(DirStamp)
    }
}

const INDEX_MAGIC: &str = "repro-record-index 1";

/// The record index as read: key → outputs.
struct RecordIndex(std::collections::HashMap<String, BTreeMap<String, String>>);

impl RecordIndex {
    /// The entries of `text` if its stamp is `stamp`; `None` for another
    /// stamp or any line that is not an entry.
    fn parse(text: &str, stamp: &DirStamp) -> Option<RecordIndex> {
        let mut lines = text.lines();
        if lines.next()? != INDEX_MAGIC {
            return None;
        }
        let st = DirStamp::parse(lines.next()?.strip_prefix("stamp ")?)?;
        if st != *stamp {
            return None;
        }
        let hex = |h: &str| h.len() >= 2 && h.bytes().all(|b| b.is_ascii_hexdigit());
        let mut map = std::collections::HashMap::new();
        for line in lines {
            let mut f = line.split(' ');
            let key = f.next().filter(|k| hex(k))?;
            let mut outputs = BTreeMap::new();
            for o in f {
                let (name, h) = o
                    .rsplit_once('=')
                    .filter(|(n, h)| !n.is_empty() && hex(h))?;
                outputs.insert(name.to_string(), h.to_string());
            }
            map.insert(key.to_string(), outputs);
        }
        Some(RecordIndex(map))
    }
}

/// What the store holds for a key, as cheaply as it can say: the record, or
/// (from the record index) only its outputs.
pub enum Stored {
    Record(TaskRecord),
    Outputs(BTreeMap<String, String>),
}

impl Stored {
    pub fn outputs(&self) -> &BTreeMap<String, String> {
        match self {
            Stored::Record(r) => &r.outputs,
            Stored::Outputs(o) => o,
        }
    }
}

impl Cache {
    pub fn open(root: &Path) -> std::io::Result<Cache> {
        let dir = root.join(".repro");
        for sub in ["objects", "tasks", "last", "failed", "tmp"] {
            std::fs::create_dir_all(dir.join(sub))?;
        }
        let stamp = DirStamp::of(&dir);
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let opened = stamp.map(|s| {
            let quiet = s.newest() + QUIET.as_nanos() <= now;
            (s, quiet)
        });
        Ok(Cache {
            dir,
            opened,
            index: std::sync::OnceLock::new(),
            seen: Default::default(),
            committed: Default::default(),
            index_off: Default::default(),
        })
    }

    fn index_path(&self) -> PathBuf {
        self.dir.join("index").join("records")
    }

    fn index(&self) -> Option<&RecordIndex> {
        use std::sync::atomic::Ordering;
        if self.index_off.load(Ordering::Relaxed) {
            return None;
        }
        self.index
            .get_or_init(|| {
                let (stamp, _) = self.opened.as_ref()?;
                let text = std::fs::read_to_string(self.index_path()).ok()?;
                RecordIndex::parse(&text, stamp)
            })
            .as_ref()
    }

    /// The outputs of the completed task with this key: from the record
    /// index while it holds (see the module docs), else from its record
    /// ([`Cache::record`]).
    pub fn stored(&self, key: &str) -> Option<Stored> {
        if let Some(o) = self.index().and_then(|i| i.0.get(key)) {
            if !self.committed.lock().unwrap().contains(key) {
                return Some(Stored::Outputs(o.clone()));
            }
        }
        self.record(key).map(Stored::Record)
    }

    /// Write the record index: the entries that still hold and every record
    /// this process read, if the store did not change while it was open and
    /// was quiet when opened (module docs). Call it holding the store's
    /// lock, at the end of a run. Returns whether it wrote.
    pub fn save_index(&self) -> bool {
        use std::sync::atomic::Ordering;
        let Some((stamp, true)) = &self.opened else {
            return false;
        };
        if self.index_off.load(Ordering::Relaxed)
            || !self.committed.lock().unwrap().is_empty()
            || DirStamp::of(&self.dir).as_ref() != Some(stamp)
        {
            return false;
        }
        let seen = self.seen.lock().unwrap();
        let old = self.index();
        if seen.is_empty() || old.is_some_and(|i| seen.keys().all(|k| i.0.contains_key(k))) {
            return false;
        }
        let mut all: BTreeMap<&str, &BTreeMap<String, String>> =
            seen.iter().map(|(k, o)| (k.as_str(), o)).collect();
        if let Some(i) = old {
            all.extend(i.0.iter().map(|(k, o)| (k.as_str(), o)));
        }
        // names with a space or '=' cannot be written as an entry: no index
        if all
            .values()
            .flat_map(|o| o.keys())
            .any(|n| n.contains([' ', '=', '\n']))
        {
            return false;
        }
        let mut text = format!("{INDEX_MAGIC}\nstamp {}\n", stamp.text());
        for (k, o) in all {
            text.push_str(k);
            for (n, h) in o {
                text.push(' ');
                text.push_str(n);
                text.push('=');
                text.push_str(h);
            }
            text.push('\n');
        }
        let _ = std::fs::create_dir_all(self.dir.join("index"));
        write_atomic_unique(&self.index_path(), text.as_bytes()).is_ok()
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

    /// The record of a completed task with this key, if its outputs are all
    /// present. A record that cannot be read as one is reported on stderr
    /// and treated as missing (the task runs again and rewrites it).
    pub fn record(&self, key: &str) -> Option<TaskRecord> {
        let path = self.record_path(key);
        let text = std::fs::read_to_string(&path).ok()?;
        match TaskRecord::parse(&text) {
            Ok(r) => {
                let ok = r.outputs.values().all(|h| self.object_path(h).is_file());
                if ok {
                    self.seen
                        .lock()
                        .unwrap()
                        .insert(key.to_string(), r.outputs.clone());
                }
                ok.then_some(r)
            }
            Err(why) => {
                eprintln!(
                    "warning: task record {} is corrupt ({why}); treating the task as not run",
                    path.display()
                );
                None
            }
        }
    }

    /// The latest record of a task id (any key).
    pub fn last(&self, id: &str) -> Option<TaskRecord> {
        let text = std::fs::read_to_string(self.last_path(id)).ok()?;
        TaskRecord::parse(&text).ok()
    }

    /// Write the record (last, atomically) and the per-id pointer. The
    /// temporary names carry the host, the process and a counter, so two
    /// processes committing at once (jobs on two nodes of a shared store)
    /// never write into each other's temporary file; the rename is atomic.
    pub fn commit(&self, key: &str, id: &str, record: &Value) -> Result<(), store::StoreError> {
        self.committed.lock().unwrap().insert(key.to_string());
        let bytes = serde_json::to_vec_pretty(record).unwrap_or_default();
        write_atomic_unique(&self.record_path(key), &bytes)?;
        write_atomic_unique(&self.last_path(id), &bytes)?;
        let _ = std::fs::remove_file(self.failed_path(key));
        Ok(())
    }

    /// Whether the stored object's bytes still hash to its name (a missing
    /// object counts as corrupt).
    pub fn object_intact(&self, hash: &str) -> bool {
        store::hash_file(&self.object_path(hash)).is_ok_and(|h| h == hash)
    }

    /// [`Cache::object_intact`], remembered: an object hashed once is not
    /// hashed again while its size and modification time stay those it had
    /// then (a stamp in `.repro/verified/<hash>`, as git's index and DVC's
    /// state database do), so `repro status` checks every output's bytes and
    /// stays cheap when called again.
    pub fn object_verified(&self, hash: &str) -> bool {
        let path = self.object_path(hash);
        let Ok(meta) = std::fs::metadata(&path) else {
            return false;
        };
        let mtime = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos());
        let stamp = format!("{} {mtime}", meta.len());
        let stamp_path = self.dir.join("verified").join(hash);
        if std::fs::read_to_string(&stamp_path).is_ok_and(|s| s == stamp) {
            return true;
        }
        if !self.object_intact(hash) {
            return false;
        }
        let _ = std::fs::create_dir_all(stamp_path.parent().unwrap());
        let _ = store::write_atomic(&stamp_path, stamp.as_bytes());
        true
    }

    /// Drop a corrupt object: the file, and every record that names it as
    /// an output (so its task runs again and makes it anew). Returns the ids
    /// of those tasks.
    pub fn drop_corrupt(&self, hash: &str) -> Vec<String> {
        self.index_off
            .store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = std::fs::remove_file(self.object_path(hash));
        let _ = std::fs::remove_file(self.dir.join("verified").join(hash));
        let mut ids = vec![];
        if let Ok(rd) = std::fs::read_dir(self.dir.join("tasks")) {
            let mut paths: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
            paths.sort();
            for p in paths {
                let Ok(r) = std::fs::read_to_string(&p)
                    .map_err(|_| ())
                    .and_then(|t| TaskRecord::parse(&t).map_err(|_| ()))
                else {
                    continue;
                };
                if r.outputs.values().any(|h| h == hash) {
                    let _ = std::fs::remove_file(&p);
                    ids.push(r.id);
                }
            }
        }
        ids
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

/// Why the store's lock could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "locked by process {pid} on this host ({host}), another `repro` run; wait for it to finish (lock file {path})"
    )]
    Held {
        path: String,
        pid: u32,
        host: String,
    },
    #[error(
        "locked by process {pid} on host {host}; if no `repro` runs there any more, remove {path}"
    )]
    OtherHost {
        path: String,
        pid: u32,
        host: String,
    },
    #[error("lock file {path}: {message}")]
    Unusable { path: String, message: String },
}

/// An exclusive lock: a file holding "pid host" (the store's is
/// `.repro/lock`; `repro sim` takes `DIR/.sim.lock` for its output directory).
pub struct Lock {
    path: PathBuf,
    /// Set when a stale lock was taken over (say so to the user).
    pub notice: Option<String>,
}

fn host() -> String {
    std::fs::read_to_string("/etc/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty() && !h.contains(char::is_whitespace))
        .unwrap_or_else(|| "unknown-host".into())
}

impl Lock {
    /// Take the lock. A lock held by a live process on this host, or by any
    /// process on another host (whose liveness cannot be seen from here), is
    /// an error naming the holder; an empty or unreadable lock file, or one
    /// held by a dead process on this host (kill -9), is taken over, with a
    /// notice.
    ///
    /// Holding it, the store then removes what writes killed mid-way left
    /// ([`Cache::sweep_dead_writes`]).
    pub fn acquire(cache: &Cache) -> Result<Lock, LockError> {
        let lock = Lock::at(cache.dir.join("lock"))?;
        cache.sweep_dead_writes();
        Ok(lock)
    }

    /// Take the lock file `path` (see [`Lock::acquire`]).
    pub fn at(path: PathBuf) -> Result<Lock, LockError> {
        let shown = path.display().to_string();
        let mut notice = None;
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    writeln!(f, "{} {}", std::process::id(), host())
                        .and_then(|_| f.sync_all())
                        .map_err(|e| LockError::Unusable {
                            path: shown.clone(),
                            message: e.to_string(),
                        })?;
                    return Ok(Lock { path, notice });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if path.is_dir() {
                        return Err(LockError::Unusable {
                            path: shown,
                            message: "is a directory, not a lock file; remove it".into(),
                        });
                    }
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    let mut it = text.split_whitespace();
                    let pid: Option<u32> = it.next().and_then(|p| p.parse().ok());
                    let h = it.next().map(String::from);
                    match (pid, h) {
                        (Some(pid), Some(h)) if h != host() => {
                            return Err(LockError::OtherHost {
                                path: shown,
                                pid,
                                host: h,
                            });
                        }
                        (Some(pid), Some(h)) if process_alive(pid) => {
                            return Err(LockError::Held {
                                path: shown,
                                pid,
                                host: h,
                            });
                        }
                        (Some(pid), Some(_)) => {
                            notice = Some(format!(
                                "took over the lock {shown} of process {pid}, which is no longer running"
                            ))
                        }
                        _ => {
                            notice = Some(format!(
                                "took over the lock {shown}, which named no holder ({:?})",
                                text.trim()
                            ))
                        }
                    }
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => {
                    return Err(LockError::Unusable {
                        path: shown,
                        message: e.to_string(),
                    });
                }
            }
        }
        Err(LockError::Unusable {
            path: shown,
            message: "could not be taken (another process keeps recreating it)".into(),
        })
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

/// Write `bytes` to `dest` through a temporary file in the same directory
/// whose name is unique to this host, process and call, then fsync and
/// rename: concurrent writers of one destination each rename a complete file.
pub fn write_atomic_unique(dest: &Path, bytes: &[u8]) -> Result<(), store::StoreError> {
    use std::io::Write;
    use std::sync::atomic::{AtomicU64, Ordering};
    static SEQ: AtomicU64 = AtomicU64::new(0);
    let path = dest.display().to_string();
    let io = |source| store::StoreError::Io {
        path: path.clone(),
        source,
    };
    let dir = dest.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = dest
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(
        ".{name}.{}.{}.{}.tmp",
        hostname(),
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed)
    ));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, dest)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

/// The store's subdirectories that [`write_atomic_unique`] writes into.
const UNIQUE_WRITE_DIRS: [&str; 4] = ["tasks", "last", "index", "slurm"];

/// Whether `name` is the temporary file of a [`write_atomic_unique`] of a
/// process of this host that no longer runs: a write killed between its
/// create and its rename (`.{name}.{host}.{pid}.{seq}.tmp`). Files of
/// other hosts are never stale from here: nothing says whether their
/// process still runs.
pub(crate) fn dead_write(name: &str) -> bool {
    let Some(rest) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else {
        return false;
    };
    let mut it = rest.rsplitn(3, '.');
    let (Some(seq), Some(pid), Some(head)) = (it.next(), it.next(), it.next()) else {
        return false;
    };
    let Ok(pid) = pid.parse::<u32>() else {
        return false;
    };
    seq.parse::<u64>().is_ok() && head.ends_with(&format!(".{}", hostname())) && !process_alive(pid)
}

impl Cache {
    /// Remove the temporary files of writes killed mid-way ([`dead_write`])
    /// from the directories the store writes records and tables into
    /// (called with the store's lock held: [`Lock::acquire`]). A process
    /// killed between a record's create and its rename left one, which no
    /// reader takes for a record but which stayed for good. Returns how
    /// many were removed.
    pub fn sweep_dead_writes(&self) -> usize {
        let mut removed = 0;
        for sub in UNIQUE_WRITE_DIRS {
            let Ok(rd) = std::fs::read_dir(self.dir.join(sub)) else {
                continue;
            };
            for e in rd.flatten() {
                if dead_write(&e.file_name().to_string_lossy())
                    && std::fs::remove_file(e.path()).is_ok()
                {
                    removed += 1;
                }
            }
        }
        removed
    }
}

/// Whether process `pid` of this host is running.
pub fn process_alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}
