//! Status of every task, and execution behind the [`Executor`] trait (the
//! local executor here; a Slurm executor would submit the same tasks with
//! `sbatch --dependency` against a shared store and run them with
//! `repro run --only <id>` on the nodes).

use crate::cache::{Cache, KeyParts, hostname};
use crate::plan::{Plan, Task};
use crate::stage::{Input, StageContext};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Where a task stands.
#[derive(Clone, Debug, PartialEq)]
pub enum State {
    Fresh,
    Stale,
    Missing,
    Failed,
}

impl State {
    pub fn as_str(&self) -> &'static str {
        match self {
            State::Fresh => "fresh",
            State::Stale => "stale",
            State::Missing => "missing",
            State::Failed => "failed",
        }
    }
}

#[derive(Clone, Debug)]
pub struct TaskStatus {
    pub id: String,
    pub stage: String,
    pub state: State,
    pub reason: String,
    /// Current key, when all inputs are known.
    pub key: Option<String>,
    pub parts: Option<KeyParts>,
}

/// Output hashes of a task's dependencies (keyed `task:name`) and the inputs
/// to hand to the stage, or the first dependency whose outputs are not known.
fn input_hashes<'a>(
    task: &Task,
    plan: &Plan,
    outputs: impl Fn(usize) -> Option<&'a BTreeMap<String, String>>,
) -> Result<(BTreeMap<String, String>, Vec<Input>), String> {
    let mut keys = BTreeMap::new();
    let mut inputs = vec![];
    for &d in &task.deps {
        let dt = &plan.tasks[d];
        let Some(outs) = outputs(d) else {
            return Err(dt.id.clone());
        };
        for (name, h) in outs {
            keys.insert(format!("{}:{name}", dt.id), h.clone());
            inputs.push(Input {
                task: dt.id.clone(),
                name: name.clone(),
                path: PathBuf::new(),
                params: dt.params.clone(),
            });
        }
    }
    Ok((keys, inputs))
}

fn outputs_of(record: &Value) -> BTreeMap<String, String> {
    record["outputs"]
        .as_object()
        .map(|o| {
            o.iter()
                .map(|(k, v)| (k.clone(), v.as_str().unwrap_or("").to_string()))
                .collect()
        })
        .unwrap_or_default()
}

/// The state of every task, with the reason for each one that is not fresh.
pub fn status(plan: &Plan, cache: &Cache) -> Vec<TaskStatus> {
    let mut outputs: Vec<Option<BTreeMap<String, String>>> = vec![None; plan.tasks.len()];
    let mut out = vec![];
    for (k, t) in plan.tasks.iter().enumerate() {
        let last = cache.last(&t.id);
        let (state, reason, key, parts) = match input_hashes(t, plan, |d| outputs[d].as_ref()) {
            Err(up) => {
                let st = if last.is_some() {
                    State::Stale
                } else {
                    State::Missing
                };
                (st, format!("upstream {up} is not fresh"), None, None)
            }
            Ok((ins, _)) => {
                let parts = KeyParts::of(t, ins);
                let key = parts.key();
                if let Some(rec) = cache.record(&key) {
                    outputs[k] = Some(outputs_of(&rec));
                    (State::Fresh, String::new(), Some(key), Some(parts))
                } else if cache.failed_path(&key).is_file() {
                    let log = std::fs::read_to_string(cache.failed_path(&key)).unwrap_or_default();
                    (
                        State::Failed,
                        log.lines().next().unwrap_or("failed").to_string(),
                        Some(key),
                        Some(parts),
                    )
                } else if let Some(old) =
                    last.as_ref().and_then(|l| KeyParts::from_json(&l["parts"]))
                {
                    let d = parts.diff(&old);
                    let reason = if d.is_empty() {
                        "outputs missing from the store".to_string()
                    } else {
                        d.join("; ")
                    };
                    (State::Stale, reason, Some(key), Some(parts))
                } else {
                    (
                        State::Missing,
                        "never run".to_string(),
                        Some(key),
                        Some(parts),
                    )
                }
            }
        };
        out.push(TaskStatus {
            id: t.id.clone(),
            stage: t.stage_name.to_string(),
            state,
            reason,
            key,
            parts,
        });
    }
    out
}

/// What happened to one task in a run.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Ran,
    Cached,
    Failed(String),
    Skipped(String),
}

/// Receives progress of a run (the CLI draws bars or plain log lines).
pub trait Observer: Sync {
    fn started(&self, _id: &str, _threads: usize) {}
    fn progress(&self, _id: &str, _fraction: f64) {}
    fn finished(&self, _id: &str, _outcome: &Outcome) {}
}

pub struct NoObserver;
impl Observer for NoObserver {}

#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Thread budget shared by concurrent tasks and the threads inside them.
    pub jobs: usize,
    /// Only tasks whose id contains this (`*` matches anything), plus what they need.
    pub only: Option<String>,
    pub keep_going: bool,
    pub force: bool,
}

#[derive(Clone, Debug, Default)]
pub struct RunSummary {
    pub ran: usize,
    pub cached: usize,
    pub failed: usize,
    pub skipped: usize,
    /// (task id, error, log path) of each failure.
    pub failures: Vec<(String, String, PathBuf)>,
    pub published: Vec<PathBuf>,
}

/// Runs a plan against a store.
pub trait Executor {
    fn execute(
        &self,
        plan: &Plan,
        cache: &Cache,
        root: &Path,
        opts: &RunOptions,
        obs: &dyn Observer,
    ) -> RunSummary;
}

/// Matches `pattern` (substring, `*` wildcards) against a task id.
pub fn matches(pattern: &str, id: &str) -> bool {
    // the pieces between `*`s must appear in order, anywhere in the id
    let mut rest = id;
    for piece in pattern.split('*').filter(|p| !p.is_empty()) {
        match rest.find(piece) {
            Some(i) => rest = &rest[i + piece.len()..],
            None => return false,
        }
    }
    true
}

/// The tasks selected by `--only` and everything upstream of them.
pub fn selection(plan: &Plan, only: Option<&str>) -> Vec<bool> {
    let n = plan.tasks.len();
    let Some(pat) = only else {
        return vec![true; n];
    };
    // every dependency has a smaller plan index than its dependant (the plan
    // is built in dependency order), so one backward sweep closes the set
    let mut sel = vec![false; n];
    for k in (0..n).rev() {
        if matches(pat, &plan.tasks[k].id) || sel[k] {
            sel[k] = true;
            for &d in &plan.tasks[k].deps {
                sel[d] = true;
            }
        }
    }
    sel
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

fn git_commit(root: &Path) -> Option<String> {
    let o = std::process::Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()?;
    if !o.status.success() {
        return None;
    }
    let head = String::from_utf8_lossy(&o.stdout).trim().to_string();
    // tracked files changed since HEAD: the code that ran is not HEAD's
    let dirty = std::process::Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .is_ok_and(|s| s.status.success() && !s.stdout.is_empty());
    Some(if dirty { format!("{head}-dirty") } else { head })
}

/// Runs tasks on this machine, several at a time within the thread budget.
pub struct LocalExecutor;

enum Slot {
    Waiting,
    Running,
    Done(BTreeMap<String, String>),
    Failed,
}

/// Copy the task's published outputs to `results/<experiment>/` with their
/// provenance. A task that just ran always writes its provenance; a cached one
/// skips files that already hold its bytes, task and profile.
fn publish(
    plan: &Plan,
    k: usize,
    parts: &KeyParts,
    record: &Value,
    cache: &Cache,
    root: &Path,
    just_ran: bool,
) -> Result<Vec<PathBuf>, String> {
    let task = &plan.tasks[k];
    if task.stage.published().is_empty() {
        return Ok(vec![]);
    }
    let outputs = outputs_of(record);
    // wall time of this result and everything upstream, as their records say
    // (a cached task counts the time it took when it ran)
    let mut upstream = vec![false; k + 1];
    upstream[k] = true;
    let mut pipeline_wall = 0.0;
    for j in (0..=k).rev() {
        if !upstream[j] {
            continue;
        }
        for &d in &plan.tasks[j].deps {
            upstream[d] = true;
        }
        let rec = if j == k {
            Some(record.clone())
        } else {
            cache.last(&plan.tasks[j].id)
        };
        pipeline_wall += rec
            .and_then(|r| r["provenance"]["wall_seconds"].as_f64())
            .unwrap_or(0.0);
    }
    let mut published = vec![];
    for name in task.stage.published() {
        let Some(h) = outputs.get(*name) else {
            continue;
        };
        let dir = root.join("results").join(&task.experiment);
        let dest = dir.join(name);
        let pdest = dir.join(format!("{name}.provenance.json"));
        let prov = json!({
            "file": name,
            "task": task.id,
            "profile": plan.profile,
            "content_hash": h,
            "parameters": parts.params,
            "seed": parts.seed,
            "code_fingerprint": parts.code,
            "inputs": parts.inputs,
            "provenance": record["provenance"],
            "pipeline_wall_seconds": pipeline_wall,
        });
        let prov = serde_json::to_string_pretty(&prov).unwrap();
        // the same bytes from the same task under the same profile: leave both
        // files alone (the timings in the provenance are not compared: they
        // are read back from JSON and need not round-trip exactly)
        let same = !just_ran
            && store::hash_file(&dest).is_ok_and(|d| d == *h)
            && std::fs::read_to_string(&pdest)
                .ok()
                .and_then(|p| serde_json::from_str::<Value>(&p).ok())
                .is_some_and(|old| {
                    old["content_hash"] == json!(h)
                        && old["task"] == json!(task.id)
                        && old["profile"] == json!(plan.profile)
                });
        if same {
            continue;
        }
        let bytes = std::fs::read(cache.object_path(h)).map_err(|e| e.to_string())?;
        store::write_atomic(&dest, &bytes).map_err(|e| e.to_string())?;
        store::write_atomic(&pdest, prov.as_bytes()).map_err(|e| e.to_string())?;
        published.push(dest);
    }
    Ok(published)
}

impl LocalExecutor {
    #[allow(clippy::too_many_arguments)]
    fn run_one(
        parts: &KeyParts,
        key: &str,
        inputs: &[Input],
        cache: &Cache,
        root: &Path,
        threads: usize,
        obs: &dyn Observer,
        commit: &Option<String>,
        plan: &Plan,
        k: usize,
    ) -> Result<(BTreeMap<String, String>, Vec<PathBuf>), String> {
        let task = &plan.tasks[k];
        let tmp = cache
            .dir
            .join("tmp")
            .join(format!("{key}.{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).map_err(|e| e.to_string())?;
        let inputs: Vec<Input> = inputs
            .iter()
            .map(|i| {
                let mut i = i.clone();
                i.path = cache.object_path(&parts.inputs[&format!("{}:{}", i.task, i.name)]);
                i
            })
            .collect();
        let started = now();
        let t0 = Instant::now();
        let progress = |f: f64| obs.progress(&task.id, f);
        let ctx = StageContext {
            task_id: &task.id,
            params: &task.params,
            seed: task.seed,
            inputs: &inputs,
            out_dir: &tmp,
            threads,
            progress: &progress,
        };
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| task.stage.run(&ctx)));
        let wall = t0.elapsed().as_secs_f64();
        match r {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = std::fs::remove_dir_all(&tmp);
                return Err(e.to_string());
            }
            Err(p) => {
                let _ = std::fs::remove_dir_all(&tmp);
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "panic".into());
                return Err(format!("stage panicked: {msg}"));
            }
        }
        let outputs = cache.ingest(&tmp).map_err(|e| e.to_string())?;
        let _ = std::fs::remove_dir_all(&tmp);
        let record = json!({
            "id": task.id,
            "stage": task.stage_name,
            "key": key,
            "parts": parts.to_json(),
            "outputs": outputs,
            "provenance": {
                "started_unix": started,
                "finished_unix": now(),
                "wall_seconds": wall,
                "threads": threads,
                "host": hostname(),
                "git_commit": commit,
                "tool_version": env!("CARGO_PKG_VERSION"),
            },
        });
        cache
            .commit(key, &task.id, &record)
            .map_err(|e| e.to_string())?;
        let published = publish(plan, k, parts, &record, cache, root, true)?;
        Ok((outputs, published))
    }
}

impl Executor for LocalExecutor {
    fn execute(
        &self,
        plan: &Plan,
        cache: &Cache,
        root: &Path,
        opts: &RunOptions,
        obs: &dyn Observer,
    ) -> RunSummary {
        let n = plan.tasks.len();
        let jobs = opts.jobs.max(1);
        let sel = selection(plan, opts.only.as_deref());
        let commit = git_commit(root);
        let mut dependents: Vec<Vec<usize>> = vec![vec![]; n];
        let mut remaining = vec![0usize; n];
        for (k, t) in plan.tasks.iter().enumerate() {
            if !sel[k] {
                continue;
            }
            remaining[k] = t.deps.len();
            for &d in &t.deps {
                dependents[d].push(k);
            }
        }
        struct Shared {
            slots: Vec<Slot>,
            remaining: Vec<usize>,
            /// Ready tasks, smallest plan index first (deterministic order).
            ready: std::collections::BTreeSet<usize>,
            running: usize,
            stop: bool,
            summary: RunSummary,
        }
        let ready = (0..n).filter(|&k| sel[k] && remaining[k] == 0).collect();
        let shared = Mutex::new(Shared {
            slots: (0..n).map(|_| Slot::Waiting).collect(),
            remaining,
            ready,
            running: 0,
            stop: false,
            summary: RunSummary::default(),
        });
        let cv = std::sync::Condvar::new();
        // mark k done or failed and release its dependents
        let settle = |g: &mut Shared, k: usize, result: Option<BTreeMap<String, String>>| {
            let ok = result.is_some();
            g.slots[k] = match result {
                Some(o) => Slot::Done(o),
                None => Slot::Failed,
            };
            let mut stack = vec![(k, ok)];
            while let Some((k, ok)) = stack.pop() {
                for &c in &dependents[k] {
                    if !ok {
                        if matches!(g.slots[c], Slot::Waiting) {
                            g.slots[c] = Slot::Failed;
                            g.ready.remove(&c);
                            g.summary.skipped += 1;
                            obs.finished(
                                &plan.tasks[c].id,
                                &Outcome::Skipped("an upstream task failed".into()),
                            );
                            stack.push((c, false));
                        }
                    } else {
                        g.remaining[c] -= 1;
                        if g.remaining[c] == 0 && matches!(g.slots[c], Slot::Waiting) {
                            g.ready.insert(c);
                        }
                    }
                }
            }
        };
        std::thread::scope(|s| {
            for _ in 0..jobs {
                s.spawn(|| {
                    loop {
                        let mut g = shared.lock().unwrap();
                        let k = loop {
                            if !g.stop {
                                if let Some(k) = g.ready.pop_first() {
                                    break Some(k);
                                }
                            }
                            if g.running == 0 {
                                break None;
                            }
                            g = cv.wait(g).unwrap();
                        };
                        let Some(k) = k else {
                            cv.notify_all();
                            return;
                        };
                        let t = &plan.tasks[k];
                        // inputs: the outputs of the (done) dependencies
                        let slots = &g.slots;
                        let (ins, inputs) = input_hashes(t, plan, |d| {
                            if let Slot::Done(o) = &slots[d] {
                                Some(o)
                            } else {
                                None
                            }
                        })
                        .expect("dependencies are done");
                        g.slots[k] = Slot::Running;
                        g.running += 1;
                        let waiting = g.ready.len();
                        drop(g);
                        let parts = KeyParts::of(t, ins);
                        let key = parts.key();
                        // --force re-runs the selected tasks; with --only, just the matching
                        // ones (their upstream is used from the cache when fresh)
                        let forced =
                            opts.force && opts.only.as_deref().is_none_or(|p| matches(p, &t.id));
                        if !forced {
                            if let Some(rec) = cache.record(&key) {
                                // a cached result is published again when results/
                                // holds another one (e.g. after another profile ran)
                                let published = publish(plan, k, &parts, &rec, cache, root, false);
                                let mut g = shared.lock().unwrap();
                                g.running -= 1;
                                // its outputs are in the store either way, so its
                                // dependants go on; a failed publish is a failure
                                // (results/ would hold a stale file)
                                match published {
                                    Ok(p) => {
                                        g.summary.cached += 1;
                                        g.summary.published.extend(p);
                                        obs.finished(&t.id, &Outcome::Cached);
                                    }
                                    Err(e) => {
                                        let e = format!("publishing the cached result: {e}");
                                        let log = cache.failed_path(&key);
                                        let _ = std::fs::write(&log, format!("{e}\n"));
                                        g.summary.failed += 1;
                                        g.summary.failures.push((t.id.clone(), e.clone(), log));
                                        if !opts.keep_going {
                                            g.stop = true;
                                        }
                                        obs.finished(&t.id, &Outcome::Failed(e));
                                    }
                                }
                                settle(&mut g, k, Some(outputs_of(&rec)));
                                cv.notify_all();
                                continue;
                            }
                        }
                        // share the budget between what runs now and what is ready
                        let running = shared.lock().unwrap().running;
                        let threads = (jobs / (running + waiting).clamp(1, jobs)).max(1);
                        obs.started(&t.id, threads);
                        let r = Self::run_one(
                            &parts, &key, &inputs, cache, root, threads, obs, &commit, plan, k,
                        );
                        let mut g = shared.lock().unwrap();
                        g.running -= 1;
                        match r {
                            Ok((o, published)) => {
                                g.summary.ran += 1;
                                g.summary.published.extend(published);
                                settle(&mut g, k, Some(o));
                                obs.finished(&t.id, &Outcome::Ran);
                            }
                            Err(e) => {
                                let log = cache.failed_path(&key);
                                let _ = std::fs::write(&log, format!("{e}\n"));
                                g.summary.failed += 1;
                                g.summary.failures.push((t.id.clone(), e.clone(), log));
                                if !opts.keep_going {
                                    g.stop = true;
                                }
                                obs.finished(&t.id, &Outcome::Failed(e));
                                settle(&mut g, k, None);
                            }
                        }
                        cv.notify_all();
                    }
                });
            }
        });
        let mut g = shared.into_inner().unwrap();
        // tasks never started because the run stopped early
        let unstarted = g
            .slots
            .iter()
            .enumerate()
            .filter(|(k, s)| sel[*k] && matches!(s, Slot::Waiting))
            .count();
        g.summary.skipped += unstarted;
        g.summary.failures.sort();
        g.summary
    }
}
