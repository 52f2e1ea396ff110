//! The stirrer study end to end on its smoke profile (spec §6.3): one run
//! of 300 spheres at 360 rpm through simulate → analyse → aggregate, the
//! published tables with the interface columns, what the smoke profile can
//! show (Γ rises from 0, particles are lifted, the MSD is superdiffusive,
//! the settled bed's overlaps are well below 1 %), the screw's STL, the
//! report's stirrer section with its checks; and a screw that intersects
//! its vessel or turns the wrong way is refused before anything runs, both
//! problems at once, with the file and the keys.

mod support;

use std::process::Command;

#[test]
fn stirrer_smoke_profile_runs_end_to_end() {
    let d = support::smoke_workspace("stirrer-smoke", "stirrer");
    let pipeline = d.join("pipeline.yaml");
    let text = std::fs::read_to_string(&pipeline).unwrap();
    std::fs::write(&pipeline, format!("{text}report: report/\n")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_repro"))
        .arg("run")
        .current_dir(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = r#"
import sys, math, struct, pyarrow.parquet as pq
r = sys.argv[1] + "/results/stirrer/"
s = pq.read_table(r + "summary.parquet").to_pydict()
for c in ["d", "D", "lambda", "omega_rpm", "N_p", "gamma_max_Lc", "gamma_max_d", "gamma_fit_a",
          "tau_mix", "mobilized", "msd_a", "msd_ln_b", "tau_decorr", "ke_mean", "overlap_mean"]:
    assert c in s, c
assert s["N_p"] == [300] and s["omega_rpm"] == [360.0], (s["N_p"], s["omega_rpm"])
assert abs(s["lambda"][0] - (0.16 - 0.12823) / 0.024) < 1e-9, s["lambda"]
assert s["mobilized"][0] > 0, s["mobilized"]
assert s["msd_a"][0] > 1.0, s["msd_a"]
assert 0 < s["overlap_mean"][0] < 0.01, s["overlap_mean"]
# g = 1/L_c cannot get far from 0; g = 1/d can
assert 0 < s["gamma_max_Lc"][0] < 0.05 and s["gamma_max_d"][0] > 0.1, (s["gamma_max_Lc"], s["gamma_max_d"])
assert s["ke_mean"][0] > 0
t = pq.read_table(r + "series.parquet").to_pydict()
for c in ["run", "time", "gamma_Lc", "gamma_d", "msd_x", "msd_y", "msd_z",
          "vacf_x", "vacf_y", "vacf_z", "ke"]:
    assert c in t, c
assert len(t["time"]) == 101 and t["time"][0] == 0.0, len(t["time"])
assert t["gamma_d"][0] == 0.0 and t["msd_x"][0] == 0.0
g = [x for x in t["gamma_d"] if not math.isnan(x)]
assert g[-1] > g[1] > 0, g
# the paper-like VACF is 1 at its origin t0 = 0.1 s and NaN before
k0 = t["time"].index(0.1)
assert math.isnan(t["vacf_x"][k0 - 1]) and abs(t["vacf_x"][k0] - 1) < 1e-12
# the screw as binary STL: header, count, 50 bytes per triangle, unit normals
b = open(r + "screw.stl", "rb").read()
assert not b.startswith(b"solid")
n = struct.unpack("<I", b[80:84])[0]
assert n > 8 * 64 * 4 and len(b) == 84 + 50 * n, (n, len(b))
for k in range(0, n, 97):
    nx, ny, nz = struct.unpack("<3f", b[84 + 50 * k: 96 + 50 * k])
    assert abs(nx * nx + ny * ny + nz * nz - 1) < 1e-5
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
    let readme = std::fs::read_to_string(d.join("report/README.md")).unwrap();
    let sec = &readme[readme.find("id=\"stirrer\"").expect("a stirrer section")..];
    for needle in [
        "figures/stirrer_overlap.svg",
        "figures/stirrer_gamma.svg",
        "figures/stirrer_gamma_max.svg",
        "figures/stirrer_msd.svg",
        "figures/stirrer_vacf.svg",
        "figures/stirrer_power_law.svg",
        "figures/stirrer_correlations.svg",
        "mean overlap in the settled bed",
        "not testable in this profile",
    ] {
        assert!(sec.contains(needle), "no {needle} in the stirrer section");
    }
    // a vessel narrower than the screw and a screw turned the wrong way are
    // input errors, both reported, before anything runs
    let exp = d.join("experiments/stirrer.yaml");
    let text = std::fs::read_to_string(&exp).unwrap();
    let bad = text
        .replace("        D: [0.16]\n", "        D: [0.12]\n")
        .replace(
            "    n_particles: 300\n",
            "    n_particles: 300\n    rotation: counterclockwise\n",
        );
    assert_ne!(bad, text);
    std::fs::write(&exp, bad).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_repro"))
        .arg("run")
        .current_dir(&d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for needle in [
        "stirrer.yaml:",
        "profiles.smoke.grid.D",
        "the screw intersects the vessel",
        "profiles.smoke.rotation",
        "inconsistent rotation sense",
    ] {
        assert!(err.contains(needle), "no {needle:?} in: {err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Every task's outputs (task id → output name → hash).
fn task_outputs(d: &std::path::Path) -> std::collections::BTreeMap<String, String> {
    let mut tasks = std::collections::BTreeMap::new();
    for e in std::fs::read_dir(d.join(".repro/tasks")).unwrap().flatten() {
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(e.path()).unwrap()).unwrap();
        tasks.insert(
            r["id"].as_str().unwrap().to_string(),
            r["outputs"].to_string(),
        );
    }
    tasks
}

/// A stirrer run stopped by SIGTERM (while settling or rotating: it
/// checkpoints and stops) resumes to the outputs of an uninterrupted run,
/// byte for byte.
#[test]
fn a_stopped_stirrer_run_resumes_to_identical_outputs() {
    let want = {
        let d = support::smoke_workspace("stirrer-ref", "stirrer");
        let o = Command::new(env!("CARGO_BIN_EXE_repro"))
            .arg("run")
            .current_dir(&d)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let t = task_outputs(&d);
        let _ = std::fs::remove_dir_all(&d);
        t
    };
    let d = support::smoke_workspace("stirrer-stop", "stirrer");
    let mut stopped = false;
    for attempt in 0..20 {
        let c = Command::new(env!("CARGO_BIN_EXE_repro"))
            .args(["run", "--checkpoint-every", "0"])
            .current_dir(&d)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(
            0.5 + 0.2 * attempt as f64,
        ));
        unsafe {
            libc::kill(c.id() as i32, libc::SIGTERM);
        }
        let o = c.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        if err.contains("interrupted after a checkpoint") {
            stopped = true;
            break;
        }
        if o.status.success() {
            let _ = std::fs::remove_dir_all(d.join(".repro"));
            let _ = std::fs::remove_dir_all(d.join("results"));
        }
    }
    assert!(stopped, "no run was stopped mid-simulation by SIGTERM");
    let o = Command::new(env!("CARGO_BIN_EXE_repro"))
        .arg("run")
        .current_dir(&d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("resumed the settling at") || err.contains("resumed the rotation at"),
        "{err}"
    );
    assert_eq!(task_outputs(&d), want);
    let _ = std::fs::remove_dir_all(&d);
}
