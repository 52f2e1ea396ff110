//! Store maintenance: `verify` (re-hash every object; re-run a sample of
//! cached tasks to catch nondeterminism) and `gc` (drop what no current task
//! of any profile needs).

use crate::cache::Cache;
use crate::error::PipelineError;
use crate::exec::{State, finale_inputs, status};
use crate::plan::Plan;
use crate::runner::{RunTask, run_task};
use crate::stage::{Input, Scope};
use std::collections::BTreeSet;
use std::path::PathBuf;

/// An object whose bytes do not match its name.
#[derive(Debug)]
pub struct Corrupt {
    pub path: PathBuf,
    pub content_hash: String,
}

/// Re-hash every object of the store.
pub fn corrupt_objects(cache: &Cache) -> Result<(usize, Vec<Corrupt>), PipelineError> {
    let objs = cache.objects();
    let mut bad = vec![];
    for (h, p) in &objs {
        let got = store::hash_file(p).map_err(|source| PipelineError::Io {
            path: p.display().to_string(),
            source,
        })?;
        if &got != h {
            bad.push(Corrupt {
                path: p.clone(),
                content_hash: got,
            });
        }
    }
    Ok((objs.len(), bad))
}

/// Re-run up to `n` fresh tasks of `plan` (every k-th, a deterministic
/// sample) without touching the store; returns how many ran and, per task
/// whose outputs differ from the stored ones, the differing output names.
pub fn rerun_sample(
    plan: &Plan,
    cache: &Cache,
    n: usize,
) -> Result<(usize, Vec<(String, Vec<String>)>), PipelineError> {
    let st = status(plan, cache);
    let fresh: Vec<usize> = (0..st.len())
        .filter(|&k| st[k].state == State::Fresh && plan.tasks[k].stage.scope() != Scope::Finale)
        .collect();
    let step = (fresh.len() / n.max(1)).max(1);
    let mut ran = 0;
    let mut differ = vec![];
    for &k in fresh.iter().step_by(step).take(n) {
        let t = &plan.tasks[k];
        let (Some(key), Some(parts)) = (&st[k].key, &st[k].parts) else {
            continue;
        };
        let Some(rec) = cache.record(key) else {
            continue;
        };
        let inputs: Vec<Input> = if t.stage.scope() == Scope::Finale {
            finale_inputs(t, plan, cache.dir.parent().unwrap_or(cache.dir.as_path())).1
        } else {
            t.deps
                .iter()
                .flat_map(|&d| {
                    let dt = &plan.tasks[d];
                    let prefix = format!("{}:", dt.id);
                    parts
                        .inputs
                        .iter()
                        .filter(move |(key, _)| key.starts_with(&prefix))
                        .map(move |(key, h)| Input {
                            task: dt.id.clone(),
                            name: key[dt.id.len() + 1..].to_string(),
                            path: cache.object_path(h),
                            params: dt.params.clone(),
                        })
                })
                .collect()
        };
        let run = run_task(
            cache,
            t,
            parts,
            &inputs,
            &RunTask {
                threads: 1,
                progress: &|_| {},
                git_commit: None,
                commit: false,
                notice: None,
                checkpoint_every: None,
                adopt_any_host: false,
            },
        )?;
        ran += 1;
        let names: Vec<String> = rec
            .outputs
            .iter()
            .filter(|(name, h)| run.outputs.get(*name) != Some(h))
            .map(|(name, _)| name.clone())
            .collect();
        if !names.is_empty() {
            differ.push((t.id.clone(), names));
        }
    }
    Ok((ran, differ))
}

/// What [`gc`] removed.
#[derive(Debug, Default)]
pub struct GcReport {
    pub removed_objects: usize,
    pub removed_records: usize,
    pub kept_objects: usize,
    /// Temporary task directories of processes of this host that are no
    /// longer running (a killed run leaves its task's directory behind),
    /// except those holding the checkpoint of a task that is still to run.
    pub removed_tmp: usize,
    /// What was (or, in a dry run, would be) removed, in order.
    pub paths: Vec<std::path::PathBuf>,
}

/// Whether `.repro/tmp/<key>.<host>.<pid>` belongs to a process of this host
/// that is no longer running (keys are hex, so the host is what lies between
/// the first and the last dot). Directories of other hosts are left alone:
/// from here, nothing says whether their process still runs.
pub(crate) fn stale_tmp(name: &str) -> bool {
    let (Some(first), Some(last)) = (name.find('.'), name.rfind('.')) else {
        return false;
    };
    if first >= last {
        return false;
    }
    let (host, pid) = (&name[first + 1..last], &name[last + 1..]);
    let Ok(pid) = pid.parse::<u32>() else {
        return false;
    };
    host == crate::cache::hostname() && !crate::cache::process_alive(pid)
}

/// Remove every object and record that no fresh task of `plans` (one per
/// profile) uses, and the temporary directories of dead processes; with
/// `dry_run`, only list them. The caller holds the lock and has checked its
/// inputs.
pub fn gc(cache: &Cache, plans: &[Plan], dry_run: bool) -> Result<GcReport, PipelineError> {
    let mut keep = BTreeSet::new();
    let mut live_keys = BTreeSet::new();
    // keys of tasks that would run: their interrupted runs' checkpoints are kept
    let mut pending = BTreeSet::new();
    let mut unknown_keys = false;
    for plan in plans {
        for s in status(plan, cache) {
            match (&s.state, &s.key) {
                (State::Fresh, Some(k)) => {
                    if let Some(r) = cache.record(k) {
                        live_keys.insert(k.clone());
                        keep.extend(r.outputs.into_values());
                    }
                }
                (_, Some(k)) => {
                    pending.insert(k.clone());
                }
                (_, None) => unknown_keys = true,
            }
        }
    }
    let io = |p: &std::path::Path| {
        let path = p.display().to_string();
        move |source| PipelineError::Io { path, source }
    };
    let mut rep = GcReport {
        kept_objects: keep.len(),
        ..Default::default()
    };
    for (h, p) in cache.objects() {
        if !keep.contains(&h) {
            if !dry_run {
                std::fs::remove_file(&p).map_err(io(&p))?;
                let _ = std::fs::remove_file(cache.dir.join("verified").join(&h));
            }
            rep.removed_objects += 1;
            rep.paths.push(p);
        }
    }
    let tasks = cache.dir.join("tasks");
    for e in std::fs::read_dir(&tasks).map_err(io(&tasks))?.flatten() {
        let name = e
            .file_name()
            .to_string_lossy()
            .trim_end_matches(".json")
            .to_string();
        if !live_keys.contains(&name) {
            if !dry_run {
                std::fs::remove_file(e.path()).map_err(io(&e.path()))?;
            }
            rep.removed_records += 1;
            rep.paths.push(e.path());
        }
    }
    let tmp = cache.dir.join("tmp");
    if let Ok(rd) = std::fs::read_dir(&tmp) {
        let mut stale: Vec<std::path::PathBuf> = rd
            .flatten()
            .filter(|e| stale_tmp(&e.file_name().to_string_lossy()))
            .map(|e| e.path())
            .filter(|p| {
                // a checkpoint of a task that is still to run is work to keep
                // (also when some task's key cannot be known before its
                // upstream runs: it may be that task's)
                let name = p.file_name().unwrap_or_default().to_string_lossy();
                let key = name.split('.').next().unwrap_or_default();
                !(crate::checkpoint::has_checkpoint(p) && (unknown_keys || pending.contains(key)))
            })
            .collect();
        stale.sort();
        for p in stale {
            if !dry_run {
                std::fs::remove_dir_all(&p).map_err(io(&p))?;
            }
            rep.removed_tmp += 1;
            rep.paths.push(p);
        }
    }
    Ok(rep)
}
