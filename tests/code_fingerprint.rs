//! Code-aware caching end to end: the workspace is copied to a temporary
//! directory and built there (reusing the compiled registry dependencies
//! through hard links), the pipeline is run, then
//! - an analysis source is changed and rebuilt: only analysis tasks re-run
//!   (and what depends on them, unless their bytes are unchanged), never the
//!   simulations;
//! - a comment in the engine and the README are edited and rebuilt: nothing runs;
//! - a locked dependency that only the analysis links (rand 0.9, through
//!   argmin) is moved to another version with `cargo update --precise`: only
//!   the analyses re-run, and `repro explain` names the crate and versions
//!   (this step needs crates.io, as the first build does).

use std::path::{Path, PathBuf};
use std::process::Command;

/// Copy a tree, leaving out the top-level entries named in `skip`
/// (`report/` is skipped, `crates/report/` is not).
fn copy_tree(from: &Path, to: &Path, skip: &[&str]) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if skip.contains(&name.as_str()) {
            continue;
        }
        let (src, dst) = (e.path(), to.join(&name));
        if src.is_dir() {
            copy_tree(&src, &dst, &[]);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

fn build(ws: &Path, target: &Path) {
    let o = Command::new(env!("CARGO"))
        .args(["build", "--release", "-p", "repro", "--quiet"])
        .current_dir(ws)
        .env("CARGO_TARGET_DIR", target)
        // the copy's own crates are rebuilt after every edit: incremental
        // builds redo only what an edit touched (the dependencies, linked
        // from the test's own target directory, are never incremental)
        .env("CARGO_INCREMENTAL", "1")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "build failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Ids of the tasks that ran (not cached) in a `repro run`.
fn run(ws: &Path, target: &Path) -> Vec<String> {
    let o = Command::new(target.join("release/repro"))
        .args(["run", "--profile", "smoke"])
        .current_dir(ws)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    err.lines()
        .filter_map(|l| l.strip_prefix("done   "))
        .map(String::from)
        .collect()
}

fn edit(path: &Path, from: &str, to: &str) {
    let s = std::fs::read_to_string(path).unwrap();
    assert!(s.contains(from), "{} lacks {from:?}", path.display());
    std::fs::write(path, s.replacen(from, to, 1)).unwrap();
}

#[test]
fn code_changes_rerun_exactly_the_stages_they_implement() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap();
    // the target directory this test was built in: …/target/release/deps/<test>
    let release = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let tmp = std::env::temp_dir().join(format!("repro-fp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let ws = tmp.join("ws");
    copy_tree(
        &root,
        &ws,
        &[
            "target",
            ".git",
            ".repro",
            "results",
            "report",
            ".venv-test",
        ],
    );
    std::fs::write(
        ws.join("pipeline.yaml"),
        "experiments: [experiments/walkers.yaml]\ndefault_profile: smoke\n",
    )
    .unwrap();
    // reuse compiled dependencies: hard links (cargo writes new artifacts for
    // the copied workspace crates under new names and never rewrites these)
    let target: PathBuf = tmp.join("target");
    std::fs::create_dir_all(target.join("release")).unwrap();
    for sub in ["deps", "build", ".fingerprint"] {
        let o = Command::new("cp")
            .arg("-al")
            .arg(release.join(sub))
            .arg(target.join("release"))
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "cp -al: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    build(&ws, &target);
    let first = run(&ws, &target);
    let sims = first.iter().filter(|id| id.ends_with("/simulate")).count();
    let analyses = first.iter().filter(|id| id.ends_with("/analyse")).count();
    assert!(sims >= 2 && analyses == sims, "{first:?}");
    assert!(
        run(&ws, &target).is_empty(),
        "second run must be all cached"
    );

    // analysis code change (a real one: the optimiser's iteration cap)
    edit(
        &ws.join("crates/analysis/src/fit.rs"),
        "s.max_iters(500)",
        "s.max_iters(501)",
    );
    build(&ws, &target);
    let after = run(&ws, &target);
    assert!(
        after.iter().all(|id| !id.ends_with("/simulate")),
        "simulations must not re-run: {after:?}"
    );
    assert_eq!(
        after.iter().filter(|id| id.ends_with("/analyse")).count(),
        analyses,
        "{after:?}"
    );

    // a result-table declaration (a unit of the walkers' per-run fit table):
    // the stages that write or read it run, the simulations do not (the
    // tables are fingerprinted one by one, not with the whole store crate)
    edit(
        &ws.join("crates/contract/src/walkers.rs"),
        "FIT_RMS: \"fit_rms\", F64, \"m^2\";",
        "FIT_RMS: \"fit_rms\", F64, \"m^2 (rms)\";",
    );
    build(&ws, &target);
    let table = run(&ws, &target);
    assert!(
        table.iter().all(|id| !id.ends_with("/simulate")),
        "a table edit must not re-run simulations: {table:?}"
    );
    assert_eq!(
        table.iter().filter(|id| id.ends_with("/analyse")).count(),
        analyses,
        "{table:?}"
    );
    assert!(
        table.iter().any(|id| id.ends_with("/aggregate")),
        "{table:?}"
    );

    // a comment in the engine, a doc comment in the study and the README: nothing runs
    edit(
        &ws.join("crates/dem/src/world/mod.rs"),
        "//! The simulation state and the time step.",
        "//! The simulation state and the time step (edited comment).",
    );
    edit(
        &ws.join("crates/studies/src/walkers/simulate.rs"),
        "/// Gaussian 1D walkers",
        "/// Gaussian one-dimensional walkers",
    );
    std::fs::write(ws.join("README.md"), "edited\n").unwrap();
    build(&ws, &target);
    assert!(
        run(&ws, &target).is_empty(),
        "comment edits must not re-run anything"
    );

    // an engine code change re-runs the simulations (walkers use the engine's RNG)
    edit(
        &ws.join("crates/dem/src/rng.rs"),
        "(self.next_u64() >> 11) as f64",
        "((self.next_u64() >> 11) as f64)",
    );
    build(&ws, &target);
    let eng = run(&ws, &target);
    // (adding parentheses changes the token stream, not the numbers)
    assert_eq!(
        eng.iter().filter(|id| id.ends_with("/simulate")).count(),
        sims,
        "{eng:?}"
    );
    assert!(
        eng.iter().all(|id| !id.ends_with("/analyse")),
        "identical simulation bytes must stop there: {eng:?}"
    );

    // `cargo update` of a crate that only the analysis stages link (the
    // workspace's own requirements pin rand neither way)
    let o = Command::new(env!("CARGO"))
        .args([
            "update",
            "-p",
            "rand@0.9.5",
            "--precise",
            "0.9.4",
            "--quiet",
        ])
        .current_dir(&ws)
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "cargo update: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    build(&ws, &target);
    let task = "walkers/D=0.001,rep=0/analyse";
    let o = Command::new(target.join("release/repro"))
        .args(["explain", "--profile", "smoke", task])
        .current_dir(&ws)
        .output()
        .unwrap();
    let explained = String::from_utf8_lossy(&o.stdout);
    assert!(explained.contains("rand 0.9.5 -> 0.9.4"), "{explained}");
    let dep = run(&ws, &target);
    assert_eq!(
        dep.iter().filter(|id| id.ends_with("/analyse")).count(),
        analyses,
        "{dep:?}"
    );
    assert!(
        dep.iter()
            .all(|id| id.ends_with("/analyse") || id == "report"),
        "only the stages that link rand: {dep:?}"
    );
    let _ = std::fs::remove_dir_all(&tmp);
}
