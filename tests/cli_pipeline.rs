//! `repro run` and friends through the real binary, each in a fresh
//! directory: caching, incremental grids, kill -9 and resume, concurrent runs,
//! spec errors, and Python (pyarrow) reading our Parquet.

mod support;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn repro(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_repro"));
    c.current_dir(dir);
    c
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("repro-pipe-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("experiments")).unwrap();
    d
}

fn walkers(dir: &Path, ds: &str, walkers: u64, steps: u64) {
    std::fs::write(dir.join("pipeline.yaml"), "experiments:\n  - experiments/walkers.yaml\nprofiles: [smoke, quick, paper]\ndefault_profile: quick\n").unwrap();
    std::fs::write(
        dir.join("experiments/walkers.yaml"),
        format!(
            "name: walkers\nstudy: random_walkers\nparameters:\n  walkers: {walkers}\n  D: 1.0e-3\n  dt: 0.01\n  steps: {steps}\n  frame_every: 10\ngrid:\n  cartesian:\n    D: [{ds}]\n  replicates: 2\n"
        ),
    )
    .unwrap();
}

fn last_line(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .last()
        .unwrap_or("")
        .to_string()
}

#[test]
fn second_run_is_cached_and_a_new_grid_value_runs_only_its_tasks() {
    let d = fresh_dir("grid");
    walkers(&d, "1.0e-3, 2.0e-3", 2000, 100);
    let o = repro(&d).arg("run").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(last_line(&o), "ran=9 cached=0 failed=0");
    assert!(d.join("results/walkers/summary.parquet").is_file());
    assert!(
        d.join("results/walkers/summary.parquet.provenance.json")
            .is_file()
    );
    let o = repro(&d).arg("run").output().unwrap();
    assert_eq!(last_line(&o), "ran=0 cached=9 failed=0");
    // one more value: its 2 replicates × (simulate, analyse) + the aggregate
    walkers(&d, "1.0e-3, 2.0e-3, 3.0e-3", 2000, 100);
    let o = repro(&d).args(["run", "--dry-run"]).output().unwrap();
    assert_eq!(last_line(&o), "would_run=5 fresh=8");
    let o = repro(&d).arg("run").output().unwrap();
    assert_eq!(last_line(&o), "ran=5 cached=8 failed=0");
    // --only + --force: just the matching task runs again, its input comes from the cache
    let o = repro(&d)
        .args(["run", "--only", "D=0.002,rep=1/analyse", "--force"])
        .output()
        .unwrap();
    assert_eq!(last_line(&o), "ran=1 cached=1 failed=0");
    // status as JSON: every task fresh
    let o = repro(&d)
        .args(["status", "--format", "json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 13);
    assert!(arr.iter().all(|t| t["state"] == "fresh"
        && t["id"].is_string()
        && t["stage"].is_string()
        && t["reason"].is_string()));
    // a parameter change is named in status and explain
    walkers(&d, "1.0e-3, 2.0e-3, 3.0e-3", 2000, 120);
    let o = repro(&d)
        .args(["explain", "walkers/D=0.001,rep=0/simulate"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("state  stale") && text.contains("parameter steps: 100 -> 120"),
        "{text}"
    );
    let o = repro(&d)
        .args(["why", "results/walkers/summary.parquet"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("produced by task walkers/aggregate"));
    // the fit recovers D (the synthetic study's own check)
    let o = repro(&d).args(["verify", "--rerun", "2"]).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && text.contains("corrupt=0"), "{text}");
}

#[test]
fn a_killed_run_resumes_and_leaves_no_half_written_results() {
    let d = fresh_dir("kill");
    walkers(&d, "1.0e-3, 2.0e-3, 3.0e-3", 20000, 300);
    let mut child = repro(&d)
        .args(["run", "-j", "1"])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let err = child.stderr.take().unwrap();
    let mut lines = BufReader::new(err).lines();
    // wait until the first task has completed, then kill -9 in the middle of the next
    loop {
        let l = lines
            .next()
            .expect("run ended before any task finished")
            .unwrap();
        if l.starts_with("done ") {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!d.join("results/walkers/summary.parquet").exists());
    for e in walk(&d.join("results"))
        .into_iter()
        .chain(walk(&d.join(".repro/objects")))
    {
        assert!(
            !e.to_string_lossy().ends_with(".tmp"),
            "half-written file {}",
            e.display()
        );
    }
    let o = repro(&d).arg("run").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let last = last_line(&o);
    let cached: usize = last
        .split_whitespace()
        .find_map(|w| w.strip_prefix("cached="))
        .unwrap()
        .parse()
        .unwrap();
    let ran: usize = last
        .split_whitespace()
        .find_map(|w| w.strip_prefix("ran="))
        .unwrap()
        .parse()
        .unwrap();
    assert!(cached >= 1, "completed work must be reused: {last}");
    assert_eq!(ran + cached, 13, "{last}");
    assert!(d.join("results/walkers/summary.parquet").is_file());
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut v = vec![];
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                v.extend(walk(&p));
            } else {
                v.push(p);
            }
        }
    }
    v
}

#[test]
fn a_concurrent_run_is_refused_with_the_lock_holder() {
    let d = fresh_dir("lock");
    walkers(&d, "1.0e-3, 2.0e-3, 3.0e-3", 20000, 300);
    let mut first = repro(&d)
        .args(["run", "-j", "1"])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(first.stderr.take().unwrap()).lines();
    // the lock is taken before the first task starts
    loop {
        let l = lines.next().expect("first run ended early").unwrap();
        if l.starts_with("start ") {
            break;
        }
    }
    let o = repro(&d).arg("run").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains(&format!("locked by process {}", first.id())),
        "{err}"
    );
    // drain and finish the first run: it must complete normally
    for _ in lines {}
    assert!(first.wait().unwrap().success());
    let o = repro(&d).arg("run").output().unwrap();
    assert_eq!(last_line(&o), "ran=0 cached=13 failed=0");
}

fn spec_errors(pipeline: &str, experiment: &str) -> String {
    // one directory per call: tests run in parallel
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = CALLS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let d = fresh_dir(&format!("spec{k}"));
    std::fs::write(d.join("pipeline.yaml"), pipeline).unwrap();
    std::fs::write(d.join("experiments/walkers.yaml"), experiment).unwrap();
    let o = repro(&d).arg("run").output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        !d.join(".repro").exists(),
        "nothing may run on a spec error"
    );
    String::from_utf8_lossy(&o.stderr).to_string()
}

#[test]
fn spec_errors_are_all_reported_with_file_line_and_key() {
    let pipeline = "experiments:\n  - experiments/walkers.yaml\n  - experiments/missing.yaml\ndefault_profile: quick\nreprot: report/\n";
    let experiment = "name: walkers\nstudy: random_walkers\nparameters:\n  walkers: 100.5\n  D: 1.0e-3\n  dt: 0.01\n  steps: 10\n  frame_every: 5\ngrid:\n  cartesian:\n    D: [1.0e-3, -2.0e-3]\n    walker: [10]\nprofiles:\n  smoke: {walkers: -5}\n  quik: {}\nstages: [simulate, analyze]\n";
    let err = spec_errors(pipeline, experiment);
    for needle in [
        "pipeline.yaml:3:5: `experiments[1]`: cannot read",
        "pipeline.yaml:5:1: `reprot`: unknown key; did you mean `report`?",
        "walkers.yaml:4:12: `parameters.walkers`: `walkers` is an integer parameter, got a float (100.5)",
        "walkers.yaml:11:",
        "`grid.cartesian.D[1]`: `D` = -0.002 is out of range [0, inf]",
        "`grid.cartesian.walker`: unknown parameter of study `random_walkers`; did you mean `walkers`?",
        "`profiles.smoke.walkers`: `walkers` = -5 is out of range [1, inf]",
        "`profiles.quik`: unknown profile; did you mean `quick`?",
        "`stages[1]`: unknown stage `analyze` of study `random_walkers`",
        "did you mean `analyse`?",
        "8 problem(s)",
    ] {
        assert!(err.contains(needle), "missing {needle:?} in:\n{err}");
    }
}

#[test]
fn unknown_study_and_yaml_syntax_errors() {
    let err = spec_errors(
        "experiments: [experiments/walkers.yaml]\n",
        "name: w\nstudy: random_walker\n",
    );
    assert!(
        err.contains("walkers.yaml:2:8: `study`: unknown study `random_walker`")
            && err.contains("did you mean `random_walkers`?"),
        "{err}"
    );
    let err = spec_errors(
        "experiments: [experiments/walkers.yaml\n",
        "name: w\nstudy: random_walkers\n",
    );
    assert!(
        err.contains("pipeline.yaml:") && err.contains("YAML syntax error"),
        "{err}"
    );
}

#[test]
fn schema_and_dag_commands() {
    let d = fresh_dir("schema");
    walkers(&d, "1.0e-3", 100, 10);
    let o = repro(&d).arg("schema").output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // one branch per study, from its declarations
    let branches = v["oneOf"].as_array().unwrap();
    let w = branches
        .iter()
        .find(|b| b["properties"]["study"]["const"] == "random_walkers")
        .unwrap();
    let walkers = &w["properties"]["parameters"]["properties"]["walkers"];
    assert_eq!(walkers["type"], "integer");
    assert_eq!(walkers["minimum"], 1.0);
    assert_eq!(
        w["properties"]["parameters"]["properties"]["D"]["type"],
        "number"
    );
    assert!(
        branches
            .iter()
            .any(|b| b["properties"]["study"]["const"] == "rotary_kiln")
    );
    let o = repro(&d).args(["dag", "--format", "dot"]).output().unwrap();
    let dot = String::from_utf8_lossy(&o.stdout);
    assert!(
        dot.starts_with("digraph")
            && dot.contains("walkers/D=0.001,rep=0/simulate")
            && dot.contains("->"),
        "{dot}"
    );
    let o = repro(&d)
        .args(["dag", "--format", "mermaid"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("flowchart LR"));
}

#[test]
fn python_reads_our_parquet_with_pyarrow() {
    let d = fresh_dir("pyarrow");
    walkers(&d, "1.0e-3", 500, 60);
    assert!(repro(&d).arg("run").output().unwrap().status.success());
    let sim = d.join("sim");
    let sc = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../experiments/scenarios/linear_binary_collision.yaml");
    assert!(
        repro(&d)
            .arg("sim")
            .arg(&sc)
            .arg("--out")
            .arg(&sim)
            .output()
            .unwrap()
            .status
            .success()
    );
    let script = r#"
import sys, pyarrow.parquet as pq
s = pq.read_table(sys.argv[1])
assert s.num_rows == 2, s.num_rows
assert s.schema.field("D_fit").metadata[b"unit"] == b"m^2/s"
assert s.schema.metadata[b"repro.table"] == b"walkers_summary"
f = pq.read_table(sys.argv[2])
assert f.column_names[:12] == ["time","id","x","y","z","vx","vy","vz","wx","wy","wz","radius"], f.column_names
assert f.schema.field("x").metadata[b"unit"] == b"m"
c = pq.read_table(sys.argv[3])
assert c.num_rows > 0 and "fn" in c.column_names
print("ok", s.num_rows, f.num_rows, c.num_rows)
"#;
    let o = Command::new(support::python())
        .arg("-c")
        .arg(script)
        .arg(d.join("results/walkers/summary.parquet"))
        .arg(sim.join("frames.parquet"))
        .arg(sim.join("contacts.parquet"))
        .output()
        .expect("python3");
    assert!(
        o.status.success(),
        "pyarrow check failed (the tests provision pyarrow in .venv-test/):\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn results_follow_the_profile_of_the_last_run_even_when_cached() {
    let d = fresh_dir("profiles");
    walkers(&d, "1.0e-3", 500, 50);
    let profile = |d: &Path| -> String {
        let p = std::fs::read_to_string(d.join("results/walkers/summary.parquet.provenance.json"))
            .unwrap();
        let v: serde_json::Value = serde_json::from_str(&p).unwrap();
        v["profile"].as_str().unwrap().to_string()
    };
    let o = repro(&d)
        .args(["run", "--profile", "smoke"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(profile(&d), "smoke");
    // the same tasks under another profile: all cached, but published again
    let o = repro(&d)
        .args(["run", "--profile", "quick"])
        .output()
        .unwrap();
    assert_eq!(last_line(&o), "ran=0 cached=5 failed=0");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("published ./results/walkers/summary.parquet"),
        "{err}"
    );
    assert_eq!(profile(&d), "quick");
    // and not again when nothing changed
    let o = repro(&d)
        .args(["run", "--profile", "quick"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("published"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn completions_man_page_and_version_come_from_the_cli_definitions() {
    let d = fresh_dir("completions");
    let out = |args: &[&str]| {
        let o = repro(&d).args(args).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let bash = out(&["completions", "bash"]);
    assert!(bash.contains("_repro()"), "{bash}");
    for sub in ["archive", "export", "verify", "completions"] {
        assert!(bash.contains(sub), "bash completion lacks {sub}");
    }
    assert!(out(&["completions", "zsh"]).contains("#compdef repro"));
    assert!(out(&["completions", "fish"]).contains("complete -c repro"));
    let man = out(&["man"]);
    assert!(man.contains(".TH repro 1"), "{man}");
    assert!(man.contains("archive"), "{man}");
    // the version names the commit the binary was built from and whether the
    // tree was clean (or that it was not built from a checkout)
    let v = out(&["--version"]);
    assert!(
        v.starts_with("repro 0.1.0 (")
            && (v.contains("commit ") && (v.contains(", clean)") || v.contains(", dirty tree)"))
                || v.contains("not built from a git checkout")),
        "{v}"
    );
    let o = repro(&d).args(["completions", "tcsh"]).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "an unknown shell is a usage error"
    );
}

#[test]
fn replicates_per_zipped_point() {
    let d = fresh_dir("reps");
    std::fs::write(
        d.join("pipeline.yaml"),
        "experiments: [experiments/walkers.yaml]\n",
    )
    .unwrap();
    std::fs::write(
        d.join("experiments/walkers.yaml"),
        "name: w\nstudy: random_walkers\nparameters: {walkers: 50, steps: 10, frame_every: 5}\ngrid:\n  zip:\n    D: [1.0e-3, 2.0e-3]\n  replicates: [2, 1]\n  seed: 7\nstages: [simulate]\n",
    )
    .unwrap();
    let o = repro(&d)
        .args(["status", "--format", "json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let tasks = v.as_array().or_else(|| v["tasks"].as_array()).unwrap();
    let mut ids: Vec<&str> = tasks.iter().filter_map(|t| t["id"].as_str()).collect();
    ids.sort();
    // the first point has two seeds, the second one; ids carry rep= for both
    assert_eq!(
        ids,
        [
            "w/D=0.001,rep=0/simulate",
            "w/D=0.001,rep=1/simulate",
            "w/D=0.002,rep=0/simulate"
        ]
    );
    // a list that does not match the zip, a zero and a list without zip
    for (grid, needle) in [
        (
            "  zip:\n    D: [1.0e-3, 2.0e-3]\n  replicates: [2]\n",
            "1 counts for 2 zipped points",
        ),
        (
            "  zip:\n    D: [1.0e-3, 2.0e-3]\n  replicates: [2, 0]\n",
            "`grid.replicates`: expected an integer ≥ 1",
        ),
        (
            "  cartesian:\n    D: [1.0e-3]\n  replicates: [2]\n",
            "this grid has no `zip`",
        ),
        (
            "  cartesian:\n    D: [1.0e-3]\n  replicates: 0\n",
            "expected an integer ≥ 1",
        ),
    ] {
        let err = spec_errors(
            "experiments: [experiments/walkers.yaml]\n",
            &format!("name: w\nstudy: random_walkers\ngrid:\n{grid}stages: [simulate]\n"),
        );
        assert!(err.contains(needle), "missing {needle:?} in:\n{err}");
    }
}

#[test]
fn names_and_report_paths_cannot_escape_the_workspace() {
    let outside = std::env::temp_dir().join(format!("repro-escape-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&outside);
    let exp = |name: &str| format!("name: {name}\nstudy: random_walkers\nstages: [simulate]\n");
    for (pipeline, experiment, needle) in [
        (
            format!(
                "experiments: [experiments/walkers.yaml]\nreport: {}\n",
                outside.display()
            ),
            exp("w"),
            "pipeline.yaml:2:9: `report`: ",
        ),
        (
            "experiments: [experiments/walkers.yaml]\nreport: ../report\n".to_string(),
            exp("w"),
            "must be a relative path inside the workspace (no absolute path, no `..`)",
        ),
        (
            "experiments: [experiments/walkers.yaml]\nreport: results/r\n".to_string(),
            exp("w"),
            "must not be inside `.repro/` or `results/`",
        ),
        (
            "experiments: [experiments/walkers.yaml]\nreport: .\n".to_string(),
            exp("w"),
            "not the workspace itself",
        ),
        (
            "experiments: [experiments/walkers.yaml]\n".to_string(),
            exp("../escape"),
            "walkers.yaml:1:7: `name`: `../escape` is not a plain name",
        ),
        (
            "experiments: [experiments/walkers.yaml]\n".to_string(),
            exp("./w"),
            "`./w` is not a plain name",
        ),
        (
            "experiments: [experiments/walkers.yaml]\n".to_string(),
            exp("/tmp/x"),
            "`/tmp/x` is not a plain name",
        ),
    ] {
        let err = spec_errors(&pipeline, &experiment);
        assert!(err.contains(needle), "missing {needle:?} in:\n{err}");
    }
    assert!(
        !outside.exists(),
        "nothing may be written outside the workspace"
    );
}

#[test]
fn gc_dry_run_lists_and_gc_removes_obsolete_objects_and_dead_tmp_dirs() {
    let d = fresh_dir("gc");
    walkers(&d, "1.0e-3, 2.0e-3", 50, 50);
    let o = repro(&d).arg("run").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // one grid value dropped: its tasks' objects and records are obsolete
    // (the run re-makes the aggregate, whose inputs changed)
    walkers(&d, "1.0e-3", 50, 50);
    let o = repro(&d).arg("run").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // a task directory left by a killed process of this host (pid 2^22 + 1
    // is above Linux's pid_max default) and one of another host
    let tmp = d.join(".repro/tmp");
    let host = pipeline::cache::hostname();
    let dead = tmp.join(format!("{}.{host}.4194305", "ab".repeat(32)));
    let other = tmp.join(format!("{}.elsewhere.example.1", "cd".repeat(32)));
    for t in [&dead, &other] {
        std::fs::create_dir_all(t).unwrap();
        std::fs::write(t.join("frames.parquet"), b"half").unwrap();
    }
    let count = |sub: &str| walk(&d.join(".repro").join(sub)).len();
    let (objects, records) = (count("objects"), count("tasks"));
    let o = repro(&d).args(["gc", "--dry-run"]).output().unwrap();
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{said}");
    let dead_name = dead.file_name().unwrap().to_string_lossy().to_string();
    assert!(
        said.lines()
            .any(|l| l.starts_with("would remove ")
                && l.ends_with(&format!(".repro/tmp/{dead_name}"))),
        "{said}"
    );
    assert!(!said.contains("elsewhere"), "{said}");
    assert!(
        said.lines().any(|l| l.starts_with("would remove objects=")),
        "{said}"
    );
    assert_eq!(
        (count("objects"), count("tasks")),
        (objects, records),
        "a dry run removes nothing"
    );
    assert!(dead.exists());
    let o = repro(&d).arg("gc").output().unwrap();
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{said}");
    assert!(said.contains("tmp=1"), "{said}");
    assert!(!dead.exists() && other.exists());
    assert!(
        count("objects") < objects && count("tasks") < records,
        "{said}"
    );
    // what the current grid needs is kept: the next run is all cached
    let o = repro(&d).arg("run").output().unwrap();
    assert!(last_line(&o).starts_with("ran=0 "), "{}", last_line(&o));
}

/// Flip one byte in the middle of the stored output `name` of task `id`.
fn corrupt_output(d: &Path, id: &str, name: &str) -> String {
    for p in walk(&d.join(".repro/tasks")) {
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        if r["id"] == id {
            let h = r["outputs"][name].as_str().unwrap().to_string();
            let obj = d.join(".repro/objects").join(&h[..2]).join(&h);
            let mut b = std::fs::read(&obj).unwrap();
            let mid = b.len() / 2;
            b[mid] ^= 1;
            std::fs::write(&obj, b).unwrap();
            return h;
        }
    }
    panic!("no record of {id}");
}

#[test]
fn a_corrupt_stored_object_is_never_read_or_published_and_is_made_anew() {
    let d = fresh_dir("corrupt");
    walkers(&d, "1.0e-3, 2.0e-3", 50, 50);
    let o = repro(&d).arg("run").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = std::fs::read(d.join("results/walkers/summary.parquet")).unwrap();

    // a damaged frames object under an analysis that runs (seen: D = 0.0618
    // for a true 9.7e-4, exit 0): dropped, the simulation re-made first
    let sim = "walkers/D=0.001,rep=0/simulate";
    let h = corrupt_output(&d, sim, "frames.parquet");
    let o = repro(&d)
        .args(["run", "--force", "--only", "walkers/D=0.001,rep=0/analyse"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!(
            "input {h} from {sim} is corrupt: dropped, {sim} runs again"
        )),
        "{err}"
    );
    assert!(err.contains(&format!("done   {sim}")), "{err}");
    assert!(
        last_line(&o).starts_with("ran=2 cached=0 failed=0"),
        "{}",
        last_line(&o)
    );
    let o = repro(&d).arg("verify").output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("corrupt=0"));

    // a damaged published table whose results/ copy is gone: not published,
    // its task runs again and publishes the same bytes
    let h = corrupt_output(&d, "walkers/aggregate", "summary.parquet");
    // `repro status` hashes stored outputs (once per change of the file)
    let o = repro(&d).arg("status").output().unwrap();
    let st = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        st.lines().any(|l| l.starts_with("stale")
            && l.contains("walkers/aggregate")
            && l.contains(&format!("stored output summary.parquet ({h}) is damaged"))),
        "{st}"
    );
    std::fs::remove_file(d.join("results/walkers/summary.parquet")).unwrap();
    let o = repro(&d).arg("run").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!("walkers/aggregate: stored output {h} is corrupt")),
        "{err}"
    );
    assert_eq!(
        std::fs::read(d.join("results/walkers/summary.parquet")).unwrap(),
        summary,
        "the re-made table is the same bytes"
    );
}

/// Pipeline specs that would run nothing, forge ids or plan millions of
/// tasks are input errors (issue #15; each was accepted before).
#[test]
fn specs_that_run_nothing_forge_ids_or_explode_are_refused() {
    let w = "name: w\nstudy: random_walkers\n";
    for (pipeline, experiment, needle) in [
        ("", format!("{w}stages: []\n"), "`stages`: no stages"),
        (
            "",
            format!("{w}stages: [simulate, simulate]\n"),
            "`stages[1]`: stage `simulate` is listed twice",
        ),
        (
            "profiles: [smoke, smoke]\ndefault_profile: smoke\n",
            format!("{w}stages: [simulate]\n"),
            "`profiles[1]`: profile `smoke` is listed twice",
        ),
        (
            "default_profile: smoke\n",
            format!("{w}profiles:\n  smoke:\n    grid: {{}}\nstages: [simulate]\n"),
            "`profiles.smoke.grid`: empty grid",
        ),
        (
            "",
            format!("{w}grid:\n  replicates: 1000000\nstages: [simulate]\n"),
            "1000000 grid points (each one task per stage): above the limit of 200000",
        ),
    ] {
        let err = spec_errors(
            &format!("experiments: [experiments/walkers.yaml]\n{pipeline}"),
            &experiment,
        );
        assert!(err.contains(needle), "missing {needle:?} in:\n{err}");
    }
    // unknown output formats are usage errors
    let d = fresh_dir("formats");
    walkers(&d, "1.0e-3", 50, 50);
    for args in [["status", "--format", "yaml"], ["dag", "--format", "png"]] {
        let o = repro(&d).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
    }
}

#[test]
fn why_says_when_a_published_file_was_changed_afterwards() {
    let d = fresh_dir("why");
    walkers(&d, "1.0e-3", 50, 50);
    assert!(repro(&d).arg("run").output().unwrap().status.success());
    let file = "results/walkers/summary.parquet";
    let why = |d: &Path| {
        String::from_utf8_lossy(&repro(d).args(["why", file]).output().unwrap().stdout).to_string()
    };
    assert!(!why(&d).contains("the file now holds"));
    let mut b = std::fs::read(d.join(file)).unwrap();
    b.push(0);
    std::fs::write(d.join(file), b).unwrap();
    let now = store::hash_file(&d.join(file)).unwrap();
    assert!(
        why(&d).contains(&format!("the file now holds {now}")),
        "{}",
        why(&d)
    );
}
