//! `repro archive` and `repro verify --archive` round trip: a finished smoke
//! run is archived as a Workflow Run RO-Crate zip, the archive verifies, two
//! archives of the same run are the same bytes, a changed entry (rewritten by
//! Python's zipfile, an independent zip implementation) is named with exit 1,
//! an unfinished run is refused and a file that is no archive is an input
//! error.

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repro(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_repro"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn archive_verify_round_trip() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let d: PathBuf = std::env::temp_dir().join(format!("repro-archive-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("experiments")).unwrap();
    std::fs::copy(
        root.join("experiments/walkers.yaml"),
        d.join("experiments/walkers.yaml"),
    )
    .unwrap();
    std::fs::copy(root.join("Cargo.lock"), d.join("Cargo.lock")).unwrap();
    std::fs::write(
        d.join("pipeline.yaml"),
        "experiments: [experiments/walkers.yaml]\ndefault_profile: smoke\nreport: report\n",
    )
    .unwrap();

    // nothing has run: no archive of an unfinished run
    let o = repro(&d, &["archive", "--out", "a.zip"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("not finished"), "{}", text(&o));
    assert!(!d.join("a.zip").exists());

    let o = repro(&d, &["run"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = repro(&d, &["archive", "--out", "a.zip"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = repro(&d, &["verify", "--archive", "a.zip"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("bad=0"), "{}", text(&o));

    // deterministic: the same run gives the same bytes
    let o = repro(&d, &["archive", "--out", "b.zip"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        std::fs::read(d.join("a.zip")).unwrap(),
        std::fs::read(d.join("b.zip")).unwrap()
    );

    // what is inside, read by Python's zipfile and json
    let py = support::python();
    let o = Command::new(&py)
        .arg("-c")
        .arg(
            r#"
import json, sys, zipfile
z = zipfile.ZipFile(sys.argv[1])
names = set(z.namelist())
for need in ["ro-crate-metadata.json", "manifest-blake3.txt", "pipeline.yaml",
             "experiments/walkers.yaml", "Cargo.lock", "results/walkers/summary.parquet",
             "results/walkers/summary.parquet.provenance.json", "repro/tasks.json",
             "repro/code.json", "repro/machine.json", "report/index.html"]:
    assert need in names, (need, sorted(names))
meta = json.loads(z.read("ro-crate-metadata.json"))
graph = {e["@id"]: e for e in meta["@graph"]}
root = graph["./"]
assert root["mainEntity"] == {"@id": "pipeline.yaml"}
assert "ComputationalWorkflow" in graph["pipeline.yaml"]["@type"]
run = graph[root["mentions"]["@id"]]
assert run["@type"] == "CreateAction"
assert {"@id": "experiments/walkers.yaml"} in run["object"]
assert {"@id": "results/walkers/summary.parquet"} in run["result"]
tasks = json.loads(z.read("repro/tasks.json"))["tasks"]
sim = [t for t in tasks if t["id"].endswith("/simulate")][0]
assert "rustc" in sim["parts"]["linked"] and sim["outputs"]["frames.parquet"]
print("tasks", len(tasks))
"#,
        )
        .arg(d.join("a.zip"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));

    // one entry rewritten with other bytes: named, exit 1
    let o = Command::new(&py)
        .arg("-c")
        .arg(
            r#"
import sys, zipfile
src, dst, victim = sys.argv[1:4]
with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as b:
    for i in a.infolist():
        data = a.read(i)
        if i.filename == victim:
            data = data[:-1] + bytes([data[-1] ^ 1])
        b.writestr(i, data)
"#,
        )
        .arg(d.join("a.zip"))
        .arg(d.join("bad.zip"))
        .arg("results/walkers/summary.parquet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let o = repro(&d, &["verify", "--archive", "bad.zip"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("results/walkers/summary.parquet: content differs from its hash"),
        "{}",
        text(&o)
    );
    assert!(text(&o).contains("bad=1"), "{}", text(&o));

    // not an archive: an input error
    std::fs::write(d.join("not.zip"), b"hello").unwrap();
    let o = repro(&d, &["verify", "--archive", "not.zip"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = repro(&d, &["verify", "--archive", "missing.zip"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}
