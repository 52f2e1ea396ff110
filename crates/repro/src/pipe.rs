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

fn profile_of(l: &Loaded, p: Option<String>) -> Result<String> {
    let p = p.unwrap_or_else(|| l.spec.default_profile.clone());
    if !l.spec.profiles.contains(&p) {
        bail!(
            "unknown profile `{p}` (profiles: {})",
            l.spec.profiles.join(", ")
        );
    }
    Ok(p)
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
    let profile = profile_of(&l, profile)?;
    let mut holder = vec![];
    let plan = pipeline::plan(&l.spec, &l.studies, &profile, &mut holder);
    let cache = Cache::open(&l.spec.root).context("opening .repro/")?;
    f(&l, &plan, &cache)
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
            Outcome::Cached => format!("cached {id}"),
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
) -> Result<i32> {
    with_plan(file, profile, |l, plan, cache| {
        run_plan(l, plan, cache, jobs, only, keep_going, force, dry_run)
    })
}

#[allow(clippy::too_many_arguments)]
fn run_plan(
    l: &Loaded,
    plan: &pipeline::Plan,
    cache: &Cache,
    jobs: Option<usize>,
    only: Option<String>,
    keep_going: bool,
    force: bool,
    dry_run: bool,
) -> Result<i32> {
    let profile = &plan.profile;
    if dry_run {
        let st = pipeline::status(plan, cache);
        let sel = pipeline::exec::selection(plan, only.as_deref());
        let mut would = 0;
        for (s, ok) in st.iter().zip(&sel) {
            if *ok && (force || s.state != State::Fresh) {
                would += 1;
                println!(
                    "would run {} ({}: {})",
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
        if l.spec.report.is_some() && !crate::report_cmd::fresh(&l.spec.root, cache)? {
            println!("would run report (results/ or the report code changed)");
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
    let _lock = match Lock::acquire(cache) {
        Ok(l) => l,
        Err(msg) => {
            eprintln!("error: {msg}");
            return Ok(3);
        }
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
    };
    let progress = Progress::new(plan.tasks.len());
    eprintln!(
        "profile {profile}: {} tasks, {jobs} threads",
        plan.tasks.len()
    );
    let summary = LocalExecutor.execute(plan, cache, &l.spec.root, &opts, &progress);
    if let Some(o) = &progress.overall {
        o.finish_and_clear();
    }
    for (id, err, log) in &summary.failures {
        eprintln!("task {id} failed: {err}\n  log: {}", log.display());
    }
    for p in &summary.published {
        eprintln!("published {}", p.display());
    }
    // the report: a cached step over results/, also after failures (a study
    // that did not run says so in its section)
    if let Some(dest) = &l.spec.report {
        match crate::report_cmd::step(&l.spec.root, dest, cache) {
            Ok(o) => eprintln!(
                "report {} {}",
                match o {
                    pipeline::finale::StepOutcome::Ran => "ran:",
                    pipeline::finale::StepOutcome::Cached => "cached:",
                },
                dest.join("index.html").display()
            ),
            Err(e) => {
                eprintln!("error: {e:#}");
                println!(
                    "ran={} cached={} failed={}",
                    summary.ran,
                    summary.cached,
                    summary.failed + 1
                );
                return Ok(1);
            }
        }
    }
    println!(
        "ran={} cached={} failed={}",
        summary.ran, summary.cached, summary.failed
    );
    Ok(if summary.failed > 0 { 1 } else { 0 })
}

pub fn status(file: &Path, profile: Option<String>, json: bool) -> Result<i32> {
    with_plan(file, profile, |_, plan, cache| status_of(plan, cache, json))
}

fn status_of(plan: &pipeline::Plan, cache: &Cache, json: bool) -> Result<i32> {
    let st = pipeline::status(plan, cache);
    if json {
        let v: Vec<serde_json::Value> = st.iter().map(|s| serde_json::json!({"id": s.id, "stage": s.stage, "state": s.state.as_str(), "reason": s.reason})).collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for s in &st {
            println!(
                "{:8} {}{}",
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
    let Some(s) = st.iter().find(|s| s.id == task) else {
        let ids: Vec<&str> = st.iter().map(|s| s.id.as_str()).collect();
        let hint = yamlcheck::suggest(task, &ids)
            .map(|c| format!(" (did you mean {c}?)"))
            .unwrap_or_default();
        bail!("no task {task} in profile {}{hint}", plan.profile);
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
            for (k, v) in &p.params {
                println!("param  {k} = {v}");
            }
            for (k, v) in &p.inputs {
                println!("input  {k} = {v}");
            }
            if s.state != State::Fresh {
                if let Some(old) = cache
                    .last(&s.id)
                    .and_then(|r| pipeline::KeyParts::from_json(&r["parts"]))
                {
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

pub fn why(file: &Path) -> Result<i32> {
    let prov = PathBuf::from(format!("{}.provenance.json", file.display()));
    let text = std::fs::read_to_string(&prov)
        .with_context(|| format!("{} has no provenance ({})", file.display(), prov.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)?;
    println!(
        "{} was produced by task {}",
        file.display(),
        v["task"].as_str().unwrap_or("?")
    );
    println!(
        "  content hash {}",
        v["content_hash"].as_str().unwrap_or("?")
    );
    println!(
        "  code         {}",
        v["code_fingerprint"].as_str().unwrap_or("?")
    );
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
    let l = match load(file)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let cache = Cache::open(&l.spec.root)?;
    let mut bad = 0;
    let objs = cache.objects();
    for (h, p) in &objs {
        let got = store::hash_file(p)?;
        if &got != h {
            bad += 1;
            println!("CORRUPT {} (content hash {got})", p.display());
        }
    }
    println!("objects={} corrupt={bad}", objs.len());
    let mut nondet = 0;
    if rerun > 0 {
        let profile = profile_of(&l, profile)?;
        let mut holder = vec![];
        let plan = pipeline::plan(&l.spec, &l.studies, &profile, &mut holder);
        let st = pipeline::status(&plan, &cache);
        let fresh: Vec<usize> = (0..st.len())
            .filter(|&k| st[k].state == State::Fresh)
            .collect();
        // a deterministic sample: every n-th fresh task
        let step = (fresh.len() / rerun.max(1)).max(1);
        for &k in fresh.iter().step_by(step).take(rerun) {
            let t = &plan.tasks[k];
            let rec = cache.record(st[k].key.as_ref().unwrap()).unwrap();
            let tmp = cache
                .dir
                .join("tmp")
                .join(format!("verify-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&tmp);
            std::fs::create_dir_all(&tmp)?;
            let parts = st[k].parts.as_ref().unwrap();
            let cache = &cache;
            let inputs: Vec<pipeline::Input> = t
                .deps
                .iter()
                .flat_map(|&d| {
                    let dt = &plan.tasks[d];
                    parts
                        .inputs
                        .iter()
                        .filter(move |(key, _)| key.starts_with(&format!("{}:", dt.id)))
                        .map(move |(key, h)| pipeline::Input {
                            task: dt.id.clone(),
                            name: key[dt.id.len() + 1..].to_string(),
                            path: cache.object_path(h),
                            params: dt.params.clone(),
                        })
                })
                .collect();
            let ctx = pipeline::StageContext {
                task_id: &t.id,
                params: &t.params,
                seed: t.seed,
                inputs: &inputs,
                out_dir: &tmp,
                threads: 1,
                progress: &|_| {},
            };
            t.stage
                .run(&ctx)
                .map_err(|e| anyhow::anyhow!("{}: {e}", t.id))?;
            let mut same = true;
            for (name, h) in rec["outputs"].as_object().unwrap() {
                let got = store::hash_file(&tmp.join(name)).unwrap_or_default();
                if got != h.as_str().unwrap_or("") {
                    same = false;
                    println!("NONDETERMINISTIC {} output {name}", t.id);
                }
            }
            if !same {
                nondet += 1;
            }
            let _ = std::fs::remove_dir_all(&tmp);
        }
        println!("rerun={} nondeterministic={nondet}", fresh.len().min(rerun));
    }
    Ok(if bad + nondet > 0 { 1 } else { 0 })
}

pub fn gc(file: &Path, profile: Option<String>) -> Result<i32> {
    let l = match load(file)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let cache = Cache::open(&l.spec.root)?;
    let _lock = match Lock::acquire(&cache) {
        Ok(l) => l,
        Err(msg) => {
            eprintln!("error: {msg}");
            return Ok(3);
        }
    };
    // keep the objects of every task record that is current in any profile
    let mut keep = std::collections::BTreeSet::new();
    let mut live_keys = std::collections::BTreeSet::new();
    let profiles = match profile {
        Some(p) => vec![p],
        None => l.spec.profiles.clone(),
    };
    for p in &profiles {
        let mut holder = vec![];
        let plan = pipeline::plan(&l.spec, &l.studies, p, &mut holder);
        for s in pipeline::status(&plan, &cache) {
            if let (State::Fresh, Some(k)) = (&s.state, &s.key) {
                live_keys.insert(k.clone());
                if let Some(r) = cache.record(k) {
                    keep.extend(
                        r["outputs"]
                            .as_object()
                            .unwrap()
                            .values()
                            .filter_map(|h| h.as_str().map(String::from)),
                    );
                }
            }
        }
    }
    let mut removed = 0;
    for (h, p) in cache.objects() {
        if !keep.contains(&h) {
            std::fs::remove_file(&p)?;
            removed += 1;
        }
    }
    let mut records = 0;
    for e in std::fs::read_dir(cache.dir.join("tasks"))?.flatten() {
        let name = e
            .file_name()
            .to_string_lossy()
            .trim_end_matches(".json")
            .to_string();
        if !live_keys.contains(&name) {
            std::fs::remove_file(e.path())?;
            records += 1;
        }
    }
    println!(
        "removed objects={removed} records={records} kept objects={}",
        keep.len()
    );
    Ok(0)
}

/// JSON Schema of the experiment format (for editors).
pub fn schema() -> Result<i32> {
    let scalar = serde_json::json!({"type": ["number", "integer", "string", "boolean"]});
    let list = serde_json::json!({"type": "object", "additionalProperties": {"type": "array", "items": scalar, "minItems": 1}});
    let grid = serde_json::json!({
        "type": "object", "additionalProperties": false,
        "properties": {"cartesian": list, "zip": list, "replicates": {"type": "integer", "minimum": 1}, "seed": {"type": "integer", "minimum": 0}}
    });
    let studies: Vec<&str> = studies::registry()
        .iter()
        .map(|s| s.name())
        .collect::<Vec<_>>();
    let s = serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "repro experiment",
        "type": "object",
        "additionalProperties": false,
        "required": ["name", "study"],
        "properties": {
            "name": {"type": "string"},
            "study": {"enum": studies},
            "description": {"type": "string"},
            "parameters": {"type": "object", "additionalProperties": {"oneOf": [scalar, {
                "type": "object", "additionalProperties": false, "required": ["default"],
                "properties": {"default": scalar, "unit": {"type": "string"}, "min": {"type": "number"}, "max": {"type": "number"}, "description": {"type": "string"}}
            }]}},
            "grid": grid,
            "profiles": {"type": "object", "additionalProperties": {"type": "object", "properties": {"grid": grid}, "additionalProperties": scalar}},
            "stages": {"type": "array", "items": {"type": "string"}}
        }
    });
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
    let plan = pipeline::plan(&l.spec, &l.studies, &profile, &mut holder);
    let cache = Cache::open(&l.spec.root)?;
    let _lock = Lock::acquire(&cache).map_err(|e| anyhow::anyhow!(e))?;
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
