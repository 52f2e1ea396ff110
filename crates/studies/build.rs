//! Per-file code fingerprints of this crate, so that each stage's cache key
//! covers exactly the modules that implement it, and the crates it links.
use std::path::PathBuf;

fn main() {
    let src = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("src");
    println!("cargo:rerun-if-changed={}", src.display());
    let mut out = String::from(
        "/// (path under src/, fingerprint) of every source file.\npub const FILES: &[(&str, &str)] = &[\n",
    );
    for f in fingerprint::rust_files(&src) {
        let rel = f
            .strip_prefix(&src)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        out.push_str(&format!(
            "    (\"{rel}\", \"{}\"),\n",
            fingerprint::of_files(&[f.clone()])
        ));
    }
    out.push_str("];\n");
    let dest = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("fingerprints.rs");
    std::fs::write(dest, out).unwrap();
    // what this crate links itself; the workspace crates a stage calls bring
    // their own lists (`crate_code!`)
    fingerprint::emit_linked(false);
}
