//! Checkpoint and restart end to end (issue "nothing lost"): the kiln smoke
//! profile killed with SIGKILL at many moments, and stopped with SIGTERM,
//! resumes from its checkpoints to results and task outputs identical to
//! an uninterrupted run; a checkpoint of another task is refused and the
//! task starts over; `repro sim` resumes a killed run to identical bytes and
//! refuses the checkpoint of another scenario.

mod support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// The tests here time kills against running simulations: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn repro() -> Command {
    Command::new(env!("CARGO_BIN_EXE_repro"))
}

fn kiln_workspace(name: &str) -> PathBuf {
    support::kiln_smoke_workspace(&format!("ckpt-{name}"))
}

/// Every task's outputs (task id → output name → hash) and every published
/// table's bytes.
fn outcome(d: &Path) -> (BTreeMap<String, String>, BTreeMap<String, Vec<u8>>) {
    let mut tasks = BTreeMap::new();
    for e in std::fs::read_dir(d.join(".repro/tasks")).unwrap().flatten() {
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(e.path()).unwrap()).unwrap();
        tasks.insert(
            r["id"].as_str().unwrap().to_string(),
            r["outputs"].to_string(),
        );
    }
    let mut files = BTreeMap::new();
    for e in std::fs::read_dir(d.join("results/kiln")).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".parquet") {
            files.insert(name, std::fs::read(e.path()).unwrap());
        }
    }
    (tasks, files)
}

fn spawn_run(d: &Path, every: &str) -> Child {
    repro()
        .args(["run", "--checkpoint-every", every])
        .current_dir(d)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn stderr_of(c: Child) -> (std::process::ExitStatus, String) {
    let o = c.wait_with_output().unwrap();
    (o.status, String::from_utf8_lossy(&o.stderr).into_owned())
}

fn reference() -> (BTreeMap<String, String>, BTreeMap<String, Vec<u8>>) {
    let d = kiln_workspace("reference");
    let o = repro().arg("run").current_dir(&d).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = outcome(&d);
    let _ = std::fs::remove_dir_all(&d);
    r
}

#[test]
fn kiln_smoke_killed_at_many_moments_resumes_to_identical_results() {
    let _serial = serial();
    let want = reference();
    let d = kiln_workspace("killed");
    // kill -9 after delays from a seeded sequence, growing so that a run
    // finishes in the end; checkpoints every 10 ms of wall time
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let (mut kills, mut resumed, mut status_seen) = (0, 0, false);
    for attempt in 0..40 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let delay = 0.1 + 0.05 * attempt as f64 + (s % 1000) as f64 / 1000.0 * 0.3;
        let mut c = spawn_run(&d, "0.01");
        std::thread::sleep(Duration::from_secs_f64(delay));
        let finished = c.try_wait().unwrap().is_some();
        if !finished {
            c.kill().unwrap();
            kills += 1;
        }
        let (status, err) = stderr_of(c);
        resumed += err.matches("resumed at t =").count();
        assert!(!err.contains("refused"), "{err}");
        // after a kill that left a checkpoint, status says it will be resumed
        let left = std::fs::read_dir(d.join(".repro/tmp"))
            .map(|rd| {
                rd.flatten()
                    .any(|e| e.path().join(".checkpoint/state").is_file())
            })
            .unwrap_or(false);
        if !finished && left && !status_seen {
            let o = repro().arg("status").current_dir(&d).output().unwrap();
            let st = String::from_utf8_lossy(&o.stdout);
            assert!(
                st.contains("the next run resumes an interrupted run from its checkpoint"),
                "{st}"
            );
            status_seen = true;
        }
        if finished {
            assert!(status.success(), "{err}");
            break;
        }
    }
    // whatever the kills left, a last run completes
    let o = repro().arg("run").current_dir(&d).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(kills >= 2, "only {kills} kills");
    assert!(
        resumed >= 1,
        "no task resumed from a checkpoint in {kills} kills"
    );
    let got = outcome(&d);
    assert_eq!(got.0, want.0, "task outputs differ after {kills} kills");
    assert!(
        got.1 == want.1,
        "published tables differ after {kills} kills"
    );
    // nothing of the checkpoints is left behind
    let left: Vec<_> = std::fs::read_dir(d.join(".repro/tmp"))
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn sigterm_checkpoints_and_stops_and_the_next_run_resumes() {
    let _serial = serial();
    let want = reference();
    let d = kiln_workspace("sigterm");
    let mut stopped = false;
    for attempt in 0..20 {
        let c = spawn_run(&d, "0");
        std::thread::sleep(Duration::from_secs_f64(0.25 + 0.1 * attempt as f64));
        if c.id() > 0 {
            unsafe {
                libc::kill(c.id() as i32, libc::SIGTERM);
            }
        }
        let (status, err) = stderr_of(c);
        if err.contains("interrupted after a checkpoint") {
            assert!(!status.success(), "{err}");
            assert!(
                err.contains("stopping: simulations write a checkpoint"),
                "{err}"
            );
            stopped = true;
            break;
        }
        if status.success() {
            // finished before the signal: start again from nothing
            let _ = std::fs::remove_dir_all(d.join(".repro"));
            let _ = std::fs::remove_dir_all(d.join("results"));
        }
    }
    assert!(stopped, "no run was stopped mid-simulation by SIGTERM");
    let kept: Vec<_> = std::fs::read_dir(d.join(".repro/tmp"))
        .unwrap()
        .flatten()
        .filter(|e| e.path().join(".checkpoint/state").is_file())
        .collect();
    assert!(!kept.is_empty(), "the stopped task kept no checkpoint");
    let o = repro().arg("status").current_dir(&d).output().unwrap();
    let st = String::from_utf8_lossy(&o.stdout);
    assert!(
        st.lines()
            .any(|l| l.contains("/simulate") && l.contains("the next run resumes")),
        "{st}"
    );
    // gc keeps the checkpoint of a task that is still to run
    let o = repro().arg("gc").current_dir(&d).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for e in &kept {
        assert!(
            e.path().join(".checkpoint/state").is_file(),
            "gc removed {:?}",
            e.path()
        );
    }
    let o = repro().arg("run").current_dir(&d).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("resumed at t ="), "{err}");
    let got = outcome(&d);
    assert_eq!(got.0, want.0);
    assert!(got.1 == want.1);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_checkpoint_of_another_task_is_refused_and_the_task_starts_over() {
    let _serial = serial();
    let want = reference();
    let d = kiln_workspace("foreign");
    // stop one run mid-simulation, leaving checkpoints behind
    let mut moved = false;
    for attempt in 0..20 {
        let mut c = spawn_run(&d, "0.01");
        std::thread::sleep(Duration::from_secs_f64(0.3 + 0.1 * attempt as f64));
        let _ = c.kill();
        let _ = c.wait();
        let tmp = d.join(".repro/tmp");
        let dirs: Vec<PathBuf> = std::fs::read_dir(&tmp)
            .map(|r| r.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        let with_ck: Vec<&PathBuf> = dirs
            .iter()
            .filter(|p| p.join(".checkpoint/state").is_file())
            .collect();
        // a kiln task whose key has no directory yet
        let keys: Vec<String> = std::fs::read_dir(d.join(".repro/tasks"))
            .map(|r| {
                r.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        let Some(src) = with_ck.first() else { continue };
        let name = src.file_name().unwrap().to_string_lossy().into_owned();
        let (key, rest) = name.split_once('.').unwrap();
        // the other simulate tasks' keys, from a dry run
        let o = repro()
            .args(["status", "--format", "json"])
            .current_dir(&d)
            .output()
            .unwrap();
        let st: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let other = st
            .as_array()
            .unwrap()
            .iter()
            .filter(|t| t["id"].as_str().unwrap().ends_with("/simulate"))
            .filter_map(|t| t["key"].as_str())
            .find(|k| {
                *k != key
                    && !keys.iter().any(|r| r.starts_with(*k))
                    && !dirs.iter().any(|p| p.to_string_lossy().contains(*k))
            });
        let Some(other) = other else { continue };
        std::fs::rename(src, tmp.join(format!("{other}.{rest}"))).unwrap();
        moved = true;
        break;
    }
    assert!(moved, "no checkpoint to forge");
    let o = repro().arg("run").current_dir(&d).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("refused (it belongs to task key")
            && err.contains("starting from the beginning"),
        "{err}"
    );
    let got = outcome(&d);
    assert_eq!(got.0, want.0);
    assert!(got.1 == want.1);
    let _ = std::fs::remove_dir_all(&d);
}

fn sim_scenario(dir: &Path, duration: f64) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("experiments/scenarios/rotating_drum_small.yaml"))
        .unwrap()
        .replace("duration: 0.2", &format!("duration: {duration}"))
        .replace(
            "output: {frames_every: 0.01}",
            "output: {frames_every: 0.01, contacts_every: 0.05}",
        );
    assert!(text.contains("contacts_every"));
    let p = dir.join("drum.yaml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn repro_sim_resumes_a_killed_run_to_identical_bytes_and_refuses_another_scenarios_checkpoint() {
    let _serial = serial();
    let d = std::env::temp_dir().join(format!("repro-ckpt-sim-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let sc = sim_scenario(&d, 2.0);
    let o = repro()
        .arg("sim")
        .arg(&sc)
        .arg("--out")
        .arg(d.join("ref"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = d.join("run");
    let mut resumed = 0;
    for attempt in 0..30 {
        let mut c = repro()
            .arg("sim")
            .arg(&sc)
            .arg("--out")
            .arg(&out)
            .args(["--checkpoint-every", "0.05"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_secs_f64(0.3 + 0.05 * attempt as f64));
        let done = c.try_wait().unwrap().is_some();
        if !done {
            c.kill().unwrap();
        }
        let (status, err) = stderr_of(c);
        resumed += err.matches("from its checkpoint in").count();
        if done {
            assert!(status.success(), "{err}");
            break;
        }
    }
    assert!(resumed >= 1, "never resumed");
    for f in ["frames.parquet", "contacts.parquet"] {
        assert!(
            std::fs::read(d.join("ref").join(f)).unwrap() == std::fs::read(out.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let hash = |p: &Path| {
        let j: serde_json::Value =
            serde_json::from_slice(&std::fs::read(p.join("run.json")).unwrap()).unwrap();
        j["state_hash"].as_str().unwrap().to_string()
    };
    assert_eq!(hash(&d.join("ref")), hash(&out));
    assert!(
        !out.join(".checkpoint").exists(),
        "checkpoint left after a finished run"
    );
    // a checkpoint of this scenario, then the scenario changes: refused, exit 2
    let mut c = repro()
        .arg("sim")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .args(["--checkpoint-every", "0.05"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..200 {
        if out.join(".checkpoint/state").is_file() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = c.kill();
    let _ = c.wait();
    assert!(
        out.join(".checkpoint/state").is_file(),
        "no checkpoint written"
    );
    sim_scenario(&d, 2.5);
    let o = repro()
        .arg("sim")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("holds a checkpoint of another run"), "{err}");
    assert!(
        out.join(".checkpoint/state").is_file(),
        "the refused checkpoint was removed"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bench_drum_from_its_cached_bed_ends_in_the_state_of_a_cold_run() {
    let _serial = serial();
    let d = std::env::temp_dir().join(format!("repro-ckpt-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let hash = |extra: &[&str]| {
        let o = repro()
            .args([
                "bench",
                "drum",
                "--particles",
                "2000",
                "--settle-steps",
                "400",
            ])
            .args([
                "--spin-steps",
                "400",
                "--warm-steps",
                "50",
                "--steps",
                "120",
            ])
            .args(extra)
            .current_dir(&d)
            .output()
            .unwrap();
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            o.status.success(),
            "{out}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        out.lines()
            .find_map(|l| l.strip_prefix("state_hash="))
            .unwrap()
            .to_string()
    };
    for model in ["hooke", "hertz"] {
        let cold = hash(&["--model", model, "--no-cache"]);
        let first = hash(&["--model", model]); // prepares and caches the bed
        let warm = hash(&["--model", model]); // reads it
        assert_eq!(cold, first, "{model}");
        assert_eq!(
            cold, warm,
            "{model}: the cached bed is not the prepared one"
        );
    }
    assert!(
        std::fs::read_dir(d.join("target/repro-bench"))
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with(".world"))
    );
    let _ = std::fs::remove_dir_all(&d);
}
