//! The one task runner: run a stage into a temporary directory, hash its
//! outputs into the object store and write the task's record last. The local
//! executor, `verify --rerun` and the report node all go through
//! [`run_task`]; a Slurm executor runs the same function on a node.
//!
//! Temporary names carry the host and the process id
//! (`tmp/<key>.<host>.<pid>`), so two processes — on one machine or on two
//! nodes sharing the store — never write into the same directory; objects
//! are renamed into place (content-addressed, so a race writes equal bytes)
//! and the record is written with write-temp-fsync-rename.

use crate::cache::{Cache, KeyParts, hostname};
use crate::error::PipelineError;
use crate::plan::Task;
use crate::stage::{Input, StageContext, StageError};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// What [`run_task`] produced.
#[derive(Clone, Debug)]
pub struct TaskRun {
    /// Output path (relative, `/`-separated) → content hash.
    pub outputs: BTreeMap<String, String>,
    /// The record as written (or as it would be written).
    pub record: Value,
}

/// Options of one [`run_task`] call.
pub struct RunTask<'a> {
    pub threads: usize,
    pub progress: &'a (dyn Fn(f64) + Sync),
    /// The code's git commit, for the record's provenance.
    pub git_commit: Option<&'a str>,
    /// Write the outputs into the store and the record (false: `verify
    /// --rerun`, which only compares hashes).
    pub commit: bool,
    /// Where to say that a corrupt stored output is being re-made, or that
    /// a task resumes from a checkpoint.
    pub notice: Option<&'a (dyn Fn(&str) + Sync)>,
    /// Checkpoints for stages that take them: `Some(interval)` (`None`
    /// inside: only when asked to stop), or no checkpoints at all (and no
    /// resuming) when `None`.
    pub checkpoint_every: Option<Option<std::time::Duration>>,
    /// Adopt an interrupted run's directory of this key left by any host,
    /// not only by a dead process of this one: for a task that runs as a
    /// Slurm job, whose head guarantees it is the only live run of its key.
    pub adopt_any_host: bool,
}

pub(crate) fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// The temporary directory of a task run by this process: unique per key,
/// host and process.
pub fn tmp_dir(cache: &Cache, key: &str) -> PathBuf {
    cache
        .dir
        .join("tmp")
        .join(format!("{key}.{}.{}", hostname(), std::process::id()))
}

/// Move the directory a dead process of this host left for `key` with a
/// checkpoint in it to `tmp` (this process's name for it); returns the old
/// name. The store's lock keeps two live processes from running one key.
fn adopt_interrupted(cache: &Cache, key: &str, tmp: &Path, any_host: bool) -> Option<String> {
    let dir = cache.dir.join("tmp");
    let prefix = format!("{key}.");
    let own = tmp.file_name()?.to_string_lossy().into_owned();
    let dead: Vec<PathBuf> = std::fs::read_dir(&dir)
        .ok()?
        .flatten()
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.starts_with(&prefix)
                && name != own
                && (crate::maintain::stale_tmp(&name) || any_host)
        })
        .map(|e| e.path())
        .collect();
    // what dead runs of this key left without a checkpoint is of no use
    let (mut found, useless): (Vec<PathBuf>, Vec<PathBuf>) = dead
        .into_iter()
        .partition(|p| crate::checkpoint::has_checkpoint(p));
    for p in useless {
        let _ = std::fs::remove_dir_all(p);
    }
    // the newest checkpoint wins; the others are dropped
    found.sort_by_key(|p| {
        std::fs::metadata(p.join(crate::checkpoint::DIR_NAME).join("state"))
            .and_then(|m| m.modified())
            .ok()
    });
    let newest = found.pop()?;
    for p in found {
        let _ = std::fs::remove_dir_all(p);
    }
    std::fs::rename(&newest, tmp).ok()?;
    Some(
        newest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
    )
}

/// Run `task` (whose key parts and inputs are given) and, with `opts.commit`,
/// ingest its outputs and write its record.
pub fn run_task(
    cache: &Cache,
    task: &Task,
    parts: &KeyParts,
    inputs: &[Input],
    opts: &RunTask,
) -> Result<TaskRun, PipelineError> {
    let key = parts.key();
    let tmp = tmp_dir(cache, &key);
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |source| PipelineError::Io { path, source }
    };
    let _ = std::fs::remove_dir_all(&tmp);
    let adopted = match opts.checkpoint_every {
        Some(_) => adopt_interrupted(cache, &key, &tmp, opts.adopt_any_host),
        None => None,
    };
    if let (Some(from), Some(n)) = (&adopted, opts.notice) {
        n(&format!(
            "{}: resuming from the checkpoint of an interrupted run ({from})",
            task.id
        ));
    }
    std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    let ck = opts.checkpoint_every.map(|every| {
        crate::checkpoint::TaskCheckpoint::new(&tmp, &task.id, &key, every, opts.notice)
    });
    let started = now();
    let t0 = Instant::now();
    let ctx = StageContext {
        task_id: &task.id,
        params: &task.params,
        seed: task.seed,
        inputs,
        out_dir: &tmp,
        threads: opts.threads,
        progress: opts.progress,
        checkpoint: ck.as_ref(),
    };
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| task.stage.run(&ctx)));
    let wall = t0.elapsed().as_secs_f64();
    let failed = match r {
        Ok(Ok(())) => None,
        Ok(Err(e)) => Some(PipelineError::Stage(e)),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            Some(PipelineError::Stage(StageError::Failed(format!(
                "stage panicked: {msg}"
            ))))
        }
    };
    if let Some(e) = failed {
        // an interrupted stage's checkpoint is what the next run resumes from
        if !matches!(e, PipelineError::Stage(StageError::Interrupted(_))) {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        return Err(e);
    }
    // the checkpoint is not an output
    crate::checkpoint::remove_in(&tmp);
    let outputs = files_under(&tmp, &[""]).map_err(io(&tmp))?;
    if opts.commit {
        for (rel, h) in &outputs {
            let dest = cache.object_path(h);
            if !dest.exists() {
                std::fs::create_dir_all(dest.parent().unwrap()).map_err(io(&dest))?;
                std::fs::rename(tmp.join(rel), &dest).map_err(io(&dest))?;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    // where a Slurm job ran it (the element's id and the node)
    let slurm = std::env::var("SLURM_JOB_ID").ok().map(|job| {
        let element = match (
            std::env::var("SLURM_ARRAY_JOB_ID"),
            std::env::var("SLURM_ARRAY_TASK_ID"),
        ) {
            (Ok(a), Ok(i)) => format!("{a}_{i}"),
            _ => job.clone(),
        };
        json!({"job": element, "job_id": job, "node": std::env::var("SLURMD_NODENAME").ok()})
    });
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
            "threads": opts.threads,
            "host": hostname(),
            "git_commit": opts.git_commit,
            "tool_version": env!("CARGO_PKG_VERSION"),
            "slurm": slurm,
        },
    });
    if opts.commit {
        cache.commit(&key, &task.id, &record)?;
    }
    Ok(TaskRun { outputs, record })
}

/// The files under `dir` (recursively) whose names end with one of
/// `suffixes`, as path relative to `dir` (with `/`) → content hash; files
/// ending in `.tmp` (unfinished writes) are left out.
pub fn files_under(dir: &Path, suffixes: &[&str]) -> std::io::Result<BTreeMap<String, String>> {
    fn walk(
        base: &Path,
        d: &Path,
        suffixes: &[&str],
        out: &mut BTreeMap<String, String>,
    ) -> std::io::Result<()> {
        let Ok(rd) = std::fs::read_dir(d) else {
            return Ok(());
        };
        let mut entries: Vec<_> = rd.collect::<Result<_, _>>()?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let p = e.path();
            let ft = e.file_type()?;
            if ft.is_dir() {
                walk(base, &p, suffixes, out)?;
            } else if ft.is_file() {
                let name = e.file_name().to_string_lossy().to_string();
                if !name.ends_with(".tmp") && suffixes.iter().any(|s| name.ends_with(s)) {
                    let rel = p
                        .strip_prefix(base)
                        .unwrap()
                        .to_string_lossy()
                        .replace('\\', "/");
                    out.insert(rel, store::hash_file(&p)?);
                }
            }
        }
        Ok(())
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, suffixes, &mut out)?;
    Ok(out)
}

/// Copy stored outputs into `dest` (a directory tree) where the file there
/// differs, and remove files ending in one of `owned` that are no longer
/// outputs (so a figure that was dropped does not linger).
pub fn publish_tree(
    cache: &Cache,
    outputs: &BTreeMap<String, String>,
    dest: &Path,
    owned: &[&str],
) -> Result<Vec<PathBuf>, PipelineError> {
    let mut written = vec![];
    for (rel, h) in outputs {
        let d = dest.join(rel);
        if store::hash_file(&d).is_ok_and(|x| x == *h) {
            continue;
        }
        let src = cache.object_path(h);
        let bytes = std::fs::read(&src).map_err(|source| PipelineError::Io {
            path: src.display().to_string(),
            source,
        })?;
        store::write_atomic(&d, &bytes)?;
        written.push(d);
    }
    let existing = files_under(dest, owned).map_err(|source| PipelineError::Io {
        path: dest.display().to_string(),
        source,
    })?;
    for rel in existing.keys() {
        if !outputs.contains_key(rel) {
            let _ = std::fs::remove_file(dest.join(rel));
        }
    }
    Ok(written)
}
