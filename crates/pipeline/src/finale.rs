//! A cached step over published files: the report. It runs after the tasks,
//! reads `results/` (not the objects of particular tasks, because it reports
//! whatever each experiment last published) and writes a directory tree.
//!
//! key = H(kind, code fingerprint, path → content hash of every input file);
//! its outputs go to the object store like a task's, its record is written
//! last, and a cached step restores its files into the destination when they
//! are missing or changed. So `rm -r report/` followed by `repro run` costs a
//! copy, and an unchanged `results/` never re-renders.

use crate::cache::{Cache, KeyParts};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, PartialEq, Eq)]
pub enum StepOutcome {
    Ran,
    Cached,
}

/// The files under `dir` (recursively) whose names end with one of `suffixes`,
/// as path relative to `dir` (with `/`) → content hash.
pub fn input_files(dir: &Path, suffixes: &[&str]) -> std::io::Result<BTreeMap<String, String>> {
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
            if p.is_dir() {
                walk(base, &p, suffixes, out)?;
            } else {
                let name = e.file_name().to_string_lossy().to_string();
                if suffixes.iter().any(|s| name.ends_with(s)) {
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

/// The key parts of the step (shown by `explain`-like messages).
pub fn step_parts(kind: &str, code: &str, inputs: BTreeMap<String, String>) -> KeyParts {
    KeyParts {
        kind: kind.to_string(),
        schema_version: 1,
        code: code.to_string(),
        params: BTreeMap::new(),
        seed: 0,
        inputs,
    }
}

/// Whether the step with these parts has a complete record.
pub fn step_is_fresh(cache: &Cache, parts: &KeyParts) -> bool {
    cache.record(&parts.key()).is_some()
}

/// Run (or restore) the step: `run(dir)` writes the outputs into an empty
/// directory; they are stored, recorded, and copied into `dest`. Files of
/// `dest` that an earlier version wrote but this one does not are removed
/// when they have one of `owned_suffixes` (nothing else is touched).
pub fn run_step(
    cache: &Cache,
    id: &str,
    parts: &KeyParts,
    dest: &Path,
    owned_suffixes: &[&str],
    run: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<StepOutcome, String> {
    let key = parts.key();
    let (outcome, outputs) = match cache.record(&key) {
        Some(rec) => (StepOutcome::Cached, outputs(&rec)),
        None => {
            let tmp = cache
                .dir
                .join("tmp")
                .join(format!("{key}.{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&tmp);
            std::fs::create_dir_all(&tmp).map_err(|e| e.to_string())?;
            let started = std::time::Instant::now();
            let r = run(&tmp);
            if let Err(e) = r {
                let _ = std::fs::remove_dir_all(&tmp);
                return Err(e);
            }
            let outputs = ingest_tree(cache, &tmp).map_err(|e| e.to_string())?;
            let _ = std::fs::remove_dir_all(&tmp);
            let record = json!({
                "id": id,
                "stage": id,
                "key": key,
                "parts": parts.to_json(),
                "outputs": outputs,
                "provenance": {"wall_seconds": started.elapsed().as_secs_f64()},
            });
            cache.commit(&key, id, &record).map_err(|e| e.to_string())?;
            (StepOutcome::Ran, outputs)
        }
    };
    // publish: copy what differs, drop what this version no longer writes
    for (rel, h) in &outputs {
        let d = dest.join(rel);
        if store::hash_file(&d).is_ok_and(|x| x == *h) {
            continue;
        }
        let bytes = std::fs::read(cache.object_path(h)).map_err(|e| e.to_string())?;
        store::write_atomic(&d, &bytes).map_err(|e| e.to_string())?;
    }
    let existing = input_files(dest, owned_suffixes).map_err(|e| e.to_string())?;
    for rel in existing.keys() {
        if !outputs.contains_key(rel) {
            let _ = std::fs::remove_file(dest.join(rel));
        }
    }
    Ok(outcome)
}

fn outputs(rec: &serde_json::Value) -> BTreeMap<String, String> {
    rec["outputs"]
        .as_object()
        .map(|o| {
            o.iter()
                .filter_map(|(k, v)| Some((k.clone(), v.as_str()?.to_string())))
                .collect()
        })
        .unwrap_or_default()
}

/// Move every file under `dir` into the object store; relative path → hash.
fn ingest_tree(cache: &Cache, dir: &Path) -> std::io::Result<BTreeMap<String, String>> {
    let files = input_files(dir, &[""])?;
    for (rel, h) in &files {
        let dest: PathBuf = cache.object_path(h);
        if !dest.exists() {
            std::fs::create_dir_all(dest.parent().unwrap())?;
            std::fs::rename(dir.join(rel), &dest)?;
        }
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("repro-finale-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_step_runs_once_restores_its_files_and_reruns_when_inputs_change() {
        let root = tmpdir("step");
        let cache = Cache::open(&root).unwrap();
        let results = root.join("results");
        std::fs::create_dir_all(results.join("a")).unwrap();
        std::fs::write(results.join("a/t.parquet"), b"one").unwrap();
        let dest = root.join("report");
        std::fs::create_dir_all(dest.join("figures")).unwrap();
        std::fs::write(dest.join("figures/stale.svg"), b"old").unwrap();
        std::fs::write(dest.join("figures/notes.txt"), b"mine").unwrap();
        let render = |dir: &Path, text: &str| -> Result<(), String> {
            std::fs::create_dir_all(dir.join("figures")).unwrap();
            std::fs::write(dir.join("index.html"), text).unwrap();
            std::fs::write(dir.join("figures/f.svg"), b"<svg/>").unwrap();
            Ok(())
        };
        let parts =
            |r: &Path| step_parts("report", "code1", input_files(r, &[".parquet"]).unwrap());
        let p1 = parts(&results);
        assert!(!step_is_fresh(&cache, &p1));
        let o = run_step(&cache, "report", &p1, &dest, &[".svg"], |d| render(d, "v1")).unwrap();
        assert_eq!(o, StepOutcome::Ran);
        assert_eq!(
            std::fs::read_to_string(dest.join("index.html")).unwrap(),
            "v1"
        );
        assert!(dest.join("figures/f.svg").is_file());
        assert!(
            !dest.join("figures/stale.svg").exists(),
            "a file it owns and no longer writes"
        );
        assert!(dest.join("figures/notes.txt").exists(), "not its file");
        // same inputs: cached, and a deleted output comes back without running
        std::fs::remove_file(dest.join("index.html")).unwrap();
        let o = run_step(&cache, "report", &parts(&results), &dest, &[".svg"], |_| {
            panic!("must not run")
        })
        .unwrap();
        assert_eq!(o, StepOutcome::Cached);
        assert_eq!(
            std::fs::read_to_string(dest.join("index.html")).unwrap(),
            "v1"
        );
        // an input changes: it runs again
        std::fs::write(results.join("a/t.parquet"), b"two").unwrap();
        let o = run_step(&cache, "report", &parts(&results), &dest, &[".svg"], |d| {
            render(d, "v2")
        })
        .unwrap();
        assert_eq!(o, StepOutcome::Ran);
        assert_eq!(
            std::fs::read_to_string(dest.join("index.html")).unwrap(),
            "v2"
        );
        // so does a code change
        let p = step_parts(
            "report",
            "code2",
            input_files(&results, &[".parquet"]).unwrap(),
        );
        assert!(!step_is_fresh(&cache, &p));
        let _ = std::fs::remove_dir_all(&root);
    }
}
