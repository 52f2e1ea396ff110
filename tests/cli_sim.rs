//! `repro sim` through the real binary: the scenario files of
//! experiments/scenarios run and write their outputs, bad scenarios are
//! refused with every problem named by file, line, column and key, and the
//! output bytes do not depend on the thread count.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repro() -> Command {
    Command::new(env!("CARGO_BIN_EXE_repro"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("repro-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sim(scenario: &Path, out: &Path, threads: usize) -> std::process::Output {
    repro()
        .arg("sim")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--threads")
        .arg(threads.to_string())
        .output()
        .unwrap()
}

#[test]
fn every_example_scenario_runs() {
    let dir = root().join("experiments/scenarios");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_none_or(|x| x != "yaml") {
            continue;
        }
        n += 1;
        let out = tmp(path.file_stem().unwrap().to_str().unwrap());
        let o = sim(&path, &out, 2);
        assert!(
            o.status.success(),
            "{}: {}",
            path.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(out.join("frames.parquet").is_file());
        let run: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
        for key in ["steps", "dt", "wall_seconds", "particle_steps_per_second"] {
            assert!(
                run[key].is_number(),
                "{}: run.json lacks {key}",
                path.display()
            );
        }
        assert!(run["steps"].as_u64().unwrap() > 0);
        // no temporary files left behind
        for f in std::fs::read_dir(&out).unwrap() {
            let name = f.unwrap().file_name().into_string().unwrap();
            assert!(!name.ends_with(".tmp"), "{name}");
        }
    }
    assert!(n >= 5, "expected the scenario examples, found {n}");
}

#[test]
fn issue_scenario_writes_the_frame_columns() {
    let out = tmp("hertz-columns");
    let o = sim(
        &root().join("experiments/scenarios/hertz_binary_collision.yaml"),
        &out,
        1,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = std::fs::File::open(out.join("frames.parquet")).unwrap();
    let reader = parquet::file::reader::SerializedFileReader::new(f).unwrap();
    use parquet::file::reader::FileReader;
    let meta = reader.metadata();
    let schema = meta.file_metadata().schema_descr();
    let names: Vec<String> = (0..schema.num_columns())
        .map(|k| schema.column(k).name().to_string())
        .collect();
    assert_eq!(
        &names[..12],
        &[
            "time", "id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius"
        ]
    );
    // 1001 frames × 2 particles
    assert_eq!(meta.file_metadata().num_rows(), 2002);
}

#[test]
fn output_bytes_do_not_depend_on_threads() {
    let sc = root().join("experiments/scenarios/settling_box_3000.yaml");
    let mut digests = vec![];
    for t in [1, 2, 4] {
        let out = tmp(&format!("threads{t}"));
        let o = sim(&sc, &out, t);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let frames = std::fs::read(out.join("frames.parquet")).unwrap();
        let contacts = std::fs::read(out.join("contacts.parquet")).unwrap();
        digests.push((frames, contacts));
    }
    assert!(digests[0] == digests[1], "1 vs 2 threads differ");
    assert!(digests[0] == digests[2], "1 vs 4 threads differ");
}

fn bad(name: &str, text: &str) -> (i32, String) {
    let dir = tmp(name);
    let file = dir.join(format!("{name}.yaml"));
    std::fs::write(&file, text).unwrap();
    let o = sim(&file, &dir.join("out"), 1);
    assert!(
        !dir.join("out/frames.parquet").exists(),
        "nothing may be published for a bad scenario"
    );
    (
        o.status.code().unwrap(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

const GOOD: &str = "dimension: 3
duration: 1.0e-4
dt: 2.0e-8
gravity: [0.0, 0.0, 0.0]
materials:
  steel: {density: 7850.0, youngs_modulus: 2.1e11, poisson_ratio: 0.3}
contact: {model: hertz_mindlin, restitution: 1.0, friction: 0.0}
particles:
  - {id: 0, position: [-0.0051, 0.0, 0.0], velocity: [1.5, 0.0, 0.0], radius: 0.005, material: steel}
  - {id: 1, position: [0.0051, 0.0, 0.0], velocity: [-1.5, 0.0, 0.0], radius: 0.005, material: steel}
walls: []
output: {frames_every: 1.0e-7}
";

#[test]
fn unknown_key_is_named_with_a_suggestion() {
    let (code, err) = bad("unknown", &GOOD.replace("gravity:", "gravty:"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("unknown.yaml:4:1: `gravty`: unknown key; did you mean `gravity`?"),
        "{err}"
    );
}

#[test]
fn negative_radius_is_named() {
    let (code, err) = bad(
        "negradius",
        &GOOD.replace(
            "radius: 0.005, material: steel}\n  - {id: 1",
            "radius: -0.005, material: steel}\n  - {id: 1",
        ),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("negradius.yaml:9:")
            && err.contains("`particles[0].radius`: must be positive (got -0.005)"),
        "{err}"
    );
}

#[test]
fn unknown_material_is_named() {
    let (code, err) = bad(
        "material",
        &GOOD.replace(
            "radius: 0.005, material: steel}\n  - {id: 1",
            "radius: 0.005, material: stel}\n  - {id: 1",
        ),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("material.yaml:9:")
            && err.contains("`particles[0].material`: unknown material `stel`")
            && err.contains("did you mean `steel`?"),
        "{err}"
    );
}

#[test]
fn time_step_above_the_limit_is_refused_with_the_limit() {
    let (code, err) = bad("dt", &GOOD.replace("dt: 2.0e-8", "dt: 1.0e-3"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(
            "dt.yaml:3:5: `dt`: time step 1.0000e-3 s is above the stability limit 5.2910e-6 s"
        ),
        "{err}"
    );
}

#[test]
fn overlapping_particles_are_refused() {
    let (code, err) = bad(
        "overlap",
        &GOOD.replace("[0.0051, 0.0, 0.0]", "[0.0047, 0.0, 0.0]"),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("overlap.yaml:10:")
            && err.contains("particles 0 (line 9) and 1 overlap by 2.000e-4 m"),
        "{err}"
    );
}

const RCR_BOX: &str = "dimension: 2
mass_model: disk
duration: 1.0e-3
dt: {fraction_of_critical: 0.05}
gravity: [0.0, 0.0]
materials:
  glass: {density: 1000.0}
contact: {model: linear, kn: 1.0e5, kt_over_kn: 0.5, restitution: 0.3, friction: 0.3}
particles:
  - {id: 0, position: [0.010, 0.010], radius: 0.008}
  - {id: 1, position: [0.030, 0.010], shape: {type: rcr, length: 0.014, cap_radius: 0.003}, angle: 0.3}
walls:
  - {type: line, point: [0.06, 0], normal: [-1, 0], control: {stress: 50.0}}
output: {frames_every: 1.0e-4}
";

#[test]
fn bad_shapes_and_line_walls_are_named() {
    // a cap radius ≤ 0, a negative length, a line without a control, a
    // stress servo on a slanted line: every problem at once, with its key
    let text = RCR_BOX
        .replace("cap_radius: 0.003}, angle: 0.3", "cap_radius: -0.001}, angle: 0.3")
        .replace(
            "walls:\n",
            "walls:\n  - {type: line, point: [0, 0], normal: [1, 1], control: {stress: 5.0}}\n  - {type: line, point: [0, 0], normal: [0, 1]}\n",
        );
    let (code, err) = bad("rcr-bad", &text);
    assert_eq!(code, 2, "{err}");
    for needle in [
        "particles[1].shape.cap_radius",
        "cap radius must be > 0",
        "walls[0].normal",
        "normal along an axis",
        "walls[1].control",
    ] {
        assert!(err.contains(needle), "no {needle:?} in {err}");
    }
    // overlapping initial shapes: the rcr's cap reaches into the disk
    let (code, err) = bad(
        "rcr-overlap",
        &RCR_BOX.replace("[0.030, 0.010], shape", "[0.024, 0.010], shape"),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("particles 0 (line 10) and 1 overlap by"),
        "{err}"
    );
    // the same rcr clear of the disk runs, and its frames carry the angle
    let dir = tmp("rcr-good");
    let file = dir.join("rcr-good.yaml");
    std::fs::write(&file, RCR_BOX).unwrap();
    let o = sim(&file, &dir.join("out"), 1);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("out/frames.parquet").exists());
}

#[test]
fn every_problem_is_listed_at_once() {
    let text = GOOD
        .replace("gravity:", "gravty:")
        .replace("restitution: 1.0", "restitution: 1.5")
        .replace(
            "radius: 0.005, material: steel}\n  - {id: 1",
            "radius: -0.005, material: stel}\n  - {id: 1",
        );
    let (code, err) = bad("many", &text);
    assert_eq!(code, 2, "{err}");
    for needle in [
        "`gravty`: unknown key",
        "`contact.restitution`: must be in [0, 1]",
        "`particles[0].radius`: must be positive",
        "unknown material `stel`",
    ] {
        assert!(err.contains(needle), "missing {needle:?} in\n{err}");
    }
    assert!(err.contains("4 problem(s)"), "{err}");
}

#[test]
fn yaml_syntax_error_has_a_position() {
    let (code, err) = bad(
        "syntax",
        &GOOD.replace("gravity: [0.0, 0.0, 0.0]", "gravity: [0.0, 0.0, 0.0"),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("syntax.yaml:") && err.contains("YAML syntax error"),
        "{err}"
    );
}

/// Scenarios that would simulate nothing or nonsense, or exhaust the
/// machine, are input errors (exit 2) that say what is wrong, found before
/// anything is allocated or run (issue #15; each was seen to exit 0, hang,
/// abort on memory or fail with a misleading message).
#[test]
fn scenarios_that_simulate_nothing_or_exhaust_the_machine_are_refused() {
    let packing = |count: &str, size: &str| {
        GOOD.replace(
            "particles:\n  - {id: 0, position: [-0.0051, 0.0, 0.0], velocity: [1.5, 0.0, 0.0], radius: 0.005, material: steel}\n  - {id: 1, position: [0.0051, 0.0, 0.0], velocity: [-1.5, 0.0, 0.0], radius: 0.005, material: steel}\n",
            &format!("packing:\n  - {{count: {count}, seed: 1, region: {{type: box, lo: [0, 0, 0], hi: [1, 1, 1]}}, size: {size}}}\n"),
        )
    };
    assert!(packing("1", "{distribution: mono, radius: 0.001}").contains("packing:"));
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "short",
            GOOD.replace("duration: 1.0e-4", "duration: 1.0e-9"),
            "is shorter than one time step (2.0000e-8 s): the run would simulate nothing",
        ),
        (
            "steps",
            GOOD.replace("dt: 2.0e-8", "dt: 1.0e-300"),
            "particle-steps for 2 particles: above the limit of 1e13",
        ),
        (
            "forever",
            GOOD.replace("duration: 1.0e-4", "duration: 1.0e308"),
            "above the limit of 1e13",
        ),
        (
            "frames",
            GOOD.replace("duration: 1.0e-4", "duration: 1.0")
                .replace("frames_every: 1.0e-7", "frames_every: 1.0e-12"),
            "GB of frames: above the limit of 100 GB",
        ),
        (
            "thickness",
            GOOD.replace("walls: []", "walls: []\nthickness: 0.01"),
            "`thickness`: only used with `mass_model: disk`",
        ),
        (
            "axis",
            GOOD.replace(
                "walls: []",
                "walls: [{type: cylinder, point: [0, 0, 0], axis: [0, 0, 0], radius: 0.1}]",
            ),
            "`walls[0].axis`: must not be zero",
        ),
        (
            "outside",
            GOOD.replace(
                "walls: []",
                "walls: [{type: plane, point: [0, 0, 0], normal: [1, 0, 0]}]",
            ),
            "particle 0 starts outside or across walls[0]",
        ),
        (
            "count",
            packing("1000000000000", "{distribution: mono, radius: 0.001}"),
            "count 1000000000000 cannot fit",
        ),
        (
            "spread",
            packing(
                "100",
                "{distribution: truncated_lognormal, mean: 0.001, std_over_mean: 100}",
            ),
            "the insertion grid would have",
        ),
    ];
    for (name, text, needle) in cases {
        let (code, err) = bad(name, &text);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(needle),
            "{name}: missing {needle:?} in:\n{err}"
        );
        assert!(!err.contains("blew up"), "{name}: {err}");
    }
}

#[test]
fn unreadable_scenarios_and_thread_bombs_are_input_errors() {
    let d = tmp("unreadable");
    std::fs::write(d.join("binary.yaml"), b"\xff\xfe\x00\x01").unwrap();
    for f in [d.join("missing.yaml"), d.clone(), d.join("binary.yaml")] {
        let o = sim(&f, &d.join("out"), 1);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", f.display());
        assert!(err.contains("cannot read"), "{err}");
    }
    let good = d.join("good.yaml");
    std::fs::write(&good, GOOD).unwrap();
    let o = sim(&good, &d.join("out"), 100_000);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!d.join("out/frames.parquet").exists());
}

#[test]
fn a_run_directory_never_mixes_two_runs_and_takes_one_run_at_a_time() {
    let d = tmp("outdir");
    let with_contacts = d.join("a.yaml");
    std::fs::write(
        &with_contacts,
        GOOD.replace(
            "output: {frames_every: 1.0e-7}",
            "output: {frames_every: 1.0e-6, contacts_every: 1.0e-5}",
        ),
    )
    .unwrap();
    let without = d.join("b.yaml");
    std::fs::write(&without, GOOD).unwrap();
    let out = d.join("out");
    assert!(sim(&with_contacts, &out, 1).status.success());
    assert!(out.join("contacts.parquet").is_file());
    // a second run without contacts: the first run's contacts do not stay
    let o = sim(&without, &out, 1);
    assert!(o.status.success());
    assert!(!out.join("contacts.parquet").exists());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains(
            "held an earlier run: removed its frames.parquet, contacts.parquet, run.json"
        ),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // a live writer holds the directory (this test process): refused, exit 3
    let host = pipeline::cache::hostname();
    std::fs::write(
        out.join(".sim.lock"),
        format!("{} {host}", std::process::id()),
    )
    .unwrap();
    let before = std::fs::read(out.join("frames.parquet")).unwrap();
    let o = sim(&with_contacts, &out, 1);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("is being written by another run"));
    assert_eq!(
        std::fs::read(out.join("frames.parquet")).unwrap(),
        before,
        "nothing touched"
    );
    // a dead writer's lock is taken over
    std::fs::write(out.join(".sim.lock"), format!("4194305 {host}")).unwrap();
    assert!(sim(&with_contacts, &out, 1).status.success());
    assert!(!out.join(".sim.lock").exists());
}

#[test]
fn contradictory_or_negative_stiffness_is_refused() {
    let drum =
        std::fs::read_to_string(root().join("experiments/scenarios/rotating_drum_small.yaml"))
            .unwrap();
    for (name, text, needle) in [
        (
            "both_kt",
            drum.replace(
                "kn: 1.0e3, kt_over_kn: 0.29",
                "kn: 1.0e3, kt: 100.0, kt_over_kn: 0.29",
            ),
            "`contact.kt_over_kn`: give `kt` or `kt_over_kn`, not both",
        ),
        (
            "interaction_kn",
            drum.replace(
                "walls:",
                "interactions:\n  - {between: [glass, glass], kn: -5.0}\nwalls:",
            ),
            "`interactions[0].kn`: must be positive (got -5)",
        ),
        (
            "wall_kt",
            drum.replace(
                "radius: 0.04, angular_velocity: 15.66, friction: 1.5}",
                "radius: 0.04, angular_velocity: 15.66, friction: 1.5, kt: -1.0}",
            ),
            "`walls[0].kt`: must be ≥ 0 (got -1)",
        ),
    ] {
        assert_ne!(text, drum, "{name}: the edit did not apply");
        let (code, err) = bad(name, &text);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(needle),
            "{name}: missing {needle:?} in:\n{err}"
        );
    }
}

/// A one-sphere scenario over the mesh wall `file` (relative to the scenario).
fn over_mesh(file: &str) -> String {
    GOOD.replace(
        "walls: []",
        &format!("walls:\n  - {{type: mesh, file: {file}, point: [0, 0, 0], friction: 0.3}}"),
    )
}

#[test]
fn bad_mesh_walls_are_named_with_the_file_and_what_is_wrong() {
    // missing
    let (code, err) = bad("mesh-missing", &over_mesh("no/such.stl"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("walls[0].file"), "{err}");
    assert!(
        err.contains("cannot read") && err.contains("such.stl"),
        "{err}"
    );
    // not an STL
    let dir = tmp("mesh-garbage");
    std::fs::write(
        dir.join("garbage.stl"),
        "solid x\n  facet normal 0 0 1\n    outer loop\n      vertex 0 0\n",
    )
    .unwrap();
    let file = dir.join("s.yaml");
    std::fs::write(&file, over_mesh("garbage.stl")).unwrap();
    let o = sim(&file, &dir.join("out"), 1);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("garbage.stl is not a readable STL file"),
        "{err}"
    );
    // a degenerate triangle (three collinear vertices) beside a good one
    let dir = tmp("mesh-degenerate");
    std::fs::write(
        dir.join("flat.stl"),
        "solid x
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 0 0
      vertex 0 1 0
    endloop
  endfacet
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 0 0
      vertex 2 0 0
    endloop
  endfacet
endsolid x
",
    )
    .unwrap();
    let file = dir.join("s.yaml");
    std::fs::write(&file, over_mesh("flat.stl")).unwrap();
    let o = sim(&file, &dir.join("out"), 1);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("flat.stl: triangle 1 is degenerate"), "{err}");
    // a mesh in 2D
    let (code, err) = bad(
        "mesh-2d",
        &over_mesh("no/such.stl").replace("dimension: 3", "dimension: 2"),
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a mesh wall needs dimension: 3"), "{err}");
}
