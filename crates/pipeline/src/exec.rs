//! Status of every task, and execution behind the [`Executor`] trait (the
//! local executor here; a Slurm executor would submit the same tasks with
//! `sbatch --dependency` against a shared store and run them with
//! `repro run --only <id>` on the nodes).

use crate::cache::{Cache, KeyParts, Stored, TaskRecord};
use crate::error::PipelineError;
use crate::plan::{Plan, Task};
use crate::runner::{RunTask, publish_tree, run_task};
use crate::stage::{Input, Scope};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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

/// The root of the workspace of a store (`.repro/`'s parent).
fn root_of(cache: &Cache) -> &Path {
    cache.dir.parent().unwrap_or(Path::new("."))
}

/// What the finale reads: the published files of its dependencies as they
/// are under `results/` (each table and its provenance), keyed by their path
/// under the workspace. A file that is not there is simply not an input (the
/// report says what is missing).
pub fn finale_inputs(
    task: &Task,
    plan: &Plan,
    root: &Path,
) -> (BTreeMap<String, String>, Vec<Input>) {
    let mut keys = BTreeMap::new();
    let mut inputs = vec![];
    for &d in &task.deps {
        let dt = &plan.tasks[d];
        for table in dt.stage.published() {
            let rel = format!("results/{}/{}", dt.experiment, table.file);
            for rel in [rel.clone(), format!("{rel}.provenance.json")] {
                let path = root.join(&rel);
                if let Ok(h) = store::hash_file(&path) {
                    keys.insert(rel.clone(), h);
                    inputs.push(Input {
                        task: dt.id.clone(),
                        name: rel,
                        path,
                        params: dt.params.clone(),
                    });
                }
            }
        }
    }
    (keys, inputs)
}

/// A dependency whose outputs are not known yet (its id).
#[derive(Debug, thiserror::Error)]
#[error("upstream {0} is not fresh")]
pub struct UpstreamNotDone(pub String);

/// Output hashes of a task's dependencies (keyed `task:name`) and the inputs
/// to hand to the stage, or the first dependency whose outputs are not known.
pub(crate) fn input_hashes<'a>(
    task: &Task,
    plan: &Plan,
    outputs: impl Fn(usize) -> Option<&'a BTreeMap<String, String>>,
) -> Result<(BTreeMap<String, String>, Vec<Input>), UpstreamNotDone> {
    let mut keys = BTreeMap::new();
    let mut inputs = vec![];
    for &d in &task.deps {
        let dt = &plan.tasks[d];
        let Some(outs) = outputs(d) else {
            return Err(UpstreamNotDone(dt.id.clone()));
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

/// The key inputs of task `k` given its dependencies' outputs: the upstream
/// outputs, or for the finale the published files.
pub(crate) fn key_inputs<'a>(
    plan: &Plan,
    k: usize,
    cache: &Cache,
    outputs: impl Fn(usize) -> Option<&'a BTreeMap<String, String>>,
) -> Result<(BTreeMap<String, String>, Vec<Input>), UpstreamNotDone> {
    let t = &plan.tasks[k];
    if t.stage.scope() != Scope::Finale {
        return input_hashes(t, plan, outputs);
    }
    // the finale runs after what it follows, but reads the published files
    if let Some(&d) = t.deps.iter().find(|&&d| outputs(d).is_none()) {
        return Err(UpstreamNotDone(plan.tasks[d].id.clone()));
    }
    Ok(finale_inputs(t, plan, root_of(cache)))
}

/// The state of every task, with the reason for each one that is not fresh.
pub fn status(plan: &Plan, cache: &Cache) -> Vec<TaskStatus> {
    let mut outputs: Vec<Option<BTreeMap<String, String>>> = vec![None; plan.tasks.len()];
    let mut out = vec![];
    // keys with an interrupted run's checkpoint (resumed by the next run)
    let interrupted: std::collections::BTreeSet<String> = std::fs::read_dir(cache.dir.join("tmp"))
        .map(|rd| {
            rd.flatten()
                .filter(|e| crate::checkpoint::has_checkpoint(&e.path()))
                .filter_map(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.split('.').next().map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    for (k, t) in plan.tasks.iter().enumerate() {
        // the latest record of this id: read only for a task that is not fresh
        let last = || cache.last(&t.id);
        let (state, reason, key, parts) = match key_inputs(plan, k, cache, |d| outputs[d].as_ref())
        {
            Err(up) => {
                let st = if last().is_some() {
                    State::Stale
                } else {
                    State::Missing
                };
                (st, up.to_string(), None, None)
            }
            Ok((ins, _)) => {
                let parts = KeyParts::of(t, ins);
                let key = parts.key();
                let record = cache.record(&key);
                // every output's bytes, hashed once per change of the file
                let damaged = record.as_ref().and_then(|r| {
                    r.outputs
                        .iter()
                        .find(|(_, h)| !cache.object_verified(h))
                        .map(|(name, h)| {
                            format!(
                                "stored output {name} ({h}) is damaged: the next run makes it anew"
                            )
                        })
                });
                if let (Some(rec), None) = (record, &damaged) {
                    outputs[k] = Some(rec.outputs);
                    (State::Fresh, String::new(), Some(key), Some(parts))
                } else if let Some(why) = damaged {
                    (State::Stale, why, Some(key), Some(parts))
                } else if cache.failed_path(&key).is_file() {
                    let log = std::fs::read_to_string(cache.failed_path(&key)).unwrap_or_default();
                    (
                        State::Failed,
                        log.lines().next().unwrap_or("failed").to_string(),
                        Some(key),
                        Some(parts),
                    )
                } else if let Some(old) = last().map(|l| l.parts) {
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
        let reason = match &key {
            // (an interrupted run's failure already says so)
            Some(k)
                if state != State::Fresh
                    && interrupted.contains(k)
                    && !reason.contains("resumes") =>
            {
                format!("{reason}; the next run resumes an interrupted run from its checkpoint")
            }
            _ => reason,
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
    /// Something the user should know that is not a task's outcome (a
    /// corrupt stored object that is being re-made).
    fn notice(&self, _message: &str) {}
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
    /// Wall time between checkpoints of the stages that take them (`None`:
    /// only when asked to stop); see [`crate::checkpoint`].
    pub checkpoint_every: Option<std::time::Duration>,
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
    /// What happened to the finale (the report), when the plan has one and it was selected.
    pub finale: Option<Outcome>,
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

/// Whether `pattern` (a glob: `*` matches any run of characters, `/`
/// included) matches the whole task id.
pub fn glob_matches(pattern: &str, id: &str) -> bool {
    let pieces: Vec<&str> = pattern.split('*').collect();
    if pieces.len() == 1 {
        return pattern == id;
    }
    let (first, last) = (pieces[0], pieces[pieces.len() - 1]);
    if !id.starts_with(first) || id.len() < first.len() + last.len() || !id.ends_with(last) {
        return false;
    }
    let mut rest = &id[first.len()..id.len() - last.len()];
    for piece in &pieces[1..pieces.len() - 1] {
        match rest.find(piece) {
            Some(i) => rest = &rest[i + piece.len()..],
            None => return false,
        }
    }
    true
}

/// The tasks `--only PATTERN` names: the task whose id is exactly the
/// pattern; else, for a pattern with `*`, every id the glob matches as a
/// whole; else every id that contains the pattern (`--only walkers`).
pub fn matching(plan: &Plan, pattern: &str) -> Vec<bool> {
    let ids = plan.tasks.iter().map(|t| t.id.as_str());
    if let Some(k) = plan.tasks.iter().position(|t| t.id == pattern) {
        return (0..plan.tasks.len()).map(|j| j == k).collect();
    }
    if pattern.contains('*') {
        ids.map(|id| glob_matches(pattern, id)).collect()
    } else {
        ids.map(|id| id.contains(pattern)).collect()
    }
}

/// `--only` selected no task.
#[derive(Debug, thiserror::Error)]
#[error("--only {pattern}: no task matches (ids look like `{example}`; see `repro status`)")]
pub struct NoMatch {
    pub pattern: String,
    pub example: String,
}

/// The tasks selected by `--only` and everything upstream of them; the
/// finale (the report) is selected with any task it follows.
pub fn selection(plan: &Plan, only: Option<&str>) -> Result<Vec<bool>, NoMatch> {
    let n = plan.tasks.len();
    let Some(pat) = only else {
        return Ok(vec![true; n]);
    };
    let hit = matching(plan, pat);
    if !hit.contains(&true) {
        return Err(NoMatch {
            pattern: pat.to_string(),
            example: plan.tasks.first().map_or(String::new(), |t| t.id.clone()),
        });
    }
    // every dependency has a smaller plan index than its dependant (the plan
    // is built in dependency order), so one backward sweep closes the set;
    // the finale reads results/ as they are and pulls in nothing
    let mut sel = vec![false; n];
    for k in (0..n).rev() {
        let finale = plan.tasks[k].stage.scope() == Scope::Finale;
        if hit[k] || sel[k] {
            sel[k] = true;
            if !finale {
                for &d in &plan.tasks[k].deps {
                    sel[d] = true;
                }
            }
        }
    }
    for k in 0..n {
        if plan.tasks[k].stage.scope() == Scope::Finale
            && plan.tasks[k].deps.iter().any(|&d| sel[d])
        {
            sel[k] = true;
        }
    }
    Ok(sel)
}

/// Whether `--force` applies to task `k` (all selected tasks, or with
/// `--only` just the ones the pattern names).
pub(crate) fn forced(opts: &RunOptions, hit: &Option<Vec<bool>>, k: usize) -> bool {
    opts.force && hit.as_ref().is_none_or(|h| h[k])
}

/// HEAD of the git work tree at `root`, `-dirty` when tracked files changed.
pub fn git_commit(root: &Path) -> Option<String> {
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

/// Files the finale owns in its directory (stale ones are removed).
const FINALE_OWNED: &[&str] = &[".svg", ".png"];

/// Copy the task's published outputs to `results/<experiment>/` with their
/// provenance (the finale's to the report directory). A task that just ran
/// always writes its provenance; a cached one skips files that already hold
/// its bytes, task and profile.
pub(crate) fn publish(
    plan: &Plan,
    k: usize,
    record: &TaskRecord,
    cache: &Cache,
    root: &Path,
    just_ran: bool,
) -> Result<Vec<PathBuf>, PipelineError> {
    let task = &plan.tasks[k];
    let parts = &record.parts;
    if task.stage.scope() == Scope::Finale {
        return match &plan.finale_dir {
            Some(dir) => publish_tree(cache, &record.outputs, dir, FINALE_OWNED),
            None => Ok(vec![]),
        };
    }
    if task.stage.published().is_empty() {
        return Ok(vec![]);
    }
    let outputs = &record.outputs;
    // wall time of this result and everything upstream, as their records say
    // (a cached task counts the time it took when it ran); computed only when
    // a provenance file is written, since it reads every upstream record
    let pipeline_wall = || {
        let mut upstream = vec![false; k + 1];
        upstream[k] = true;
        let mut wall = 0.0;
        for j in (0..=k).rev() {
            if !upstream[j] {
                continue;
            }
            for &d in &plan.tasks[j].deps {
                upstream[d] = true;
            }
            let prov = if j == k {
                Some(record.provenance.clone())
            } else {
                cache.last(&plan.tasks[j].id).map(|r| r.provenance)
            };
            wall += prov.and_then(|p| p["wall_seconds"].as_f64()).unwrap_or(0.0);
        }
        wall
    };
    let mut published = vec![];
    let mut wall = None;
    for table in task.stage.published() {
        let name = table.file;
        let Some(h) = outputs.get(name) else {
            continue;
        };
        let dir = root.join("results").join(&task.experiment);
        let dest = dir.join(name);
        let pdest = dir.join(format!("{name}.provenance.json"));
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
        let prov = json!({
            "file": name,
            "task": task.id,
            "profile": plan.profile,
            "content_hash": h,
            "parameters": parts.params,
            "seed": parts.seed,
            "code_fingerprint": parts.code,
            "linked": parts.linked.map(),
            "inputs": parts.inputs,
            "provenance": record.provenance,
            "pipeline_wall_seconds": *wall.get_or_insert_with(pipeline_wall),
        });
        let prov = serde_json::to_string_pretty(&prov).unwrap_or_default();
        let src = cache.object_path(h);
        let bytes = std::fs::read(&src).map_err(|source| PipelineError::Io {
            path: src.display().to_string(),
            source,
        })?;
        // hash on read: damaged bytes are never published
        if store::hash_bytes(&bytes) != *h {
            return Err(PipelineError::Corrupt { hash: h.clone() });
        }
        store::write_atomic(&dest, &bytes)?;
        store::write_atomic(&pdest, prov.as_bytes())?;
        published.push(dest);
    }
    Ok(published)
}

/// Run task `k` through the one runner (or take `cached`, its record when the
/// store holds one and it is not forced) and publish it: what the local
/// executor does per task, and `repro report` for the finale.
/// Returns its outputs, whether it ran, and the files published.
#[allow(clippy::too_many_arguments)]
pub fn run_and_publish(
    plan: &Plan,
    k: usize,
    parts: &KeyParts,
    inputs: &[Input],
    cache: &Cache,
    root: &Path,
    cached: Option<Stored>,
    opts: &RunTask,
) -> Result<(BTreeMap<String, String>, bool, Vec<PathBuf>), PipelineError> {
    let key = parts.key();
    let task = &plan.tasks[k];
    let cached = match cached {
        // only publishing needs the whole record
        Some(Stored::Outputs(o))
            if task.stage.scope() != Scope::Finale && task.stage.published().is_empty() =>
        {
            return Ok((o, false, vec![]));
        }
        Some(Stored::Outputs(_)) => cache.record(&key),
        Some(Stored::Record(r)) => Some(r),
        None => None,
    };
    if let Some(rec) = cached {
        match publish(plan, k, &rec, cache, root, false) {
            Ok(published) => return Ok((rec.outputs, false, published)),
            // a damaged output: drop it (and its record) and make it anew below
            Err(PipelineError::Corrupt { hash }) => {
                cache.drop_corrupt(&hash);
                if let Some(o) = opts.notice {
                    o(&format!(
                        "{}: stored output {hash} is corrupt: dropped, the task runs again",
                        plan.tasks[k].id
                    ));
                }
            }
            Err(e) => return Err(e),
        }
    }
    // the stage reads its inputs from the store (the finale's are files in results/)
    let inputs: Vec<Input> = inputs
        .iter()
        .map(|i| {
            let mut i = i.clone();
            if let Some(h) = parts.inputs.get(&format!("{}:{}", i.task, i.name)) {
                i.path = cache.object_path(h);
            }
            i
        })
        .collect();
    let run = run_task(cache, &plan.tasks[k], parts, &inputs, opts)?;
    let rec = TaskRecord::from_json(run.record).map_err(|e| PipelineError::Object {
        hash: key.clone(),
        message: e.to_string(),
    })?;
    let published = publish(plan, k, &rec, cache, root, true)?;
    Ok((run.outputs, true, published))
}

/// The part of the plan a run executes: the tasks selected by `--only`
/// (with what they need), the ones the pattern names (for `--force`), and
/// the selected dependency graph (each task's selected dependants and how
/// many selected dependencies it waits for). Shared by the executors.
pub(crate) struct Selected {
    pub sel: Vec<bool>,
    pub hit: Option<Vec<bool>>,
    pub dependents: Vec<Vec<usize>>,
    pub remaining: Vec<usize>,
}

impl Selected {
    pub fn of(plan: &Plan, opts: &RunOptions) -> Selected {
        let n = plan.tasks.len();
        // the CLI checks the pattern first (an empty selection is an input error)
        let sel = selection(plan, opts.only.as_deref()).unwrap_or_else(|_| vec![false; n]);
        let hit = opts.only.as_deref().map(|p| matching(plan, p));
        let mut dependents: Vec<Vec<usize>> = vec![vec![]; n];
        let mut remaining = vec![0usize; n];
        for (k, t) in plan.tasks.iter().enumerate() {
            if !sel[k] {
                continue;
            }
            // the finale waits for the selected tasks it follows only
            for &d in t.deps.iter().filter(|&&d| sel[d]) {
                remaining[k] += 1;
                dependents[d].push(k);
            }
        }
        Selected {
            sel,
            hit,
            dependents,
            remaining,
        }
    }

    /// Selected tasks that wait for nothing.
    pub fn ready(&self) -> std::collections::BTreeSet<usize> {
        (0..self.sel.len())
            .filter(|&k| self.sel[k] && self.remaining[k] == 0)
            .collect()
    }
}

/// Runs tasks on this machine, several at a time within the thread budget.
pub struct LocalExecutor;

enum Slot {
    Waiting,
    Running,
    Done(BTreeMap<String, String>),
    Failed,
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
        let graph = Selected::of(plan, opts);
        let ready = graph.ready();
        let Selected {
            sel,
            hit,
            dependents,
            remaining,
        } = graph;
        let commit = git_commit(root);
        struct Shared {
            slots: Vec<Slot>,
            remaining: Vec<usize>,
            /// Ready tasks, smallest plan index first (deterministic order).
            ready: std::collections::BTreeSet<usize>,
            running: usize,
            stop: bool,
            summary: RunSummary,
            /// Tasks re-queued once because an output of theirs was corrupt.
            repaired: std::collections::BTreeSet<usize>,
            /// Whether a done task was taken from the cache (for the counts
            /// when it is re-queued).
            was_cached: Vec<bool>,
        }
        let shared = Mutex::new(Shared {
            slots: (0..n).map(|_| Slot::Waiting).collect(),
            remaining,
            ready,
            running: 0,
            stop: false,
            summary: RunSummary::default(),
            repaired: Default::default(),
            was_cached: vec![false; n],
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
                    } else if matches!(g.slots[c], Slot::Waiting) && g.remaining[c] > 0 {
                        // (a re-made task's dependants that already ran are
                        // not waiting for it)
                        g.remaining[c] -= 1;
                        if g.remaining[c] == 0 {
                            g.ready.insert(c);
                        }
                    }
                }
            }
        };
        // run task j again (an output of it was corrupt) before `waiting`,
        // which is back to Waiting: everything waiting for j waits again
        let requeue = |g: &mut Shared, j: usize, waiting: usize| {
            if matches!(g.slots[j], Slot::Done(_)) {
                // counted once, when it finishes again
                if g.was_cached[j] {
                    g.summary.cached -= 1;
                } else {
                    g.summary.ran -= 1;
                }
                g.slots[j] = Slot::Waiting;
                g.ready.insert(j);
                for &c in &dependents[j] {
                    if matches!(g.slots[c], Slot::Waiting) {
                        g.remaining[c] += 1;
                        g.ready.remove(&c);
                    }
                }
            } else {
                g.remaining[waiting] += 1;
                g.ready.remove(&waiting);
            }
        };
        std::thread::scope(|s| {
            for _ in 0..jobs {
                s.spawn(|| {
                    loop {
                        let mut g = shared.lock().unwrap();
                        let k = loop {
                            // a requested stop (SIGTERM, Ctrl-C) starts nothing new
                            if !g.stop && !crate::checkpoint::stop_requested() {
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
                        // inputs: the outputs of the (done) dependencies; the
                        // finale's: the files published under results/
                        let slots = &g.slots;
                        let (ins, inputs) = if t.stage.scope() == Scope::Finale {
                            finale_inputs(t, plan, root)
                        } else {
                            input_hashes(t, plan, |d| {
                                if let Slot::Done(o) = &slots[d] {
                                    Some(o)
                                } else {
                                    None
                                }
                            })
                            .unwrap_or_default()
                        };
                        g.slots[k] = Slot::Running;
                        g.running += 1;
                        let waiting = g.ready.len();
                        let threads = (jobs / (g.running + waiting).clamp(1, jobs)).max(1);
                        drop(g);
                        let parts = KeyParts::of(t, ins);
                        let key = parts.key();
                        let record = if forced(opts, &hit, k) {
                            None
                        } else {
                            cache.stored(&key)
                        };
                        // the inputs of a task that runs are read: check their
                        // bytes first; a corrupt one is dropped and its
                        // producer re-queued, and this task waits for it
                        if record.is_none() && t.stage.scope() != Scope::Finale {
                            let corrupt: Vec<(String, String)> = parts
                                .inputs
                                .iter()
                                .filter(|(_, h)| !cache.object_intact(h))
                                .map(|(from, h)| {
                                    let producer = from.split_once(':').map_or(from.as_str(), |p| p.0);
                                    (producer.to_string(), h.clone())
                                })
                                .collect();
                            if !corrupt.is_empty() {
                                for (producer, h) in &corrupt {
                                    cache.drop_corrupt(h);
                                    obs.notice(&format!(
                                        "{}: input {h} from {producer} is corrupt: dropped, {producer} runs again",
                                        t.id
                                    ));
                                }
                                let mut g = shared.lock().unwrap();
                                g.running -= 1;
                                g.slots[k] = Slot::Waiting;
                                let mut give_up = None;
                                for (producer, _) in &corrupt {
                                    let j = plan.tasks.iter().position(|x| x.id == *producer);
                                    match j {
                                        Some(j) if g.repaired.insert(j) || !matches!(g.slots[j], Slot::Done(_)) => {
                                            requeue(&mut g, j, k);
                                        }
                                        _ => {
                                            give_up = Some(format!(
                                                "input from {producer} is corrupt again after it was re-made"
                                            ))
                                        }
                                    }
                                }
                                if let Some(e) = give_up {
                                    g.summary.failed += 1;
                                    let log = cache.failed_path(&key);
                                    let _ = std::fs::write(&log, format!("{e}\n"));
                                    g.summary.failures.push((t.id.clone(), e.clone(), log));
                                    obs.finished(&t.id, &Outcome::Failed(e));
                                    settle(&mut g, k, None);
                                }
                                cv.notify_all();
                                continue;
                            }
                        }
                        let cached = record.is_some();
                        // kept for a failed republish (its dependants still go on)
                        let outputs = record.as_ref().map(|r| r.outputs().clone());
                        if !cached {
                            obs.started(&t.id, threads);
                        }
                        let progress = |f: f64| obs.progress(&t.id, f);
                        let r = run_and_publish(
                            plan,
                            k,
                            &parts,
                            &inputs,
                            cache,
                            root,
                            record,
                            &RunTask {
                                threads,
                                progress: &progress,
                                git_commit: commit.as_deref(),
                                commit: true,
                                notice: Some(&|m: &str| obs.notice(m)),
                                checkpoint_every: Some(opts.checkpoint_every),
                                adopt_any_host: false,
                            },
                        );
                        let mut g = shared.lock().unwrap();
                        g.running -= 1;
                        match r {
                            Ok((o, ran, published)) => {
                                g.was_cached[k] = !ran;
                                if ran {
                                    g.summary.ran += 1;
                                } else {
                                    g.summary.cached += 1;
                                }
                                g.summary.published.extend(published);
                                settle(&mut g, k, Some(o));
                                let outcome = if ran { Outcome::Ran } else { Outcome::Cached };
                                if t.stage.scope() == Scope::Finale {
                                    g.summary.finale = Some(outcome.clone());
                                }
                                obs.finished(&t.id, &outcome);
                            }
                            Err(e) => {
                                // a cached task whose publishing failed still has its
                                // outputs in the store: its dependants go on
                                let e = if cached {
                                    format!("publishing the cached result: {e}")
                                } else {
                                    e.to_string()
                                };
                                let log = cache.failed_path(&key);
                                let _ = std::fs::write(&log, format!("{e}\n"));
                                g.summary.failed += 1;
                                g.summary.failures.push((t.id.clone(), e.clone(), log));
                                if !opts.keep_going {
                                    g.stop = true;
                                }
                                if t.stage.scope() == Scope::Finale {
                                    g.summary.finale = Some(Outcome::Failed(e.clone()));
                                }
                                obs.finished(&t.id, &Outcome::Failed(e));
                                settle(&mut g, k, outputs);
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
        // a run that changed nothing leaves the record index for the next
        cache.save_index();
        g.summary
    }
}
