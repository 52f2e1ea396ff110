//! `repro report` and the report step at the end of `repro run`: the report
//! crate's rendering behind the pipeline's cached step over `results/`.

use anyhow::{Context, Result};
use pipeline::finale::{StepOutcome, input_files, run_step, step_is_fresh, step_parts};
use pipeline::{Cache, Lock};
use std::path::{Path, PathBuf};

/// What the report reads: the published tables and their provenance.
const INPUTS: &[&str] = &[".parquet", ".provenance.json"];
/// Files under the report directory that the report owns (stale ones are removed).
const OWNED: &[&str] = &[".svg", ".png"];

fn parts(root: &Path) -> Result<pipeline::KeyParts> {
    let inputs = input_files(&root.join("results"), INPUTS).context("hashing results/")?;
    Ok(step_parts("report", report::CODE_FINGERPRINT, inputs))
}

/// Whether the report of `root` is up to date (for `run --dry-run`).
pub fn fresh(root: &Path, cache: &Cache) -> Result<bool> {
    Ok(step_is_fresh(cache, &parts(root)?))
}

/// Render (or restore from the cache) the report into `dest`.
pub fn step(root: &Path, dest: &Path, cache: &Cache) -> Result<StepOutcome> {
    let parts = parts(root)?;
    let results = root.join("results");
    run_step(cache, "report", &parts, dest, OWNED, |dir| {
        report::render(&results, dir)
            .map(|_| ())
            .map_err(|e| e.to_string())
    })
    .map_err(|e| anyhow::anyhow!("report: {e}"))
}

pub fn run(file: &Path, open: bool) -> Result<i32> {
    let l = match crate::pipe::load(file)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let root = &l.spec.root;
    let dest: PathBuf = l.spec.report.clone().unwrap_or_else(|| root.join("report"));
    let cache = Cache::open(root).context("opening .repro/")?;
    let _lock = match Lock::acquire(&cache) {
        Ok(l) => l,
        Err(msg) => {
            eprintln!("error: {msg}");
            return Ok(3);
        }
    };
    let outcome = step(root, &dest, &cache)?;
    let index = dest.join("index.html");
    let index = index.canonicalize().unwrap_or(index);
    if open {
        println!("{}", index.display());
    } else {
        println!(
            "report: {} ({})",
            match outcome {
                StepOutcome::Ran => "ran",
                StepOutcome::Cached => "cached",
            },
            index.display()
        );
    }
    Ok(0)
}
