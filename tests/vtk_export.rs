//! `repro export vtk` (and `output.vtk` in a scenario) end to end: the files
//! are read back by an independent reader (Python meshio, and a small VTK XML
//! decoder for the contact polydata) and compared value by value with the
//! Parquet tables; exporting the same run twice gives the same bytes; a task
//! id exports the task's stored frames.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

fn repro() -> Command {
    Command::new(env!("CARGO_BIN_EXE_repro"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

fn ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{:?}:\n{}\n{}",
        c,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("repro-vtk-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_drum_run_opens_in_paraview_terms_and_matches_its_parquet() {
    let d = tmp("drum");
    let scenario =
        std::fs::read_to_string(root().join("experiments/scenarios/rotating_drum_small.yaml"))
            .unwrap()
            .replace(
                "output: {frames_every: 0.01}",
                "output: {frames_every: 0.02, contacts_every: 0.05, vtk: true}",
            );
    assert!(scenario.contains("vtk: true"));
    std::fs::write(d.join("drum.yaml"), scenario).unwrap();
    let run = d.join("run");
    let said = ok(repro()
        .arg("sim")
        .arg(d.join("drum.yaml"))
        .arg("--out")
        .arg(&run));
    assert!(said.contains("particles.pvd"), "{said}");
    // the scenario's own export and an explicit one are the same bytes
    let again = d.join("again");
    let said = ok(repro()
        .args(["export", "vtk"])
        .arg(&run)
        .arg("--out")
        .arg(&again));
    assert!(said.contains("3 walls"), "{said}");
    let names = |dir: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(&run.join("vtk")), names(&again));
    for n in names(&again) {
        assert_eq!(
            std::fs::read(run.join("vtk").join(&n)).unwrap(),
            std::fs::read(again.join(&n)).unwrap(),
            "{n}"
        );
    }
    let o = Command::new(support::python())
        .arg(root().join("tests/py/check_vtk.py"))
        .arg(&run)
        .arg(&again)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("particles: 11 frames match"), "{text}");
    assert!(text.contains("walls: 98 cells, walls [0, 1, 2]"), "{text}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_task_id_exports_its_stored_frames_and_bad_sources_are_input_errors() {
    let d = tmp("task");
    std::fs::create_dir_all(d.join("experiments")).unwrap();
    std::fs::copy(
        root().join("experiments/walkers.yaml"),
        d.join("experiments/walkers.yaml"),
    )
    .unwrap();
    std::fs::write(
        d.join("pipeline.yaml"),
        "experiments: [experiments/walkers.yaml]\ndefault_profile: smoke\n",
    )
    .unwrap();
    let task = "walkers/D=0.001,rep=0/simulate";
    // not run yet: the task's files do not exist, and that is said
    let o = repro()
        .args(["export", "vtk", task, "--out", "vtk"])
        .current_dir(&d)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("run it first"));
    ok(repro().arg("run").current_dir(&d));
    let said = ok(repro()
        .args(["export", "vtk", task, "--out", "vtk"])
        .current_dir(&d));
    // smoke walkers: 50 steps, a frame every 5, plus the initial one
    assert!(said.contains("11 frames"), "{said}");
    assert!(d.join("vtk/particles_00010.vtu").is_file());
    // a typo of a task id, and a directory without frames: exit 2
    for bad in ["walkers/D=0.001,rep=0/simulat", "experiments"] {
        let o = repro()
            .args(["export", "vtk", bad, "--out", "vtk"])
            .current_dir(&d)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{bad}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}
