//! The Slurm executor against a real Slurm (issue #14): `.ci/slurm.sh start`
//! runs slurmctld and two slurmd (nodes n1, n2) on this host, and CI sets
//! `REPRO_SLURM_TESTS=required`, so there these tests must run. Without a
//! cluster (and without that variable) each test says what it needs and
//! passes without checking anything.
//!
//! - the smoke profile of the main pipeline through Slurm has the local
//!   run's keys and bytes, with tasks on both nodes, after a start on this
//!   machine (`--only walkers`) and before a local finish that runs nothing;
//! - kill -9 of the head mid-run, `repro status` shows the jobs, a restart
//!   adopts them: no task is submitted twice;
//! - a job cancelled with scancel and one past its time limit are reported
//!   with their states and their dependants are not run; a job that fails
//!   with exit code 3 is reported with it and its log;
//! - a job array respects its throttle; Ctrl-C on the head cancels its jobs;
//! - a simulation cancelled mid-run writes its checkpoint (Slurm's SIGTERM),
//!   and the task's next job resumes it to the bytes of an uninterrupted run.

mod support;

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The tests share the cluster's two nodes: one at a time.
static CLUSTER: Mutex<()> = Mutex::new(());

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// Whether a cluster with nodes answers; panics when one is required.
fn cluster() -> bool {
    let up = Command::new("sinfo")
        .args(["-h", "-N", "-o", "%N %t"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).lines().count() >= 2)
        .unwrap_or(false);
    if !up {
        let how = "start one with `sudo .ci/slurm.sh start` (two nodes on this host)";
        if std::env::var("REPRO_SLURM_TESTS").as_deref() == Ok("required") {
            panic!(
                "REPRO_SLURM_TESTS=required but no Slurm cluster with two nodes answers `sinfo`: {how}"
            );
        }
        eprintln!("SKIPPED: this test needs a running Slurm cluster with two nodes; {how}");
    }
    up
}

/// A workspace holding `experiments` of this repository and a pipeline
/// with the given extra top-level text (the executor block).
fn workspace(name: &str, experiments: &[&str], extra: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("repro-slurm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("experiments")).unwrap();
    let mut list = String::new();
    for e in experiments {
        let file = format!("experiments/{e}.yaml");
        std::fs::copy(repo().join(&file), d.join(&file)).unwrap();
        list.push_str(&format!("  - {file}\n"));
    }
    std::fs::write(
        d.join("pipeline.yaml"),
        format!("experiments:\n{list}default_profile: smoke\n{extra}"),
    )
    .unwrap();
    d
}

fn repro(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_repro"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn spawn(dir: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_repro"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn wait_for(what: &str, secs: u64, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(
            t0.elapsed() < Duration::from_secs(secs),
            "waited {secs} s for {what}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn jobs(dir: &Path) -> Value {
    std::fs::read_to_string(dir.join(".repro/slurm/jobs.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

/// Array job ids the head has written down.
fn job_ids(dir: &Path) -> Vec<String> {
    jobs(dir)["batches"]
        .as_array()
        .map(|b| {
            b.iter()
                .filter_map(|b| b["job"].as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// Slurm's states of every element of `job` (`id|state|reason`).
fn squeue(job: &str) -> Vec<(String, String, String)> {
    let o = Command::new("squeue")
        .args(["-h", "-r", "-t", "all", "-j", job, "-o", "%i|%T|%r"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split('|').collect();
            (f.len() == 3).then(|| (f[0].to_string(), f[1].to_string(), f[2].to_string()))
        })
        .collect()
}

fn running(job: &str) -> usize {
    squeue(job)
        .iter()
        .filter(|(_, s, _)| s == "RUNNING")
        .count()
}

/// id → key of every task, and key → output hashes of every record.
fn keys_and_outputs(dir: &Path) -> (BTreeMap<String, String>, BTreeMap<String, Value>) {
    let o = repro(dir, &["status", "--format", "json"]);
    assert!(o.status.success(), "{}", text(&o));
    let st: Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut keys = BTreeMap::new();
    let mut outputs = BTreeMap::new();
    for t in st.as_array().unwrap() {
        assert_eq!(t["state"], "fresh", "{t}");
        let key = t["key"].as_str().unwrap().to_string();
        let rec: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!(".repro/tasks/{key}.json"))).unwrap(),
        )
        .unwrap();
        outputs.insert(key.clone(), rec["outputs"].clone());
        keys.insert(t["id"].as_str().unwrap().to_string(), key);
    }
    (keys, outputs)
}

/// The Slurm node of every record that a job wrote.
fn nodes(dir: &Path) -> Vec<String> {
    let mut out = vec![];
    for e in std::fs::read_dir(dir.join(".repro/tasks"))
        .unwrap()
        .flatten()
    {
        let rec: Value = serde_json::from_str(&std::fs::read_to_string(e.path()).unwrap()).unwrap();
        if let Some(n) = rec["provenance"]["slurm"]["node"].as_str() {
            out.push(n.to_string());
        }
    }
    out.sort();
    out.dedup();
    out
}

fn last_line(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .last()
        .unwrap_or("")
        .to_string()
}

const MAIN_EXPERIMENTS: [&str; 4] = ["walkers", "kiln", "kiln_calibration", "kruyt"];

#[test]
fn smoke_profile_through_slurm_has_the_local_keys_and_bytes() {
    let _g = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster() {
        return;
    }
    let block = "report: report/\nexecutor:\n  slurm:\n    poll_seconds: [0.5, 2]\n    stages:\n      simulate: {cpus: 1}\n";
    let local = workspace("local", &MAIN_EXPERIMENTS, block);
    let o = repro(&local, &["run", "pipeline.yaml"]);
    assert!(o.status.success(), "{}", text(&o));
    let (local_keys, local_outputs) = keys_and_outputs(&local);

    let d = workspace("mixed", &MAIN_EXPERIMENTS, block);
    // started on this machine ...
    let o = repro(&d, &["run", "pipeline.yaml", "--only", "walkers"]);
    assert!(o.status.success(), "{}", text(&o));
    // ... continued on Slurm ...
    let o = repro(&d, &["run", "pipeline.yaml", "--executor", "slurm"]);
    assert!(o.status.success(), "{}", text(&o));
    let log = text(&o);
    assert!(log.contains("slurm: submitted job"), "{log}");
    assert!(last_line(&o).ends_with(" failed=0"), "{log}");
    // the walkers came from the local start: nothing of theirs was submitted
    let submitted = std::fs::read_to_string(d.join(".repro/slurm/submissions.log")).unwrap();
    assert!(!submitted.contains("walkers/"), "{submitted}");
    assert!(
        submitted.contains("kiln/") && submitted.contains("kruyt/"),
        "{submitted}"
    );
    // ... finished locally: nothing left to run
    let o = repro(&d, &["run", "pipeline.yaml"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(last_line(&o).starts_with("ran=0 "), "{}", text(&o));

    let (mut keys, outputs) = keys_and_outputs(&d);
    // the report's inputs are the published files with their provenance
    // (hosts, wall times, Slurm job ids), so its key is another by design;
    // every task that computes something has the local key and bytes
    let (mut local_keys, mut local_outputs) = (local_keys, local_outputs);
    let (report, local_report) = (
        keys.remove("report").unwrap(),
        local_keys.remove("report").unwrap(),
    );
    let mut outputs = outputs;
    outputs.remove(&report);
    local_outputs.remove(&local_report);
    assert_eq!(keys, local_keys, "the same tasks with the same cache keys");
    assert_eq!(outputs, local_outputs, "the same output bytes");
    for exp in MAIN_EXPERIMENTS {
        for e in std::fs::read_dir(local.join("results").join(exp))
            .unwrap()
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with(".parquet") {
                let a = std::fs::read(e.path()).unwrap();
                let b = std::fs::read(d.join("results").join(exp).join(&name)).unwrap();
                assert!(a == b, "results/{exp}/{name} differs");
            }
        }
    }
    assert!(d.join("report/index.html").is_file());
    assert_eq!(nodes(&d), vec!["n1", "n2"], "tasks placed on both nodes");
    let _ = std::fs::remove_dir_all(&local);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_killed_head_is_restarted_and_submits_nothing_twice() {
    let _g = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster() {
        return;
    }
    let d = workspace(
        "kill",
        &["walkers"],
        "executor:\n  slurm:\n    poll_seconds: [0.5, 1]\n    array_throttle: 2\n    setup: ['sleep 4']\n",
    );
    let mut head = spawn(&d, &["run", "pipeline.yaml", "--executor", "slurm"]);
    wait_for("a running job", 60, || {
        job_ids(&d).first().is_some_and(|j| running(j) > 0)
    });
    head.kill().unwrap(); // SIGKILL
    head.wait().unwrap();
    // the jobs go on without their head, and status shows them
    let o = repro(&d, &["status"]);
    let st = text(&o);
    assert!(
        st.contains("[slurm job ") && (st.contains(" RUNNING") || st.contains(" PENDING")),
        "{st}"
    );
    let o = repro(&d, &["status", "--format", "json"]);
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        v.as_array()
            .unwrap()
            .iter()
            .any(|t| t["slurm"]["job"].is_string()),
        "{v}"
    );
    // a new head adopts them
    let o = repro(&d, &["run", "pipeline.yaml", "--executor", "slurm"]);
    let log = text(&o);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("adopted slurm job"), "{log}");
    assert!(last_line(&o).ends_with("failed=0"), "{log}");
    let submitted = std::fs::read_to_string(d.join(".repro/slurm/submissions.log")).unwrap();
    let mut per_task: BTreeMap<&str, usize> = BTreeMap::new();
    for l in submitted.lines() {
        *per_task.entry(l.split('\t').nth(1).unwrap()).or_default() += 1;
    }
    assert_eq!(per_task.len(), 13, "{submitted}");
    assert!(
        per_task.values().all(|&n| n == 1),
        "a task submitted twice:\n{submitted}"
    );
    let (keys, _) = keys_and_outputs(&d);
    assert_eq!(keys.len(), 13);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn cancelled_and_timed_out_jobs_are_reported_and_their_dependants_not_run() {
    let _g = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster() {
        return;
    }
    // two simulations that sleep past a one-minute limit; one is cancelled
    let d = workspace(
        "states",
        &["walkers"],
        "executor:\n  slurm:\n    poll_seconds: [0.5, 2]\n    setup: ['sleep 300']\n    stages:\n      simulate: {time: '1'}\n",
    );
    let exp = d.join("experiments/walkers.yaml");
    let t = std::fs::read_to_string(&exp).unwrap();
    std::fs::write(
        &exp,
        t.replace("D: [1.0e-3, 2.0e-3, 4.0e-3]", "D: [1.0e-3]"),
    )
    .unwrap();
    let head = spawn(&d, &["run", "pipeline.yaml", "--executor", "slurm"]);
    wait_for("two running jobs", 60, || {
        job_ids(&d).first().is_some_and(|j| running(j) == 2)
    });
    let job = job_ids(&d)[0].clone();
    let o = Command::new("scancel")
        .arg(format!("{job}_1"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let o = head.wait_with_output().unwrap();
    let log = text(&o);
    assert_eq!(o.status.code(), Some(1), "{log}");
    assert!(
        log.contains(&format!("slurm job {job}_1 CANCELLED")),
        "{log}"
    );
    assert!(log.contains(&format!("slurm job {job}_0 TIMEOUT")), "{log}");
    assert!(
        log.contains(&format!(".repro/slurm/logs/{job}_0.log")),
        "{log}"
    );
    assert!(
        log.contains("skip   walkers/D=0.001,rep=0/analyse"),
        "{log}"
    );
    assert!(log.contains("skip   walkers/aggregate"), "{log}");
    assert_eq!(last_line(&o), "ran=0 cached=0 failed=2", "{log}");
    // only the two simulations were ever submitted
    let submitted = std::fs::read_to_string(d.join(".repro/slurm/submissions.log")).unwrap();
    assert_eq!(submitted.lines().count(), 2, "{submitted}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_failing_job_is_reported_with_its_exit_code_and_log() {
    let _g = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster() {
        return;
    }
    let d = workspace(
        "fail",
        &["walkers"],
        "executor:\n  slurm:\n    poll_seconds: [0.5, 2]\n    setup: ['echo about to fail; exit 3']\n",
    );
    let o = repro(&d, &["run", "pipeline.yaml", "--executor", "slurm"]);
    let log = text(&o);
    assert_eq!(o.status.code(), Some(1), "{log}");
    assert!(log.contains("FAILED (exit 3:0"), "{log}");
    let job = job_ids(&d)[0].clone();
    let path = d.join(format!(".repro/slurm/logs/{job}_0.log"));
    assert!(log.contains(&path.display().to_string()), "{log}");
    assert!(
        std::fs::read_to_string(&path)
            .unwrap()
            .contains("about to fail")
    );
    assert!(log.contains("skip   walkers/aggregate"), "{log}");
    // without --keep-going the first failure stops the run: the elements
    // still pending were cancelled, not run
    assert!(last_line(&o).starts_with("ran=0 cached=0 failed="), "{log}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_job_array_respects_its_throttle() {
    let _g = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster() {
        return;
    }
    let d = workspace(
        "throttle",
        &["walkers"],
        "executor:\n  slurm:\n    poll_seconds: [0.5, 1]\n    array_throttle: 1\n    setup: ['sleep 2']\n",
    );
    let mut head = spawn(&d, &["run", "pipeline.yaml", "--executor", "slurm"]);
    wait_for("the simulations' array", 60, || !job_ids(&d).is_empty());
    let job = job_ids(&d)[0].clone();
    let (mut most, mut throttled) = (0, false);
    let t0 = Instant::now();
    loop {
        let s = squeue(&job);
        most = most.max(s.iter().filter(|(_, st, _)| st == "RUNNING").count());
        throttled |= s.iter().any(|(_, _, r)| r == "JobArrayTaskLimit");
        if !s.is_empty() && s.iter().all(|(_, st, _)| st == "COMPLETED") {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "{s:?}");
        std::thread::sleep(Duration::from_millis(200));
    }
    let o = head.wait().unwrap();
    assert!(o.success());
    assert_eq!(most, 1, "two elements of a %1 array ran at once");
    assert!(throttled, "no element ever waited on the throttle");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn ctrl_c_on_the_head_cancels_its_jobs() {
    let _g = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster() {
        return;
    }
    let d = workspace(
        "interrupt",
        &["walkers"],
        "executor:\n  slurm:\n    poll_seconds: [0.5, 1]\n    setup: ['sleep 120']\n",
    );
    let head = spawn(&d, &["run", "pipeline.yaml", "--executor", "slurm"]);
    wait_for("a running job", 60, || {
        job_ids(&d).first().is_some_and(|j| running(j) > 0)
    });
    let job = job_ids(&d)[0].clone();
    unsafe {
        libc::kill(head.id() as i32, libc::SIGINT);
    }
    let o = head.wait_with_output().unwrap();
    let log = text(&o);
    assert!(log.contains(&format!("cancelled job(s) {job}")), "{log}");
    wait_for("every element cancelled", 30, || {
        let s = squeue(&job);
        !s.is_empty() && s.iter().all(|(_, st, _)| st == "CANCELLED")
    });
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_cancelled_simulation_checkpoints_and_its_next_job_resumes_it_to_the_same_bytes() {
    let _g = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    if !cluster() {
        return;
    }
    // one kiln smoke simulation, long enough to be cancelled mid-rotation
    let block = "executor:\n  slurm:\n    poll_seconds: [0.5, 1]\n";
    let task = "kiln/dim=3,R_over_r=8.00,Fr=1.00/simulate";
    let longer = |d: &Path| {
        let exp = d.join("experiments/kiln.yaml");
        let t = std::fs::read_to_string(&exp).unwrap();
        let i = t.find("  smoke:").unwrap();
        let (a, b) = t.split_at(i);
        std::fs::write(
            &exp,
            format!(
                "{a}{}",
                b.replacen("revolutions: 10", "revolutions: 300", 1)
            ),
        )
        .unwrap();
    };
    let d = workspace("resume", &["kiln"], block);
    longer(&d);
    let head = spawn(
        &d,
        &[
            "run",
            "pipeline.yaml",
            "--executor",
            "slurm",
            "--only",
            task,
        ],
    );
    let log = || {
        std::fs::read_dir(d.join(".repro/slurm/logs"))
            .ok()
            .and_then(|mut r| r.next())
            .and_then(|e| e.ok())
            .and_then(|e| std::fs::read_to_string(e.path()).ok())
            .unwrap_or_default()
    };
    wait_for("the simulation at 20 %", 120, || log().contains(" 20%"));
    let job = job_ids(&d)[0].clone();
    assert!(
        Command::new("scancel")
            .arg(format!("{job}_0"))
            .status()
            .unwrap()
            .success()
    );
    let o = head.wait_with_output().unwrap();
    let out = text(&o);
    assert!(
        out.contains(&format!("slurm job {job}_0 CANCELLED")),
        "{out}"
    );
    assert!(out.contains("interrupted after a checkpoint"), "{out}");
    assert!(log().contains("FAILED"), "{}", log());
    // the task's next job resumes from the checkpoint
    let o = repro(
        &d,
        &[
            "run",
            "pipeline.yaml",
            "--executor",
            "slurm",
            "--only",
            task,
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let logs: String = std::fs::read_dir(d.join(".repro/slurm/logs"))
        .unwrap()
        .flatten()
        .map(|e| std::fs::read_to_string(e.path()).unwrap())
        .collect();
    assert!(
        logs.contains("resuming from the checkpoint of an interrupted run"),
        "{logs}"
    );
    // ... to the bytes of a run that was never interrupted (here, 2 threads)
    let local = workspace("resume-local", &["kiln"], block);
    longer(&local);
    let o = repro(&local, &["run", "pipeline.yaml", "--only", task]);
    assert!(o.status.success(), "{}", text(&o));
    let outputs = |d: &Path| {
        let o = repro(d, &["status", "--format", "json"]);
        let st: Value = serde_json::from_slice(&o.stdout).unwrap();
        let t = st
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["id"] == task)
            .unwrap()
            .clone();
        assert_eq!(t["state"], "fresh", "{t}");
        let key = t["key"].as_str().unwrap().to_string();
        let rec: Value = serde_json::from_str(
            &std::fs::read_to_string(d.join(format!(".repro/tasks/{key}.json"))).unwrap(),
        )
        .unwrap();
        (key, rec["outputs"].clone())
    };
    assert_eq!(outputs(&d), outputs(&local));
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&local);
}
