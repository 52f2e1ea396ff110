//! The kiln study's machinery on its smoke profile (spec §6.3): both
//! dimensions run through simulate → analyse → aggregate, ⟨c⟩ decreases, M
//! increases, D and S are finite and positive, no particle leaves the drum;
//! and the Python example (`examples/kiln_mean_c.py`) redraws Fig. 5 from
//! the smoke results.

mod support;

use std::path::Path;
use std::process::Command;

#[test]
fn kiln_smoke_profile_runs_and_mixes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let d = support::kiln_smoke_workspace("kiln-smoke");
    let o = Command::new(env!("CARGO_BIN_EXE_repro"))
        .arg("run")
        .current_dir(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = r#"
import sys, json, glob, math, pyarrow.parquet as pq
s = pq.read_table(sys.argv[1] + "/results/kiln/summary.parquet").to_pydict()
assert sorted(s["dim"]) == [2, 3, 3], s["dim"]
for k in range(len(s["dim"])):
    assert s["S"][k] > 0 and math.isfinite(s["S"][k]), s["S"]
    if s["dim"][k] == 3:
        assert s["D_over_R2"][k] > 0 and s["D_over_R2_eq7"][k] > 0, s
# the per-run series: <c> decreases (3D), M increases, every particle stays inside
for rec in glob.glob(sys.argv[1] + "/.repro/tasks/*.json"):
    r = json.load(open(rec))
    o = lambda name: sys.argv[1] + "/.repro/objects/%s/%s" % (r["outputs"][name][:2], r["outputs"][name])
    if r["stage"] == "analyse":
        t = pq.read_table(o("series.parquet")).to_pydict()
        assert t["M"][-1] > t["M"][0] + 0.1, t["M"]
        if "dim=3" in r["id"]:
            assert t["mean_c"][-1] < t["mean_c"][0] - 0.01, t["mean_c"]
    if r["stage"] == "simulate":
        f = pq.read_table(o("frames.parquet")).to_pydict()
        R = float(pq.read_schema(o("frames.parquet")).metadata[b"kiln.R"])
        for y, z in zip(f["y"], f["z"]):
            assert y * y + z * z < R * R * 1.0001, (y, z, R)
print("ok")
"#;
    let o = Command::new(support::python())
        .arg("-c")
        .arg(script)
        .arg(&d)
        .output()
        .expect("python3");
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    // the Python example of examples/ redraws Fig. 5 from these results
    let png = d.join("fig5.png");
    let o = Command::new(support::python())
        .arg(root.join("examples/kiln_mean_c.py"))
        .arg(d.join("results"))
        .arg("--out")
        .arg(&png)
        .output()
        .expect("python3");
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && said.contains("profile smoke"),
        "{said}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG"), "not a PNG");
    let _ = std::fs::remove_dir_all(&d);
}
