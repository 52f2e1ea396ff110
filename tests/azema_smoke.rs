//! The Azéma study end to end on its smoke profile (spec §6.3): one
//! mixture (α = 0.5, M* = 0) through the construction, the compactions and
//! the biaxial test, simulate → analyse → aggregate; the published tables
//! with the interface columns; the smoke checks (side–side rcr contacts with
//! two points, the contact stress of the static packing equal to the wall
//! stress within 3 %, |M − M*| < 0.01) and the exact stress partition; the
//! report's Azéma section; and bad input (η outside (0, 1), an M* that the
//! construction cannot reach) refused with the file and key.

mod support;

use std::process::Command;

#[test]
fn azema_smoke_profile_runs_end_to_end() {
    let d = support::smoke_workspace("azema-smoke", "azema");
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
import sys, math, pyarrow.parquet as pq
r = sys.argv[1] + "/results/azema/"
s = pq.read_table(r + "summary.parquet").to_pydict()
for c in ["alpha", "M_star", "M_reached", "N_p", "sinphi_star", "rho_star", "Z_star",
          "a_c", "a_ln", "a_lt", "a_fn", "a_ft", "a_c_fit", "a_ln_fit", "a_lt_fit",
          "a_fn_fit", "a_ft_fit", "sinphi_dd", "sinphi_dr", "sinphi_rr", "k_dd", "k_dr",
          "k_rr", "stress_match"]:
    assert c in s, c
assert s["alpha"] == [0.5] and s["M_star"] == [0.0] and s["N_p"] == [300], s
assert abs(s["M_reached"][0]) < 0.01, s["M_reached"]
assert s["two_point"][0] > 0, s["two_point"]
assert s["stress_match"][0] < 0.03, s["stress_match"]
part = s["sinphi_dd"][0] + s["sinphi_dr"][0] + s["sinphi_rr"][0]
assert abs(part - s["sinphi_star"][0]) < 1e-6, (part, s["sinphi_star"])
assert abs(s["k_dd"][0] + s["k_dr"][0] + s["k_rr"][0] - 1) < 1e-9
assert 0.05 < s["sinphi_star"][0] < 0.9, s["sinphi_star"]
assert 0.7 < s["rho_star"][0] < 0.9 and 0.7 < s["rho_iso"][0] < 0.95, (s["rho_star"], s["rho_iso"])
t = pq.read_table(r + "series.parquet").to_pydict()
for c in ["test", "eps_q", "eps_1", "eps_2", "sinphi", "p", "rho", "Z", "wall_sigma_1",
          "wall_sigma_2", "stress_match", "inertial"]:
    assert c in t, c
assert t["eps_q"][0] == 0.0 and max(t["eps_q"]) > 0.149, max(t["eps_q"])
# one output every Δε_q = 0.005 (checked every 10 steps: at most a step late)
assert len(t["eps_q"]) >= 30, len(t["eps_q"])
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
    let azema = &readme[readme.find("id=\"azema\"").expect("an Azéma section")..];
    for needle in [
        "figures/azema_fig4.svg",
        "figures/azema_fig5.svg",
        "Azéma checks",
        "contact dynamics",
        "not testable in this profile",
    ] {
        assert!(azema.contains(needle), "no {needle} in the Azéma section");
    }
    // bad input: η outside (0, 1), and M* ≠ 0 with one kind of particle
    let exp = d.join("experiments/azema.yaml");
    let text = std::fs::read_to_string(&exp).unwrap();
    std::fs::write(
        &exp,
        text.replacen(
            "    n_particles: 300\n",
            "    n_particles: 300\n    eta: 1.0\n",
            1,
        )
        .replacen(
            "        alpha: [0.5]\n        m_star: [0.0]\n",
            "        alpha: [1.0]\n        m_star: [0.5]\n",
            1,
        ),
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_repro"))
        .arg("run")
        .current_dir(&d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("azema.yaml") && err.contains("eta") && err.contains("m_star"),
        "{err}"
    );
    assert!(err.contains("unreachable"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}
