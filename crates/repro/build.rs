//! Build script: `REPRO_BUILD_COMMIT`, the commit this binary is built from
//! and whether tracked files differed from it (for `repro --version`).
//! Re-run when HEAD moves, the index changes or any source under `crates/`
//! changes (cargo scans directories recursively).

use std::path::PathBuf;
use std::process::Command;

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("../..");
    for p in [".git/HEAD", ".git/index", "crates", "Cargo.lock"] {
        let p = root.join(p);
        if p.exists() {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
    let git = |args: &[&str]| {
        Command::new("git")
            .arg("-C")
            .arg(&root)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let text = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(head) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            format!(
                "commit {head}, {}",
                if dirty { "dirty tree" } else { "clean" }
            )
        }
        None => "not built from a git checkout".to_string(),
    };
    println!("cargo:rustc-env=REPRO_BUILD_COMMIT={text}");
}
