//! `repro run | status | explain | why | dag | schema | verify | gc`: the
//! pipeline commands, wired to the studies registry.

use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use pipeline::{Cache, Executor, LocalExecutor, Lock, Observer, Outcome, RunOptions, State};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub struct Loaded {
    pub spec: pipeline::PipelineSpec,
    pub studies: Vec<Box<dyn pipeline::Study>>,
}

/// Load and check the pipeline; prints every problem and returns exit code 2 on error.
pub fn load(file: &Path) -> Result<std::result::Result<Loaded, i32>> {
    let studies = studies::registry();
    match pipeline::load(file, &studies) {
        Ok(spec) => Ok(Ok(Loaded { spec, studies })),
        Err(e) => {
            eprintln!("{e}");
            eprintln!(
                "error: {} problem(s) in the pipeline specification",
                e.count()
            );
            Ok(Err(2))
        }
    }
}

/// The profile to plan, or exit code 2 for an unknown one.
fn profile_of(l: &Loaded, p: Option<String>) -> std::result::Result<String, i32> {
    let p = p.unwrap_or_else(|| l.spec.default_profile.clone());
    if !l.spec.profiles.contains(&p) {
        let names: Vec<&str> = l.spec.profiles.iter().map(|s| s.as_str()).collect();
        eprintln!(
            "error: unknown profile `{p}` (profiles: {}){}",
            names.join(", "),
            yamlcheck::did_you_mean(&p, &names)
        );
        return Err(2);
    }
    Ok(p)
}

/// Take the store's lock, or print who holds it and return exit code 3.
pub fn lock(cache: &Cache) -> std::result::Result<Lock, i32> {
    match Lock::acquire(cache) {
        Ok(l) => {
            if let Some(n) = &l.notice {
                eprintln!("note: {n}");
            }
            Ok(l)
        }
        Err(e) => {
            eprintln!("error: {e}");
            Err(3)
        }
    }
}

/// Load the pipeline, plan `profile` and open the store, then call `f`;
/// spec errors are printed and become exit code 2.
fn with_plan(
    file: &Path,
    profile: Option<String>,
    f: impl FnOnce(&Loaded, &pipeline::Plan, &Cache) -> Result<i32>,
) -> Result<i32> {
    let l = match load(file)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let profile = match profile_of(&l, profile) {
        Ok(p) => p,
        Err(code) => return Ok(code),
    };
    let report = crate::report_cmd::ReportStage::new(&l);
    let mut holder = vec![];
    let plan = pipeline::plan(&l.spec, &l.studies, &profile, &mut holder, Some(&report));
    let cache = Cache::open(&l.spec.root).context("opening .repro/")?;
    f(&l, &plan, &cache)
}

/// The status of task `id`; else a " (did you mean …?)" hint naming the
/// nearest id (empty when none is near).
fn find_task<'a>(
    st: &'a [pipeline::TaskStatus],
    id: &str,
) -> Result<&'a pipeline::TaskStatus, String> {
    st.iter().find(|s| s.id == id).ok_or_else(|| {
        let ids: Vec<&str> = st.iter().map(|s| s.id.as_str()).collect();
        yamlcheck::suggest(id, &ids)
            .map(|c| format!(" (did you mean {c}?)"))
            .unwrap_or_default()
    })
}

/// The stored outputs (name → object path) of a fresh task, for commands that
/// read a task's files (`export`); an unknown, stale or missing task is an
/// error that says so.
pub fn with_task_outputs(
    file: &Path,
    profile: Option<String>,
    task: &str,
    f: impl FnOnce(&BTreeMap<String, PathBuf>) -> Result<i32>,
) -> Result<i32> {
    with_plan(file, profile, |_, plan, cache| {
        let st = pipeline::status(plan, cache);
        let s = match find_task(&st, task) {
            Ok(s) => s,
            Err(hint) => {
                eprintln!(
                    "error: {task} is neither a directory nor a task of profile {}{hint}",
                    plan.profile
                );
                return Ok(2);
            }
        };
        let record = s.key.as_deref().and_then(|k| cache.record(k));
        let Some(record) = record.filter(|_| s.state == State::Fresh) else {
            bail!(
                "task {task} is {} ({}): run it first (`repro run --only '{task}'`)",
                s.state.as_str(),
                s.reason
            );
        };
        let outputs = record
            .outputs
            .iter()
            .map(|(name, h)| (name.clone(), cache.object_path(h)))
            .collect();
        f(&outputs)
    })
}

/// indicatif on a terminal (overall bar + one line per running task), plain
/// one-line logs otherwise.
struct Progress {
    multi: Option<MultiProgress>,
    overall: Option<ProgressBar>,
    bars: Mutex<BTreeMap<String, ProgressBar>>,
    plain_last: Mutex<BTreeMap<String, i64>>,
}

impl Progress {
    fn new(total: usize) -> Self {
        if std::io::stderr().is_terminal() {
            let m = MultiProgress::new();
            let o = m.add(ProgressBar::new(total as u64));
            o.set_style(
                ProgressStyle::with_template("tasks [{bar:40}] {pos}/{len} {msg}")
                    .unwrap()
                    .progress_chars("=> "),
            );
            Progress {
                multi: Some(m),
                overall: Some(o),
                bars: Mutex::default(),
                plain_last: Mutex::default(),
            }
        } else {
            Progress {
                multi: None,
                overall: None,
                bars: Mutex::default(),
                plain_last: Mutex::default(),
            }
        }
    }
}

impl Observer for Progress {
    fn notice(&self, message: &str) {
        match &self.multi {
            Some(m) => {
                let _ = m.println(format!("notice {message}"));
            }
            None => eprintln!("notice {message}"),
        }
    }
    fn started(&self, id: &str, threads: usize) {
        match &self.multi {
            Some(m) => {
                let b = m.add(ProgressBar::new(1000));
                b.set_style(
                    ProgressStyle::with_template("  {msg:50} [{bar:30}] {percent:>3}% eta {eta}")
                        .unwrap()
                        .progress_chars("=> "),
                );
                b.set_message(id.to_string());
                self.bars.lock().unwrap().insert(id.to_string(), b);
            }
            None => eprintln!("start  {id} (threads={threads})"),
        }
    }
    fn progress(&self, id: &str, f: f64) {
        match &self.multi {
            Some(_) => {
                if let Some(b) = self.bars.lock().unwrap().get(id) {
                    b.set_position((f * 1000.0) as u64);
                }
            }
            None => {
                let d = (f * 4.0).floor() as i64;
                let mut g = self.plain_last.lock().unwrap();
                let last = g.entry(id.to_string()).or_insert(0);
                if d > *last && d < 4 {
                    *last = d;
                    eprintln!("       {id} {}%", d * 25);
                }
            }
        }
    }
    fn finished(&self, id: &str, o: &Outcome) {
        if let Some(b) = self.bars.lock().unwrap().remove(id) {
            b.finish_and_clear();
        }
        if let Some(ov) = &self.overall {
            ov.inc(1);
        }
        let line = match o {
            Outcome::Ran => format!("done   {id}"),
            // up-to-date tasks are counted, not listed (the last line says
            // how many; `repro status` lists them): a no-op run of 100,000
            // tasks printed 100,000 lines
            Outcome::Cached => return,
            Outcome::Failed(e) => format!("FAILED {id}: {}", e.lines().next().unwrap_or("")),
            Outcome::Skipped(why) => format!("skip   {id} ({why})"),
        };
        match &self.multi {
            Some(m) => {
                let _ = m.println(line);
            }
            None => eprintln!("{line}"),
        }
    }
}

#[allow(clippy::too_many_arguments)]
pub fn run(
    file: &Path,
    profile: Option<String>,
    jobs: Option<usize>,
    only: Option<String>,
    keep_going: bool,
    force: bool,
    dry_run: bool,
    checkpoint_every: Option<std::time::Duration>,
    executor: &str,
) -> Result<i32> {
    if let Some(Err(e)) = jobs.map(crate::check_threads) {
        eprintln!("error: -j/--jobs {e}");
        return Ok(2);
    }
    let checkpoint_every = pipeline::checkpoint::interval(checkpoint_every);
    with_plan(file, profile, |l, plan, cache| {
        run_plan(
            l,
            plan,
            cache,
            jobs,
            only,
            (keep_going, force, dry_run),
            checkpoint_every,
            executor == "slurm",
        )
    })
}

/// `repro run-task`: line `index` of a submitted batch's task list, run
/// against the store without its lock (the submitting head holds it). Exit
/// 0 when the task's record is in the store, 1 when it failed (the error is
/// also written where the head reads it), 2 for a bad list or index.
pub fn run_task(
    file: &Path,
    profile: Option<String>,
    tasks: &Path,
    index: usize,
    threads: usize,
    force: bool,
    checkpoint_every: Option<std::time::Duration>,
) -> Result<i32> {
    if let Err(e) = crate::check_threads(threads) {
        eprintln!("error: --threads {e}");
        return Ok(2);
    }
    let list = std::fs::read_to_string(tasks)
        .with_context(|| format!("reading the task list {}", tasks.display()))?;
    let Some((id, key)) = list.lines().nth(index).and_then(|l| l.split_once('\t')) else {
        eprintln!(
            "error: {}: no task at index {index} ({} line(s))",
            tasks.display(),
            list.lines().count()
        );
        return Ok(2);
    };
    let (id, key) = (id.to_string(), key.trim().to_string());
    let checkpoint_every = pipeline::checkpoint::interval(checkpoint_every);
    with_plan(file, profile, |_, plan, cache| {
        eprintln!(
            "run-task {id} (key {key}, {threads} thread(s), host {}{})",
            pipeline::cache::hostname(),
            std::env::var("SLURMD_NODENAME")
                .map(|n| format!(", node {n}"))
                .unwrap_or_default()
        );
        let commit = pipeline::exec::git_commit(&plan_root(file));
        let last = Mutex::new(-1i64);
        let progress = |f: f64| {
            // a plain line per 10 % into the job's log
            let d = (f * 10.0).floor() as i64;
            let mut g = last.lock().unwrap();
            if d > *g {
                *g = d;
                eprintln!("progress {id} {}%", d * 10);
            }
        };
        let notice = |m: &str| eprintln!("notice {m}");
        let opts = pipeline::runner::RunTask {
            threads,
            progress: &progress,
            git_commit: commit.as_deref(),
            commit: true,
            notice: Some(&notice),
            checkpoint_every: Some(checkpoint_every),
            // the submitting head holds the store's lock and never has two
            // live jobs for one key: another host's directory of this key
            // is a job that died (a time-out, a preemption)
            adopt_any_host: true,
        };
        match pipeline::slurm::run_submitted(plan, cache, &id, &key, force, &opts) {
            Ok(pipeline::slurm::NodeRun::Ran) => {
                eprintln!("done {id}");
                Ok(0)
            }
            Ok(pipeline::slurm::NodeRun::Stored) => {
                eprintln!("done {id} (its record was already in the store)");
                Ok(0)
            }
            Err(e) => {
                let _ = std::fs::write(cache.failed_path(&key), format!("{e}\n"));
                eprintln!("FAILED {id}: {e}");
                Ok(1)
            }
        }
    })
}

/// The workspace of a pipeline file.
fn plan_root(file: &Path) -> PathBuf {
    match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

#[allow(clippy::too_many_arguments)]
fn run_plan(
    l: &Loaded,
    plan: &pipeline::Plan,
    cache: &Cache,
    jobs: Option<usize>,
    only: Option<String>,
    (keep_going, force, dry_run): (bool, bool, bool),
    checkpoint_every: Option<std::time::Duration>,
    slurm: bool,
) -> Result<i32> {
    let profile = &plan.profile;
    let sel = match pipeline::exec::selection(plan, only.as_deref()) {
        Ok(sel) => sel,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(2);
        }
    };
    if dry_run {
        let st = pipeline::status(plan, cache);
        let rate = engine_rate(plan, cache);
        let mut would = 0;
        let (mut total_steps, mut total_s) = (0.0, 0.0);
        for (k, (s, ok)) in st.iter().zip(&sel).enumerate() {
            if *ok && (force || s.state != State::Fresh) {
                would += 1;
                let cost = plan.tasks[k].stage.particle_steps(&plan.tasks[k].params);
                let est = cost.map_or(String::new(), |c| {
                    total_steps += c;
                    total_s += c / rate.0;
                    format!(" ~{c:.2e} particle-steps, ~{}", duration(c / rate.0))
                });
                println!(
                    "would run {} ({}: {}){est}",
                    s.id,
                    s.state.as_str(),
                    if s.reason.is_empty() {
                        "forced"
                    } else {
                        &s.reason
                    }
                );
            }
        }
        if total_steps > 0.0 {
            println!(
                "estimated {total_steps:.2e} particle-steps, ~{} at {:.2e} particle-steps/s ({}), run one task at a time",
                duration(total_s),
                rate.0,
                rate.1
            );
        }
        println!(
            "would_run={would} fresh={}",
            st.iter()
                .zip(&sel)
                .filter(|(s, ok)| **ok && s.state == State::Fresh)
                .count()
        );
        return Ok(0);
    }
    let _lock = match lock(cache) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let jobs = jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let opts = RunOptions {
        jobs,
        only,
        keep_going,
        force,
        checkpoint_every,
    };
    let progress = Progress::new(plan.tasks.len());
    let summary = if slurm {
        let config = l.spec.executor.slurm.clone().unwrap_or_default();
        let repro = match &config.repro {
            Some(r) => PathBuf::from(r),
            None => std::env::current_exe().context("the path of this repro binary")?,
        };
        // the jobs start in the workspace and read the pipeline from there
        let root = std::fs::canonicalize(&l.spec.root)
            .with_context(|| format!("the workspace {}", l.spec.root.display()))?;
        let pipeline = std::fs::canonicalize(&l.spec.file)
            .with_context(|| format!("the pipeline {}", l.spec.file.display()))?;
        let rate = engine_rate(plan, cache).0;
        let estimate = |t: &pipeline::Task| t.stage.particle_steps(&t.params).map(|c| c / rate);
        eprintln!(
            "profile {profile}: {} tasks, executor slurm (store {})",
            plan.tasks.len(),
            cache.dir.display()
        );
        let ex = pipeline::slurm::SlurmExecutor {
            config,
            pipeline,
            repro,
            estimate_seconds: &estimate,
            cli: Default::default(),
        };
        ex.execute(plan, cache, &root, &opts, &progress)
    } else {
        eprintln!(
            "profile {profile}: {} tasks, {jobs} threads",
            plan.tasks.len()
        );
        let live = pipeline::slurm::live_jobs(cache);
        if !live.is_empty() {
            eprintln!(
                "note: {} Slurm job(s) of an earlier `--executor slurm` run are still queued or running (see `repro status`); a task one of them runs also runs here, to the same bytes",
                live.len()
            );
        }
        LocalExecutor.execute(plan, cache, &l.spec.root, &opts, &progress)
    };
    if let Some(o) = &progress.overall {
        o.finish_and_clear();
    }
    for (id, err, log) in &summary.failures {
        eprintln!("task {id} failed: {err}\n  log: {}", log.display());
    }
    for p in &summary.published {
        eprintln!("published {}", p.display());
    }
    if let (Some(dir), Some(o)) = (&plan.finale_dir, &summary.finale) {
        let what = match o {
            Outcome::Ran => "ran:",
            Outcome::Cached => "cached:",
            Outcome::Failed(_) => "failed:",
            Outcome::Skipped(_) => "skipped:",
        };
        eprintln!("report {what} {}", dir.join("index.html").display());
    }
    println!(
        "ran={} cached={} failed={}",
        summary.ran, summary.cached, summary.failed
    );
    Ok(if summary.failed > 0 { 1 } else { 0 })
}

/// The engine speed for estimates: particle-steps per wall second of the
/// simulations this store holds for the plan with the plan's parameters
/// (their estimate over their measured wall time; a run of the same task
/// under another profile is left out, its cost is another), else the figure
/// measured in BENCHMARKS.md.
fn engine_rate(plan: &pipeline::Plan, cache: &Cache) -> (f64, String) {
    let (mut steps, mut wall) = (0.0, 0.0);
    for t in &plan.tasks {
        if let Some(c) = t.stage.particle_steps(&t.params) {
            let params = pipeline::KeyParts::of(t, Default::default()).params;
            if let Some(w) = cache
                .last(&t.id)
                .filter(|r| r.parts.params == params)
                .and_then(|r| r.provenance["wall_seconds"].as_f64())
                .filter(|w| *w > 0.0)
            {
                steps += c;
                wall += w;
            }
        }
    }
    if wall > 0.0 {
        (
            steps / wall,
            format!("measured on {wall:.0} s of this store's simulations"),
        )
    } else {
        // kiln quick profile, 2026-12-16, 2 cores (BENCHMARKS.md)
        (
            1.0e7,
            "no simulation run yet: the BENCHMARKS.md figure".into(),
        )
    }
}

fn duration(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86_400.0)
    }
}

pub fn status(file: &Path, profile: Option<String>, json: bool) -> Result<i32> {
    with_plan(file, profile, |_, plan, cache| status_of(plan, cache, json))
}

fn status_of(plan: &pipeline::Plan, cache: &Cache, json: bool) -> Result<i32> {
    let st = pipeline::status(plan, cache);
    // tasks with a job of a Slurm run that is queued or running
    let jobs = pipeline::slurm::live_jobs(cache);
    let job_of = |s: &pipeline::TaskStatus| {
        s.key
            .as_ref()
            .filter(|_| s.state != State::Fresh)
            .and_then(|k| jobs.get(k))
    };
    if json {
        let v: Vec<serde_json::Value> = st
            .iter()
            .map(|s| {
                let mut v = serde_json::json!({"id": s.id, "stage": s.stage, "state": s.state.as_str(), "reason": s.reason, "key": s.key});
                if let Some((id, state, node)) = job_of(s) {
                    v["slurm"] = serde_json::json!({"job": id, "state": state, "node": node});
                }
                v
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for s in &st {
            let slurm = job_of(s).map_or(String::new(), |(id, state, node)| {
                let on = if node.is_empty() {
                    String::new()
                } else {
                    format!(" on {node}")
                };
                format!("  [slurm job {id} {state}{on}]")
            });
            println!(
                "{:8} {}{}{slurm}",
                s.state.as_str(),
                s.id,
                if s.reason.is_empty() {
                    String::new()
                } else {
                    format!("  ({})", s.reason)
                }
            );
        }
    }
    Ok(0)
}

pub fn explain(file: &Path, profile: Option<String>, task: &str) -> Result<i32> {
    with_plan(file, profile, |_, plan, cache| {
        explain_of(plan, cache, task)
    })
}

fn explain_of(plan: &pipeline::Plan, cache: &Cache, task: &str) -> Result<i32> {
    let st = pipeline::status(plan, cache);
    let s = match find_task(&st, task) {
        Ok(s) => s,
        Err(hint) => {
            eprintln!("error: no task {task} in profile {}{hint}", plan.profile);
            return Ok(2);
        }
    };
    println!(
        "task   {}\nstage  {}\nstate  {}{}",
        s.id,
        s.stage,
        s.state.as_str(),
        if s.reason.is_empty() {
            String::new()
        } else {
            format!(" ({})", s.reason)
        }
    );
    match &s.parts {
        Some(p) => {
            println!("key    {}", s.key.as_deref().unwrap_or("?"));
            println!(
                "kind   {} (schema {})\ncode   {}\nseed   {}",
                p.kind, p.schema_version, p.code, p.seed
            );
            for (k, v) in &p.linked.map() {
                println!("links  {k} {v}");
            }
            for (k, v) in &p.params {
                println!("param  {k} = {v}");
            }
            for (k, v) in &p.inputs {
                println!("input  {k} = {v}");
            }
            if s.state != State::Fresh {
                if let Some(old) = cache.last(&s.id).map(|r| r.parts) {
                    println!("differences from the cached run:");
                    for d in p.diff(&old) {
                        println!("  {d}");
                    }
                }
            }
        }
        None => println!("key    unknown until upstream tasks have run"),
    }
    Ok(0)
}

/// `why` for a file of the report: the `report` node's record (the report's
/// files carry no sidecars; the node's record names every one).
fn why_report(file: &Path) -> Option<i32> {
    let cache = Cache::open(Path::new(".")).ok()?;
    let rec = cache.last(pipeline::plan::FINALE_ID)?;
    let shown = file.to_string_lossy().replace('\\', "/");
    let (rel, h) = rec
        .outputs
        .iter()
        .filter(|(rel, _)| shown == **rel || shown.ends_with(&format!("/{rel}")))
        .max_by_key(|(rel, _)| rel.len())?;
    println!(
        "{} was produced by task {} (as {rel})",
        file.display(),
        rec.id
    );
    println!("  content hash {h}");
    let now = store::hash_file(file).ok();
    if now.as_deref() != Some(h.as_str()) {
        println!(
            "  (the file now holds {}: it was changed after the run)",
            now.unwrap_or_else(|| "nothing".into())
        );
    }
    println!("  code         {}", rec.parts.code);
    for (k, h) in &rec.parts.inputs {
        println!("  input        {k} ({})", &h[..12.min(h.len())]);
    }
    println!("  provenance   {}", rec.provenance);
    Some(0)
}

pub fn why(file: &Path) -> Result<i32> {
    let prov = PathBuf::from(format!("{}.provenance.json", file.display()));
    if !prov.is_file() {
        if let Some(code) = why_report(file) {
            return Ok(code);
        }
    }
    let text = std::fs::read_to_string(&prov)
        .with_context(|| format!("{} has no provenance ({})", file.display(), prov.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)?;
    println!(
        "{} was produced by task {}",
        file.display(),
        v["task"].as_str().unwrap_or("?")
    );
    let recorded = v["content_hash"].as_str().unwrap_or("?");
    println!("  content hash {recorded}");
    // the file as it is now, not only as it was published
    match store::hash_file(file) {
        Ok(now) if now == recorded => {}
        Ok(now) => println!(
            "  (the file now holds {now}: it was changed after it was published; this lineage is of the published bytes)"
        ),
        Err(e) => println!("  (the file cannot be read now: {e})"),
    }
    println!(
        "  code         {}",
        v["code_fingerprint"].as_str().unwrap_or("?")
    );
    if let Some(l) = v["linked"].as_object() {
        let rustc = l.get("rustc").and_then(|x| x.as_str()).unwrap_or("?");
        println!("  compiler     rustc {rustc}");
        println!(
            "  links        {}",
            l.iter()
                .filter(|(k, _)| *k != "rustc")
                .map(|(k, x)| format!("{k} {}", x.as_str().unwrap_or("")))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(p) = v["parameters"].as_object() {
        for (k, x) in p {
            println!("  param        {k} = {}", x.as_str().unwrap_or(""));
        }
    }
    if let Some(i) = v["inputs"].as_object() {
        for (k, h) in i {
            println!(
                "  input        {k} ({})",
                &h.as_str().unwrap_or("")[..12.min(h.as_str().unwrap_or("").len())]
            );
        }
    }
    println!("  provenance   {}", v["provenance"]);
    Ok(0)
}

pub fn dag(file: &Path, profile: Option<String>, format: &str) -> Result<i32> {
    with_plan(file, profile, |_, plan, _| {
        match format {
            "dot" => print!("{}", plan.dot()),
            "mermaid" => print!("{}", plan.mermaid()),
            other => bail!("unknown format {other} (dot, mermaid)"),
        }
        Ok(0)
    })
}

pub fn verify(file: &Path, profile: Option<String>, rerun: usize) -> Result<i32> {
    with_plan(file, profile, |_, plan, cache| {
        let (n, bad) = pipeline::maintain::corrupt_objects(cache)?;
        for c in &bad {
            println!(
                "CORRUPT {} (content hash {})",
                c.path.display(),
                c.content_hash
            );
        }
        println!("objects={n} corrupt={}", bad.len());
        let mut nondet = 0;
        if rerun > 0 {
            let (ran, differ) = pipeline::maintain::rerun_sample(plan, cache, rerun)?;
            for (id, names) in &differ {
                for name in names {
                    println!("NONDETERMINISTIC {id} output {name}");
                }
            }
            nondet = differ.len();
            println!("rerun={ran} nondeterministic={nondet}");
        }
        Ok(if bad.len() + nondet > 0 { 1 } else { 0 })
    })
}

/// `repro archive`: the finished run of a profile as one zip (RO-Crate).
pub fn archive(file: &Path, profile: Option<String>, out: Option<PathBuf>) -> Result<i32> {
    with_plan(file, profile, |l, plan, cache| {
        let out = out.unwrap_or_else(|| {
            l.spec
                .root
                .join(format!("repro-archive-{}.zip", plan.profile))
        });
        match pipeline::archive::write_archive(&l.spec, plan, cache, &out) {
            Ok(s) => {
                println!(
                    "wrote {} ({} files, {} bytes before compression; check it with `repro verify --archive {}`)",
                    out.display(),
                    s.files,
                    s.bytes,
                    out.display()
                );
                Ok(0)
            }
            Err(e @ pipeline::archive::ArchiveError::Unfinished(..)) => {
                eprintln!("error: {e}");
                Ok(1)
            }
            Err(e) => Err(e.into()),
        }
    })
}

/// `repro verify --archive FILE`: 0 intact, 1 when any entry differs from its
/// hash (each named), 2 when FILE is not an archive of ours.
pub fn verify_archive(file: &Path) -> Result<i32> {
    match pipeline::archive::verify_archive(file) {
        Ok((n, problems)) => {
            for p in &problems {
                println!("BAD {p}");
            }
            println!("entries={n} bad={}", problems.len());
            Ok(if problems.is_empty() { 0 } else { 1 })
        }
        Err(e) => {
            eprintln!("error: {e}");
            Ok(2)
        }
    }
}

pub fn gc(file: &Path, profile: Option<String>, dry_run: bool) -> Result<i32> {
    let l = match load(file)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    // check every input before touching anything
    let profiles = match profile {
        Some(p) => match profile_of(&l, Some(p)) {
            Ok(p) => vec![p],
            Err(code) => return Ok(code),
        },
        None => l.spec.profiles.clone(),
    };
    let cache = Cache::open(&l.spec.root)?;
    let _lock = match lock(&cache) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let report = crate::report_cmd::ReportStage::new(&l);
    let mut holders: Vec<Vec<_>> = profiles.iter().map(|_| vec![]).collect();
    let plans: Vec<pipeline::Plan> = profiles
        .iter()
        .zip(holders.iter_mut())
        .map(|(p, h)| pipeline::plan(&l.spec, &l.studies, p, h, Some(&report)))
        .collect();
    let r = pipeline::maintain::gc(&cache, &plans, dry_run)?;
    let verb = if dry_run { "would remove" } else { "removed" };
    if dry_run {
        for p in &r.paths {
            println!("would remove {}", p.display());
        }
    }
    println!(
        "{verb} objects={} records={} tmp={} kept objects={}",
        r.removed_objects, r.removed_records, r.removed_tmp, r.kept_objects
    );
    Ok(0)
}

/// JSON Schema of the experiment format (for editors), from the studies'
/// declarations.
pub fn schema() -> Result<i32> {
    let s = pipeline::schema::experiment_schema(&studies::registry());
    println!("{}", serde_json::to_string_pretty(&s)?);
    Ok(0)
}

/// A whole `repro run` without output (benchmarks): returns the tasks run.
pub fn run_quiet(file: &Path) -> Result<usize> {
    let l = match load(file)? {
        Ok(l) => l,
        Err(code) => bail!("spec error ({code})"),
    };
    let profile = l.spec.default_profile.clone();
    let mut holder = vec![];
    let plan = pipeline::plan(&l.spec, &l.studies, &profile, &mut holder, None);
    let cache = Cache::open(&l.spec.root)?;
    let _lock = Lock::acquire(&cache)?;
    let jobs = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let s = LocalExecutor.execute(
        &plan,
        &cache,
        &l.spec.root,
        &RunOptions {
            jobs,
            ..Default::default()
        },
        &pipeline::NoObserver,
    );
    anyhow::ensure!(s.failed == 0, "{} tasks failed", s.failed);
    Ok(s.ran)
}
