//! The Kruyt study end to end on its smoke profile (spec §6.3): two dense
//! biaxial tests (μ = 0, 0.5) through simulate → analyse → aggregate, the
//! published tables with the interface columns, the physics the smoke
//! profile can show (q/p(0.5) > q/p(0), the energy balance closes, the
//! stress–force–fabric relation), and the report's Kruyt section with its
//! checks; an experiment asking for a negative pressure is refused.

mod support;

use std::process::Command;

#[test]
fn kruyt_smoke_profile_runs_end_to_end() {
    let d = support::smoke_workspace("kruyt-smoke", "kruyt");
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
r = sys.argv[1] + "/results/kruyt/"
s = pq.read_table(r + "summary.parquet").to_pydict()
for c in ["mu", "state", "N_p", "qp_peak", "qp_inf", "phi_inf", "Z_inf", "dilatancy_peak",
          "sfa_lhs", "sfa_rhs", "ut_over_un_cv", "dU_dW_late", "D_over_W_late",
          "energy_closure", "p_error"]:
    assert c in s, c
assert sorted(s["mu"]) == [0.0, 0.5], s["mu"]
assert s["N_p"] == [1000, 1000]
k0, k5 = s["mu"].index(0.0), s["mu"].index(0.5)
assert s["qp_inf"][k5] > s["qp_inf"][k0] > 0.05, s["qp_inf"]
assert s["qp_peak"][k5] >= s["qp_inf"][k5]
for k in range(2):
    assert s["energy_closure"][k] < 0.05, s["energy_closure"]
    assert abs(s["sfa_rhs"][k] / s["sfa_lhs"][k] - 1) < 0.1, (s["sfa_lhs"], s["sfa_rhs"])
    assert 0.75 < s["phi_inf"][k] < 0.9 and 2.5 < s["Z_inf"][k] < 4.5, (s["phi_inf"], s["Z_inf"])
    assert math.isfinite(s["p_error"][k])
t = pq.read_table(r + "series.parquet").to_pydict()
for c in ["test", "eps_1", "eps_S", "eps_V", "p", "q", "a_c", "a_n", "a_t", "U_n", "U_t",
          "W", "D_fric", "D_damp", "E_kin", "Z", "phi"]:
    assert c in t, c
assert len(set(t["test"])) == 2
assert max(t["eps_1"]) > 0.079, max(t["eps_1"])
# μ = 0: no friction work; μ = 0.5: both dissipations
for name, df in zip(t["test"], t["D_fric"]):
    if "mu=0.00" in name:
        assert df == 0.0, df
assert max(t["D_fric"]) > 0 and max(t["D_damp"]) > 0
f = pq.read_table(r + "dilatancy_fit.parquet").to_pydict()
assert f["state"] == ["dense"] and f["points"] == [2], f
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
    let kruyt = &readme[readme.find("id=\"kruyt\"").expect("a Kruyt section")..];
    for needle in [
        "figures/kruyt_curves.svg",
        "figures/kruyt_strength.svg",
        "figures/kruyt_sff.svg",
        "figures/kruyt_energy.svg",
        "figures/kruyt_dilatancy.svg",
        "Kruyt checks",
        "energy balance",
        "not testable in this profile",
    ] {
        assert!(kruyt.contains(needle), "no {needle} in the Kruyt section");
    }
    assert!(!kruyt.contains("declared but not implemented"));
    // an experiment that asks for a negative pressure is refused before anything runs
    let exp = d.join("experiments/kruyt.yaml");
    let text = std::fs::read_to_string(&exp).unwrap();
    std::fs::write(
        &exp,
        text.replace(
            "    n_particles: 1000\n",
            "    n_particles: 1000\n    p0: -1.0\n",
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
    assert!(err.contains("kruyt.yaml") && err.contains("p0"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}
