//! The Slurm executor: the same plan, cache and bytes as the local executor,
//! with each task run by `repro run-task` in a Slurm job against the shared
//! store.
//!
//! Decisions (README "Running on a cluster" says the same for users):
//! - **Submit when ready, not the whole DAG with `--dependency`.** A task's
//!   cache key includes the hashes of its inputs, so only when its upstream
//!   tasks have finished is it known whether it needs to run at all (early
//!   cutoff: an analysis whose input bytes did not change is cached and never
//!   becomes a job). The head therefore submits the tasks that are ready,
//!   those of one stage kind together as one job array with a throttle
//!   (`--array=0-N%T`), and the next wave when they finish. The price is that
//!   the DAG advances only while a head runs; a head that died is restarted
//!   and adopts what it left (below).
//! - **One poll for all jobs.** Each round is one `squeue` call for every job
//!   the head watches (finished jobs stay visible for the cluster's
//!   MinJobAge); jobs that have left the queue are looked up with one `sacct`
//!   call (or `sacct -c`, the job-completion log, where accounting storage is
//!   off). The interval starts at `poll_seconds[0]` and doubles while nothing
//!   changes, up to `poll_seconds[1]`.
//! - **The head publishes; jobs only fill the store.** A job runs the one
//!   task runner ([`crate::runner::run_task`]): outputs go into the
//!   content-addressed objects by rename, the record is written last with a
//!   host-, process- and call-unique temporary name. Publishing into
//!   `results/` and the report (which reads `results/`, seconds of work) stay
//!   with the head, so no two processes write one file of `results/`.
//! - **Adoption.** `.repro/slurm/jobs.json` lists every batch the head
//!   submitted, with its tasks' keys. An intent is written before `sbatch`
//!   and the job id after it; a restarted head finds an intent's job by its
//!   unique job name. A ready task whose key has a live job (pending or
//!   running) is adopted, never submitted again; a finished job's task is
//!   taken from the store. `submissions.log` keeps one line per submitted task.

pub mod client;
pub mod config;

pub use client::{Counts, JobInfo, SlurmCli, SlurmError, Submission, is_final};
pub use config::{ExecutorConfig, SlurmConfig, StageResources};

use crate::cache::{Cache, KeyParts, write_atomic_unique};
use crate::error::PipelineError;
use crate::exec::{
    Observer, Outcome, RunOptions, RunSummary, Selected, finale_inputs, forced, git_commit,
    input_hashes, key_inputs, publish, run_and_publish,
};
use crate::plan::{Plan, Task};
use crate::runner::{RunTask, run_task};
use crate::stage::{Input, Scope};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Tasks per array at most (Slurm's default MaxArraySize is 1001).
const MAX_ARRAY: usize = 1000;

/// One submitted task: an element of its batch's array.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct JobEntry {
    pub task: String,
    pub key: String,
    /// `SUBMITTING` until sbatch returned, then Slurm's state as last seen.
    pub state: String,
    #[serde(default)]
    pub raw: Option<String>,
    #[serde(default)]
    pub node: String,
    #[serde(default)]
    pub exit: Option<String>,
    #[serde(default)]
    pub reason: String,
    /// The head cancelled it while it was pending (a pending element that
    /// is cancelled leaves the queue at once, with no accounting entry).
    #[serde(default)]
    pub cancel_requested: bool,
}

/// One sbatch call: a job array over tasks of one stage kind.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Batch {
    /// The job name (unique: host, process, time, counter).
    pub name: String,
    pub stage: String,
    /// The array's job id, once sbatch returned it.
    pub job: Option<String>,
    pub submitted_unix: f64,
    pub tasks: Vec<JobEntry>,
}

impl Batch {
    /// Slurm's id of element `i` (`12_3`).
    pub fn element(&self, i: usize) -> Option<String> {
        self.job.as_ref().map(|j| format!("{j}_{i}"))
    }
}

/// The head's record of its submissions (`.repro/slurm/jobs.json`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct JobTable {
    pub batches: Vec<Batch>,
}

/// The Slurm directory of a store.
pub fn dir(cache: &Cache) -> PathBuf {
    cache.dir.join("slurm")
}

impl JobTable {
    fn path(cache: &Cache) -> PathBuf {
        dir(cache).join("jobs.json")
    }

    /// The table as the last head left it (empty when there is none or it
    /// cannot be read; then nothing is adopted and tasks are submitted anew).
    pub fn load(cache: &Cache) -> JobTable {
        std::fs::read_to_string(Self::path(cache))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default()
    }

    pub fn save(&self, cache: &Cache) -> Result<(), PipelineError> {
        let bytes = serde_json::to_vec_pretty(self).unwrap_or_default();
        write_atomic_unique(&Self::path(cache), &bytes)?;
        Ok(())
    }

    /// (batch, element) of a live (not final) job for `key`.
    pub fn live_for(&self, key: &str) -> Option<(usize, usize)> {
        self.batches.iter().enumerate().find_map(|(b, batch)| {
            batch
                .tasks
                .iter()
                .position(|e| e.key == key && !is_final(&e.state))
                .map(|i| (b, i))
        })
    }

    /// Drop batches whose every element is final.
    fn prune(&mut self) {
        self.batches
            .retain(|b| b.tasks.iter().any(|e| !is_final(&e.state)));
    }

    fn live(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.batches.iter().enumerate().flat_map(|(b, batch)| {
            batch
                .tasks
                .iter()
                .enumerate()
                .filter(|(_, e)| !is_final(&e.state))
                .map(move |(i, _)| (b, i))
        })
    }

    /// Bring every live entry up to date: recover the job ids of intents,
    /// one squeue call, one accounting call for what left the queue; an
    /// element that is nowhere and has a record in the store completed.
    /// Returns the entries whose state changed.
    pub fn refresh(
        &mut self,
        cache: &Cache,
        cli: &SlurmCli,
    ) -> Result<Vec<(usize, usize)>, SlurmError> {
        let mut changed = vec![];
        // intents: the head died between writing the intent and the job id
        let unnamed: Vec<String> = self
            .batches
            .iter()
            .filter(|b| b.job.is_none())
            .map(|b| b.name.clone())
            .collect();
        if !unnamed.is_empty() {
            let found = cli.query_names(&unnamed)?;
            for b in self.batches.iter_mut().filter(|b| b.job.is_none()) {
                match found.iter().find(|j| j.name == b.name) {
                    Some(j) => {
                        b.job = Some(j.id.split('_').next().unwrap_or(&j.id).to_string());
                        for e in &mut b.tasks {
                            e.state = "PENDING".into();
                        }
                    }
                    // never submitted: its tasks are submitted anew
                    None => b.tasks.clear(),
                }
            }
            self.batches.retain(|b| !b.tasks.is_empty());
        }
        let live: Vec<(usize, usize)> = self.live().collect();
        if live.is_empty() {
            return Ok(changed);
        }
        let jobs: BTreeSet<String> = live
            .iter()
            .filter_map(|&(b, _)| self.batches[b].job.clone())
            .collect();
        let jobs: Vec<String> = jobs.into_iter().collect();
        let seen = cli.query(&jobs)?;
        let by_id: BTreeMap<&str, &JobInfo> = seen.iter().map(|j| (j.id.as_str(), j)).collect();
        let mut gone = vec![];
        for &(b, i) in &live {
            let Some(id) = self.batches[b].element(i) else {
                continue;
            };
            match by_id.get(id.as_str()) {
                Some(j) => {
                    if update(&mut self.batches[b].tasks[i], j) {
                        changed.push((b, i));
                    }
                }
                None => gone.push((b, i, id)),
            }
        }
        if !gone.is_empty() {
            let ids: Vec<String> = gone.iter().map(|g| g.2.clone()).collect();
            let raw: Vec<(String, String)> = gone
                .iter()
                .filter_map(|(b, i, id)| {
                    self.batches[*b].tasks[*i]
                        .raw
                        .clone()
                        .map(|r| (r, id.clone()))
                })
                .collect();
            let acct = cli.accounting(&ids, &raw)?;
            let now = crate::runner::now();
            for (b, i, id) in gone {
                let submitted = self.batches[b].submitted_unix;
                let e = &mut self.batches[b].tasks[i];
                let before = e.clone();
                match acct.iter().find(|j| j.id == id) {
                    Some(j) => {
                        update(e, j);
                    }
                    None if cache.record(&e.key).is_some() => {
                        e.state = "COMPLETED".into();
                        e.reason = "left the queue; its record is in the store".into();
                    }
                    None if e.cancel_requested => {
                        e.state = "CANCELLED".into();
                        e.reason = "cancelled before it started".into();
                    }
                    // squeue may lag a fresh submission by a moment
                    None if now - submitted < 30.0 => {}
                    None => {
                        e.state = "LOST".into();
                        e.reason =
                            "left the queue with no record in the store and no accounting entry"
                                .into();
                    }
                }
                if *e != before {
                    changed.push((b, i));
                }
            }
        }
        Ok(changed)
    }
}

/// Take Slurm's view of a job into the entry; whether anything changed.
fn update(e: &mut JobEntry, j: &JobInfo) -> bool {
    let before = e.clone();
    e.state = j.state.clone();
    if j.raw.is_some() {
        e.raw = j.raw.clone();
    }
    if !j.node.is_empty() {
        e.node = j.node.clone();
    }
    if j.exit.is_some() {
        e.exit = j.exit.clone();
    }
    e.reason = if j.reason == "None" {
        String::new()
    } else {
        j.reason.clone()
    };
    *e != before
}

/// `--time` for a task: the configured one, else derived from its cost
/// estimate (CHOICE: three times the estimate at the store's measured engine
/// speed, at least 15 minutes, in whole minutes), else none (the partition's
/// default).
pub fn time_limit(configured: Option<&str>, estimate_seconds: Option<f64>) -> Option<String> {
    if let Some(t) = configured {
        return Some(t.to_string());
    }
    let s = estimate_seconds.filter(|s| s.is_finite() && *s >= 0.0)?;
    let minutes = (3.0 * s / 60.0).ceil().max(15.0) as u64;
    Some(format!("{}:{:02}:00", minutes / 60, minutes % 60))
}

/// Single-quote for bash.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Runs a plan's tasks as Slurm jobs; see the module documentation.
pub struct SlurmExecutor<'a> {
    pub config: SlurmConfig,
    /// The pipeline file (absolute), for the jobs' `repro run-task`.
    pub pipeline: PathBuf,
    /// The repro the jobs run (absolute).
    pub repro: PathBuf,
    /// A task's estimated wall seconds, for its time limit.
    pub estimate_seconds: &'a dyn Fn(&Task) -> Option<f64>,
    pub cli: SlurmCli,
}

enum Slot {
    Waiting,
    /// Submitted or adopted: (batch name, element).
    Queued(String, usize),
    Done(BTreeMap<String, String>),
    Failed,
}

struct Head<'p, 'e, 's> {
    plan: &'p Plan<'s>,
    cache: &'p Cache,
    root: &'p Path,
    opts: &'p RunOptions,
    obs: &'p dyn Observer,
    ex: &'p SlurmExecutor<'e>,
    slots: Vec<Slot>,
    remaining: Vec<usize>,
    dependents: Vec<Vec<usize>>,
    ready: BTreeSet<usize>,
    table: JobTable,
    summary: RunSummary,
    stop: bool,
    started: BTreeSet<usize>,
    serial: u64,
}

impl Head<'_, '_, '_> {
    fn settle(&mut self, k: usize, result: Option<BTreeMap<String, String>>) {
        let ok = result.is_some();
        self.slots[k] = match result {
            Some(o) => Slot::Done(o),
            None => Slot::Failed,
        };
        let mut stack = vec![(k, ok)];
        while let Some((k, ok)) = stack.pop() {
            for c in self.dependents[k].clone() {
                if !matches!(self.slots[c], Slot::Waiting) {
                    continue;
                }
                if !ok {
                    self.slots[c] = Slot::Failed;
                    self.ready.remove(&c);
                    self.summary.skipped += 1;
                    self.obs.finished(
                        &self.plan.tasks[c].id,
                        &Outcome::Skipped("an upstream task failed".into()),
                    );
                    stack.push((c, false));
                } else if self.remaining[c] > 0 {
                    self.remaining[c] -= 1;
                    if self.remaining[c] == 0 {
                        self.ready.insert(c);
                    }
                }
            }
        }
    }

    fn fail(&mut self, k: usize, error: String, log: PathBuf) {
        let t = &self.plan.tasks[k];
        self.summary.failed += 1;
        self.summary
            .failures
            .push((t.id.clone(), error.clone(), log));
        if t.stage.scope() == Scope::Finale {
            self.summary.finale = Some(Outcome::Failed(error.clone()));
        }
        self.obs.finished(&t.id, &Outcome::Failed(error));
        if !self.opts.keep_going {
            self.stop = true;
        }
        self.settle(k, None);
    }

    fn done(
        &mut self,
        k: usize,
        outputs: BTreeMap<String, String>,
        ran: bool,
        published: Vec<PathBuf>,
    ) {
        let t = &self.plan.tasks[k];
        let outcome = if ran { Outcome::Ran } else { Outcome::Cached };
        if ran {
            self.summary.ran += 1;
        } else {
            self.summary.cached += 1;
        }
        self.summary.published.extend(published);
        if t.stage.scope() == Scope::Finale {
            self.summary.finale = Some(outcome.clone());
        }
        self.obs.finished(&t.id, &outcome);
        self.settle(k, Some(outputs));
    }

    /// The store's record of task `k` under `key`, unless it is forced to run.
    fn stored(
        &self,
        hit: &Option<Vec<bool>>,
        k: usize,
        key: &str,
    ) -> Option<crate::cache::TaskRecord> {
        if forced(self.opts, hit, k) {
            None
        } else {
            self.cache.record(key)
        }
    }

    fn outputs(&self, d: usize) -> Option<&BTreeMap<String, String>> {
        match &self.slots[d] {
            Slot::Done(o) => Some(o),
            _ => None,
        }
    }

    /// Take the ready tasks: cached ones and the finale are finished here,
    /// tasks with a live job are adopted, the rest are returned to submit
    /// (per stage kind, in plan order).
    fn take_ready(
        &mut self,
        hit: &Option<Vec<bool>>,
    ) -> BTreeMap<&'static str, Vec<(usize, String)>> {
        let mut submit: BTreeMap<&'static str, Vec<(usize, String)>> = BTreeMap::new();
        while !self.stop && !crate::checkpoint::stop_requested() {
            let Some(k) = self.ready.pop_first() else {
                break;
            };
            let plan = self.plan;
            let t = &plan.tasks[k];
            if t.stage.scope() == Scope::Finale {
                self.run_finale(k, hit);
                continue;
            }
            let (ins, _) = input_hashes(t, plan, |d| self.outputs(d)).unwrap_or_default();
            let parts = KeyParts::of(t, ins);
            let key = parts.key();
            if let Some(rec) = self.stored(hit, k, &key) {
                match publish(plan, k, &rec, self.cache, self.root, false) {
                    Ok(p) => self.done(k, rec.outputs, false, p),
                    Err(e) => self.fail(
                        k,
                        format!("publishing the cached result: {e}"),
                        self.cache.failed_path(&key),
                    ),
                }
                continue;
            }
            if let Some((b, i)) = self.table.live_for(&key) {
                let batch = &self.table.batches[b];
                self.obs.notice(&format!(
                    "{}: adopted slurm job {} ({}) of an earlier head",
                    t.id,
                    batch.element(i).unwrap_or_else(|| batch.name.clone()),
                    batch.tasks[i].state
                ));
                self.slots[k] = Slot::Queued(batch.name.clone(), i);
                continue;
            }
            submit.entry(t.stage_name).or_default().push((k, key));
        }
        submit
    }

    /// The report reads `results/`, which only the head writes: it runs here.
    fn run_finale(&mut self, k: usize, hit: &Option<Vec<bool>>) {
        let t = &self.plan.tasks[k];
        let (ins, inputs) = finale_inputs(t, self.plan, self.root);
        let parts = KeyParts::of(t, ins);
        let key = parts.key();
        let record = self.stored(hit, k, &key);
        if record.is_none() {
            self.obs.started(&t.id, 1);
        }
        let commit = git_commit(self.root);
        let progress = |f: f64| self.obs.progress(&t.id, f);
        let r = run_and_publish(
            self.plan,
            k,
            &parts,
            &inputs,
            self.cache,
            self.root,
            record.map(crate::cache::Stored::Record),
            &RunTask {
                threads: self.opts.jobs.max(1),
                progress: &progress,
                git_commit: commit.as_deref(),
                commit: true,
                notice: Some(&|m: &str| self.obs.notice(m)),
                checkpoint_every: Some(self.opts.checkpoint_every),
                adopt_any_host: false,
            },
        );
        match r {
            Ok((o, ran, p)) => self.done(k, o, ran, p),
            Err(e) => {
                let log = self.cache.failed_path(&key);
                let _ = std::fs::write(&log, format!("{e}\n"));
                self.fail(k, e.to_string(), log);
            }
        }
    }

    /// The jobs' logs, by absolute path (the workspace is canonical here).
    fn logs(&self) -> PathBuf {
        self.root.join(".repro").join("slurm").join("logs")
    }

    fn log_pattern(&self) -> PathBuf {
        self.logs().join("%A_%a.log")
    }

    fn log_of(&self, job: &Option<String>, i: usize) -> PathBuf {
        match job {
            Some(j) => self.logs().join(format!("{j}_{i}.log")),
            None => self.logs(),
        }
    }

    /// Submit tasks of one stage kind as one array: intent, sbatch, job id.
    fn submit(&mut self, stage: &str, tasks: &[(usize, String)]) {
        let cfg = &self.ex.config;
        let res = cfg.resources(stage);
        let cpus = res.cpus.unwrap_or(1);
        self.serial += 1;
        let name = format!(
            "repro-{stage}-{}-{}-{}-{}",
            crate::cache::hostname(),
            std::process::id(),
            (crate::runner::now() * 1000.0) as u64,
            self.serial
        );
        let sdir = dir(self.cache);
        let script = sdir.join("batches").join(format!("{name}.sh"));
        let list = sdir.join("batches").join(format!("{name}.tasks"));
        // the longest estimate of the array sets its time limit
        let estimate = tasks
            .iter()
            .filter_map(|(k, _)| (self.ex.estimate_seconds)(&self.plan.tasks[*k]))
            .fold(None, |a: Option<f64>, s| Some(a.map_or(s, |a| a.max(s))));
        let time = time_limit(res.time.as_deref(), estimate);
        let mut text = format!(
            "#!/bin/bash\n# repro: {} task(s) of stage {stage}, one per array element (list: {})\n",
            tasks.len(),
            list.display()
        );
        for line in &cfg.setup {
            text.push_str(line);
            text.push('\n');
        }
        let mut cmd = format!(
            "exec {} run-task {} --profile {} --tasks {} --index \"${{SLURM_ARRAY_TASK_ID:-0}}\" --threads {cpus}",
            quote(&self.ex.repro.display().to_string()),
            quote(&self.ex.pipeline.display().to_string()),
            quote(&self.plan.profile),
            quote(&list.display().to_string()),
        );
        if self.opts.force {
            cmd.push_str(" --force");
        }
        if let Some(every) = self.opts.checkpoint_every {
            cmd.push_str(&format!(" --checkpoint-every {}", every.as_secs_f64()));
        } else {
            cmd.push_str(" --checkpoint-every 0");
        }
        text.push_str(&cmd);
        text.push('\n');
        let tasks_text: String = tasks
            .iter()
            .map(|(k, key)| format!("{}\t{key}\n", self.plan.tasks[*k].id))
            .collect();
        let batch = Batch {
            name: name.clone(),
            stage: stage.to_string(),
            job: None,
            submitted_unix: crate::runner::now(),
            tasks: tasks
                .iter()
                .map(|(k, key)| JobEntry {
                    task: self.plan.tasks[*k].id.clone(),
                    key: key.clone(),
                    state: "SUBMITTING".into(),
                    raw: None,
                    node: String::new(),
                    exit: None,
                    reason: String::new(),
                    cancel_requested: false,
                })
                .collect(),
        };
        self.table.batches.push(batch);
        let b = self.table.batches.len() - 1;
        let prepared = (|| -> Result<(), PipelineError> {
            let io = |p: &Path| {
                let path = p.display().to_string();
                move |source| PipelineError::Io { path, source }
            };
            std::fs::create_dir_all(sdir.join("logs")).map_err(io(&sdir))?;
            write_atomic_unique(&list, tasks_text.as_bytes())?;
            write_atomic_unique(&script, text.as_bytes())?;
            // the intent, before sbatch: a head killed in between finds the job by name
            self.table.save(self.cache)
        })();
        let log = self.log_pattern();
        let submitted = prepared.map_err(|e| e.to_string()).and_then(|()| {
            self.ex
                .cli
                .submit(&Submission {
                    name: &name,
                    script: &script,
                    count: tasks.len(),
                    throttle: cfg.array_throttle,
                    chdir: self.root,
                    log: &log,
                    cpus,
                    mem: res.mem.as_deref(),
                    time: time.as_deref(),
                    partition: cfg.partition.as_deref(),
                    account: cfg.account.as_deref(),
                    qos: cfg.qos.as_deref(),
                    extra: &cfg.sbatch,
                })
                .map_err(|e| e.to_string())
        });
        match submitted {
            Ok(job) => {
                let batch = &mut self.table.batches[b];
                batch.job = Some(job.clone());
                for e in &mut batch.tasks {
                    e.state = "PENDING".into();
                }
                let lines: String = batch
                    .tasks
                    .iter()
                    .enumerate()
                    .map(|(i, e)| format!("{job}_{i}\t{}\t{}\n", e.task, e.key))
                    .collect();
                append(&sdir.join("submissions.log"), &lines);
                if let Err(e) = self.table.save(self.cache) {
                    self.obs
                        .notice(&format!("slurm: could not write the job table: {e}"));
                }
                self.obs.notice(&format!(
                    "slurm: submitted job {job} ({} {stage} task(s), {cpus} cpu(s){})",
                    tasks.len(),
                    time.as_deref()
                        .map_or(String::new(), |t| format!(", time {t}"))
                ));
                for (i, (k, _)) in tasks.iter().enumerate() {
                    self.slots[*k] = Slot::Queued(name.clone(), i);
                }
            }
            Err(e) => {
                self.table.batches.remove(b);
                let _ = self.table.save(self.cache);
                for (k, key) in tasks {
                    let log = self.cache.failed_path(key);
                    let msg = format!("submitting to Slurm: {e}");
                    let _ = std::fs::write(&log, format!("{msg}\n"));
                    self.fail(*k, msg, log);
                }
            }
        }
    }

    /// Finish the queued tasks whose jobs are final; announce started ones.
    fn collect(&mut self) {
        for k in 0..self.slots.len() {
            let Slot::Queued(name, i) = &self.slots[k] else {
                continue;
            };
            let (name, i) = (name.clone(), *i);
            // (the entry, not its whole batch: arrays hold up to 1,000 tasks)
            let Some(batch) = self.table.batches.iter().find(|b| b.name == name) else {
                continue;
            };
            let e = batch.tasks[i].clone();
            let (stage, job) = (batch.stage.clone(), batch.job.clone());
            let e = &e;
            if e.state == "RUNNING" && self.started.insert(k) {
                let cpus = self.ex.config.resources(&stage).cpus.unwrap_or(1);
                self.obs.started(&self.plan.tasks[k].id, cpus as usize);
            }
            if !is_final(&e.state) {
                continue;
            }
            let id = job.as_ref().map_or(name, |j| format!("{j}_{i}"));
            let record = (e.state == "COMPLETED")
                .then(|| self.cache.record(&e.key))
                .flatten();
            if let Some(rec) = record {
                match publish(self.plan, k, &rec, self.cache, self.root, true) {
                    Ok(p) => self.done(k, rec.outputs, true, p),
                    Err(err) => self.fail(k, format!("publishing: {err}"), self.log_of(&job, i)),
                }
                continue;
            }
            if e.cancel_requested && e.state == "CANCELLED" {
                self.summary.skipped += 1;
                self.obs.finished(
                    &self.plan.tasks[k].id,
                    &Outcome::Skipped("cancelled before it started: the run stopped".into()),
                );
                self.settle(k, None);
                continue;
            }
            let told = std::fs::read_to_string(self.cache.failed_path(&e.key))
                .ok()
                .and_then(|t| t.lines().next().map(str::to_string))
                .filter(|l| !l.is_empty());
            let mut msg = format!(
                "slurm job {id} {}{}{}",
                e.state,
                e.exit
                    .as_deref()
                    .map_or(String::new(), |x| format!(" (exit {x})")),
                if e.reason.is_empty() {
                    String::new()
                } else {
                    format!(", {}", e.reason)
                }
            );
            if e.state == "COMPLETED" {
                msg.push_str(": the job ended but left no record in the store");
            }
            if let Some(t) = told {
                msg.push_str(&format!(": {t}"));
            }
            let log = self.log_of(&job, i);
            self.fail(k, msg, log);
        }
    }

    fn queued(&self) -> Vec<String> {
        let mut ids = BTreeSet::new();
        for s in &self.slots {
            if let Slot::Queued(name, _) = s {
                if let Some(j) = self
                    .table
                    .batches
                    .iter()
                    .find(|b| &b.name == name)
                    .and_then(|b| b.job.clone())
                {
                    ids.insert(j);
                }
            }
        }
        ids.into_iter().collect()
    }
}

fn append(path: &Path, text: &str) {
    use std::io::Write;
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
    {
        let _ = f.write_all(text.as_bytes());
    }
}

impl crate::exec::Executor for SlurmExecutor<'_> {
    fn execute(
        &self,
        plan: &Plan,
        cache: &Cache,
        root: &Path,
        opts: &RunOptions,
        obs: &dyn Observer,
    ) -> RunSummary {
        let n = plan.tasks.len();
        let graph = Selected::of(plan, opts);
        let ready = graph.ready();
        let Selected {
            sel,
            hit,
            dependents,
            remaining,
        } = graph;
        let mut table = JobTable::load(cache);
        table.prune();
        let mut h = Head {
            plan,
            cache,
            root,
            opts,
            obs,
            ex: self,
            slots: (0..n).map(|_| Slot::Waiting).collect(),
            remaining,
            dependents,
            ready,
            table,
            summary: RunSummary::default(),
            stop: false,
            started: BTreeSet::new(),
            serial: 0,
        };
        let t0 = Instant::now();
        let (first, longest) = self.config.poll_seconds;
        let mut interval = first;
        let mut failures_in_a_row = 0;
        // what an earlier head left: up to date before anything is adopted
        if !h.table.batches.is_empty() {
            if let Err(e) = h.table.refresh(cache, &self.cli) {
                obs.notice(&format!("slurm: {e}"));
            }
            let _ = h.table.save(cache);
        }
        let mut pending_cancelled = false;
        loop {
            let submit = h.take_ready(&hit);
            for (stage, tasks) in submit {
                for chunk in tasks.chunks(MAX_ARRAY) {
                    h.submit(stage, chunk);
                }
            }
            if crate::checkpoint::stop_requested() {
                let ids = h.queued();
                if self.config.cancel_on_interrupt {
                    match self.cli.cancel(&ids, false) {
                        Ok(()) => obs.notice(&format!(
                            "slurm: cancelled job(s) {} (running simulations checkpoint first; the next run resumes them)",
                            ids.join(", ")
                        )),
                        Err(e) => obs.notice(&format!("slurm: cancelling {}: {e}", ids.join(","))),
                    }
                } else if !ids.is_empty() {
                    obs.notice(&format!(
                        "slurm: job(s) {} left in the queue; the next `repro run --executor slurm` adopts them",
                        ids.join(", ")
                    ));
                }
                break;
            }
            // a failure without --keep-going: what has not started yet is not started
            if h.stop && !pending_cancelled {
                pending_cancelled = true;
                let mut pending = vec![];
                for b in &mut h.table.batches {
                    for i in 0..b.tasks.len() {
                        if b.tasks[i].state == "PENDING" {
                            if let Some(id) = b.element(i) {
                                b.tasks[i].cancel_requested = true;
                                pending.push(id);
                            }
                        }
                    }
                }
                if !pending.is_empty() {
                    // (one that started meanwhile is left to finish)
                    if let Err(e) = self.cli.cancel(&pending, true) {
                        obs.notice(&format!("slurm: cancelling pending jobs: {e}"));
                    }
                    let _ = h.table.save(cache);
                }
            }
            if !h.slots.iter().any(|s| matches!(s, Slot::Queued(..))) {
                break;
            }
            // wait, watching for a stop request
            let until = Instant::now() + Duration::from_secs_f64(interval);
            while Instant::now() < until && !crate::checkpoint::stop_requested() {
                std::thread::sleep(Duration::from_millis(50));
            }
            if crate::checkpoint::stop_requested() {
                continue;
            }
            match h.table.refresh(cache, &self.cli) {
                Ok(changed) => {
                    failures_in_a_row = 0;
                    if changed.is_empty() {
                        interval = (interval * 2.0).min(longest);
                    } else {
                        interval = first;
                        if let Err(e) = h.table.save(cache) {
                            obs.notice(&format!("slurm: could not write the job table: {e}"));
                        }
                    }
                }
                Err(e) => {
                    failures_in_a_row += 1;
                    obs.notice(&format!(
                        "slurm: polling failed ({failures_in_a_row} in a row): {e}"
                    ));
                    interval = (interval * 2.0).min(longest);
                    // CHOICE: 20 failed polls (about 15 min at the longest interval)
                    if failures_in_a_row >= 20 {
                        for k in 0..n {
                            if let Slot::Queued(..) = h.slots[k] {
                                let log = h.logs();
                                h.fail(k, format!("lost contact with Slurm: {e}"), log);
                            }
                        }
                        break;
                    }
                }
            }
            h.collect();
        }
        let _ = h.table.save(cache);
        let unstarted = h
            .slots
            .iter()
            .enumerate()
            .filter(|(k, s)| sel[*k] && matches!(s, Slot::Waiting | Slot::Queued(..)))
            .count();
        h.summary.skipped += unstarted;
        h.summary.failures.sort();
        obs.notice(&format!(
            "slurm: {} Slurm command(s) in {:.0} s ({})",
            self.cli.counts.total(),
            t0.elapsed().as_secs_f64(),
            self.cli.counts.line()
        ));
        h.summary
    }
}

/// What `repro run-task` did on a node.
#[derive(Debug, PartialEq)]
pub enum NodeRun {
    Ran,
    /// The store already held the task's record (another job made it).
    Stored,
}

#[derive(Debug, thiserror::Error)]
pub enum RunTaskError {
    #[error("no task {0} in this pipeline and profile")]
    UnknownTask(String),
    #[error(
        "{task}: upstream {upstream} has no record in the store (was the store moved, or cleaned by gc?)"
    )]
    Upstream { task: String, upstream: String },
    #[error(
        "{task}: the key here ({here}) is not the key it was submitted for ({submitted}): the pipeline, its inputs or the repro binary changed since submission; run `repro run` again"
    )]
    KeyChanged {
        task: String,
        here: String,
        submitted: String,
    },
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

/// The key parts and inputs (with object paths) of task `k`, from the
/// records of its upstream tasks in the store.
fn stored_inputs(
    plan: &Plan,
    cache: &Cache,
    k: usize,
) -> Result<(KeyParts, Vec<Input>), RunTaskError> {
    // the upstream closure, in plan order (dependencies have smaller indices)
    let mut need = vec![false; k + 1];
    need[k] = true;
    for j in (0..=k).rev() {
        if need[j] {
            for &d in &plan.tasks[j].deps {
                need[d] = true;
            }
        }
    }
    let mut outputs: Vec<Option<BTreeMap<String, String>>> = vec![None; k + 1];
    for j in 0..k {
        if !need[j] {
            continue;
        }
        let (ins, _) = key_inputs(plan, j, cache, |d| outputs[d].as_ref()).map_err(|u| {
            RunTaskError::Upstream {
                task: plan.tasks[k].id.clone(),
                upstream: u.0,
            }
        })?;
        let key = KeyParts::of(&plan.tasks[j], ins).key();
        outputs[j] = cache.record(&key).map(|r| r.outputs);
    }
    let (ins, inputs) = key_inputs(plan, k, cache, |d| outputs[d].as_ref()).map_err(|u| {
        RunTaskError::Upstream {
            task: plan.tasks[k].id.clone(),
            upstream: u.0,
        }
    })?;
    let parts = KeyParts::of(&plan.tasks[k], ins);
    let inputs = inputs
        .into_iter()
        .map(|mut i| {
            if let Some(h) = parts.inputs.get(&format!("{}:{}", i.task, i.name)) {
                i.path = cache.object_path(h);
            }
            i
        })
        .collect();
    Ok((parts, inputs))
}

/// Run one submitted task on a node (`repro run-task`): its key from the
/// store must be the one it was submitted with; the outputs and the record
/// go into the store; nothing is published (the head does that). With
/// `force`, a stored record does not stop it.
pub fn run_submitted(
    plan: &Plan,
    cache: &Cache,
    task_id: &str,
    submitted_key: &str,
    force: bool,
    opts: &RunTask,
) -> Result<NodeRun, RunTaskError> {
    let k = plan
        .tasks
        .iter()
        .position(|t| t.id == task_id)
        .ok_or_else(|| RunTaskError::UnknownTask(task_id.to_string()))?;
    let (parts, inputs) = stored_inputs(plan, cache, k)?;
    let key = parts.key();
    if key != submitted_key {
        return Err(RunTaskError::KeyChanged {
            task: task_id.to_string(),
            here: key,
            submitted: submitted_key.to_string(),
        });
    }
    if !force && cache.record(&key).is_some() {
        return Ok(NodeRun::Stored);
    }
    run_task(cache, &plan.tasks[k], &parts, &inputs, opts)?;
    Ok(NodeRun::Ran)
}

/// Live jobs of the store's job table (refreshed with one squeue call when
/// Slurm answers): key → (job id, state, node), for `repro status`.
pub fn live_jobs(cache: &Cache) -> BTreeMap<String, (String, String, String)> {
    let mut table = JobTable::load(cache);
    table.prune();
    if table.batches.is_empty() {
        return BTreeMap::new();
    }
    let _ = table.refresh(cache, &SlurmCli::default());
    let mut out = BTreeMap::new();
    for b in &table.batches {
        for (i, e) in b.tasks.iter().enumerate() {
            if !is_final(&e.state) {
                out.insert(
                    e.key.clone(),
                    (
                        b.element(i).unwrap_or_else(|| b.name.clone()),
                        e.state.clone(),
                        e.node.clone(),
                    ),
                );
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits() {
        assert_eq!(
            time_limit(Some("2:00:00"), Some(5.0)).as_deref(),
            Some("2:00:00")
        );
        assert_eq!(time_limit(None, None), None);
        // at least 15 minutes
        assert_eq!(time_limit(None, Some(10.0)).as_deref(), Some("0:15:00"));
        // three times 1 h
        assert_eq!(time_limit(None, Some(3600.0)).as_deref(), Some("3:00:00"));
        assert_eq!(time_limit(None, Some(1234.0)).as_deref(), Some("1:02:00"));
    }

    #[test]
    fn quoting_for_bash() {
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), r"'it'\''s'");
    }

    #[test]
    fn the_table_finds_live_jobs_only() {
        let e = |key: &str, state: &str| JobEntry {
            task: "t".into(),
            key: key.into(),
            state: state.into(),
            raw: None,
            node: String::new(),
            exit: None,
            reason: String::new(),
            cancel_requested: false,
        };
        let mut t = JobTable {
            batches: vec![
                Batch {
                    name: "a".into(),
                    stage: "simulate".into(),
                    job: Some("7".into()),
                    submitted_unix: 0.0,
                    tasks: vec![e("k1", "COMPLETED"), e("k2", "RUNNING")],
                },
                Batch {
                    name: "b".into(),
                    stage: "simulate".into(),
                    job: Some("8".into()),
                    submitted_unix: 0.0,
                    tasks: vec![e("k1", "PENDING"), e("k3", "FAILED")],
                },
            ],
        };
        assert_eq!(t.live_for("k1"), Some((1, 0)));
        assert_eq!(t.live_for("k2"), Some((0, 1)));
        assert_eq!(t.live_for("k3"), None);
        assert_eq!(t.batches[1].element(0).as_deref(), Some("8_0"));
        t.batches[0].tasks[1].state = "COMPLETED".into();
        t.prune();
        assert_eq!(t.batches.len(), 1);
        assert_eq!(t.batches[0].name, "b");
    }
}
