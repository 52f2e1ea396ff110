//! What the top-level tests need besides Rust, provisioned on first use so
//! that `cargo test --release --workspace` passes on a fresh machine by
//! itself: a project-local Python environment `.venv-test/` with pyarrow (the
//! Parquet cross-checks), meshio (the VTK cross-check), pandas and matplotlib
//! (the Python example), and Debian's `chromium` (the report page test),
//! installed with apt-get when missing and the tests run as root. A lock file
//! keeps parallel test processes from provisioning twice.

#![allow(dead_code)] // each test binary uses part of it

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// Run `f` while holding `<root>/<name>.lock` (created exclusively; a lock
/// older than 15 minutes is a leftover of a killed run and is removed).
fn locked<T>(name: &str, f: impl FnOnce() -> T) -> T {
    let lock = root().join(format!("{name}.lock"));
    let t0 = Instant::now();
    loop {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&lock)
        {
            Ok(_) => break,
            Err(_) => {
                let stale = std::fs::metadata(&lock)
                    .and_then(|m| m.modified())
                    .is_ok_and(|t| t.elapsed().unwrap_or_default() > Duration::from_secs(900));
                if stale {
                    let _ = std::fs::remove_file(&lock);
                }
                assert!(
                    t0.elapsed() < Duration::from_secs(900),
                    "waiting for {}",
                    lock.display()
                );
                std::thread::sleep(Duration::from_millis(200));
            }
        }
    }
    let r = f();
    let _ = std::fs::remove_file(&lock);
    r
}

fn ok(cmd: &mut Command) -> bool {
    cmd.output().is_ok_and(|o| o.status.success())
}

/// What the tests' Python needs (pip names; the import names are the same).
const PYTHON_PACKAGES: [&str; 4] = ["pyarrow", "meshio", "pandas", "matplotlib"];

/// The Python interpreter of `.venv-test/`, with [`PYTHON_PACKAGES`]
/// (created, or completed, on first use).
pub fn python() -> PathBuf {
    let venv = root().join(".venv-test");
    let py = venv.join("bin/python3");
    let import = format!("import {}", PYTHON_PACKAGES.join(", "));
    let has = |py: &Path| ok(Command::new(py).args(["-c", &import]));
    if !has(&py) {
        locked(".venv-test", || {
            if !has(&py) {
                if !py.is_file() {
                    assert!(
                        ok(Command::new("python3").arg("-m").arg("venv").arg(&venv)),
                        "python3 -m venv {} failed",
                        venv.display()
                    );
                }
                let o = Command::new(&py)
                    .args([
                        "-m",
                        "pip",
                        "install",
                        "--quiet",
                        "--disable-pip-version-check",
                    ])
                    .args(PYTHON_PACKAGES)
                    .output()
                    .expect("pip");
                assert!(
                    o.status.success(),
                    "pip install {} into {} failed:\n{}",
                    PYTHON_PACKAGES.join(" "),
                    venv.display(),
                    String::from_utf8_lossy(&o.stderr)
                );
            }
        });
    }
    py
}

/// Whether `chromium` can be run, installing Debian's package first when it
/// is missing and we are root.
pub fn chromium_available() -> bool {
    let present = || ok(Command::new("chromium").arg("--version"));
    if present() {
        return true;
    }
    let root_user = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root_user {
        return false;
    }
    locked(".chromium-install", || {
        if !present() {
            let _ = Command::new("apt-get").args(["update", "-qq"]).output();
            let _ = Command::new("apt-get")
                .args(["install", "-y", "-qq", "chromium"])
                .env("DEBIAN_FRONTEND", "noninteractive")
                .output();
        }
    });
    present()
}

/// A fresh workspace in the temp directory (`repro-<name>-<pid>`) holding
/// the kiln experiment and a pipeline whose default profile is `smoke`.
pub fn kiln_smoke_workspace(name: &str) -> PathBuf {
    smoke_workspace(name, "kiln")
}

/// A temporary workspace whose pipeline runs `experiments/<experiment>.yaml`
/// of this repository on its smoke profile.
pub fn smoke_workspace(name: &str, experiment: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("repro-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("experiments")).unwrap();
    let file = format!("experiments/{experiment}.yaml");
    std::fs::copy(root().join(&file), d.join(&file)).unwrap();
    std::fs::write(
        d.join("pipeline.yaml"),
        format!("experiments: [{file}]\ndefault_profile: smoke\n"),
    )
    .unwrap();
    d
}
