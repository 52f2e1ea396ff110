//! Code fingerprints for the pipeline's cache keys.
//!
//! A fingerprint is a 128-bit hash of Rust source text with every comment
//! (line, block and doc comments) and all formatting removed, so that editing
//! a comment, a doc line or the layout changes nothing, while any change to
//! code does. Build scripts call [`emit_crate`] / [`files`] and the crates
//! expose the result as constants.

use std::path::{Path, PathBuf};

/// The token-significant text of Rust source: comments dropped, runs of
/// whitespace collapsed to one space (kept inside string and char literals).
pub fn normalize(src: &str) -> String {
    let b: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    let mut pending_space = false;
    let push = |out: &mut String, c: char, pending: &mut bool| {
        if *pending && !out.is_empty() {
            out.push(' ');
        }
        *pending = false;
        out.push(c);
    };
    while i < b.len() {
        let c = b[i];
        if c == '/' && i + 1 < b.len() && b[i + 1] == '/' {
            while i < b.len() && b[i] != '\n' {
                i += 1;
            }
            pending_space = true;
            continue;
        }
        if c == '/' && i + 1 < b.len() && b[i + 1] == '*' {
            let mut depth = 1;
            i += 2;
            while i < b.len() && depth > 0 {
                if b[i] == '/' && i + 1 < b.len() && b[i + 1] == '*' {
                    depth += 1;
                    i += 2;
                } else if b[i] == '*' && i + 1 < b.len() && b[i + 1] == '/' {
                    depth -= 1;
                    i += 2;
                } else {
                    i += 1;
                }
            }
            pending_space = true;
            continue;
        }
        if c == '"' {
            // string literal (raw strings are rare in our sources and stay intact enough)
            push(&mut out, c, &mut pending_space);
            i += 1;
            while i < b.len() {
                out.push(b[i]);
                if b[i] == '\\' && i + 1 < b.len() {
                    out.push(b[i + 1]);
                    i += 2;
                    continue;
                }
                i += 1;
                if b[i - 1] == '"' {
                    break;
                }
            }
            continue;
        }
        if c.is_whitespace() {
            pending_space = true;
            i += 1;
            continue;
        }
        push(&mut out, c, &mut pending_space);
        i += 1;
    }
    out
}

/// 128-bit FNV-1a of bytes, hex (no dependency, stable across platforms).
pub fn hash_hex(bytes: &[u8]) -> String {
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    for &b in bytes {
        h ^= b as u128;
        h = h.wrapping_mul(0x0000000001000000000000000000013B);
    }
    format!("{h:032x}")
}

/// Fingerprint of a set of source files (paths sorted, content normalized).
pub fn of_files(files: &[PathBuf]) -> String {
    let mut files = files.to_vec();
    files.sort();
    let mut all = String::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        all.push_str(&normalize(&text));
        all.push('\u{0}');
    }
    hash_hex(all.as_bytes())
}

/// Every `.rs` file under `dir`, recursively.
pub fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(rust_files(&p));
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// For a build script: set `CODE_FINGERPRINT` to the fingerprint of the
/// crate's `src/` and ask cargo to re-run when it changes.
pub fn emit_crate() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("build script")).join("src");
    println!("cargo:rerun-if-changed={}", dir.display());
    println!(
        "cargo:rustc-env=CODE_FINGERPRINT={}",
        of_files(&rust_files(&dir))
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_and_layout_do_not_count() {
        let a = "fn f(x: f64) -> f64 {\n    x * 2.0 // double\n}\n";
        let b = "/// Doubles.\nfn f(x: f64)\n  -> f64 { /* twice */ x * 2.0 }";
        assert_eq!(normalize(a), normalize(b));
        assert_eq!(
            hash_hex(normalize(a).as_bytes()),
            hash_hex(normalize(b).as_bytes())
        );
    }

    #[test]
    fn code_and_strings_count() {
        let a = "fn f(x: f64) -> f64 { x * 2.0 }";
        assert_ne!(normalize(a), normalize("fn f(x: f64) -> f64 { x * 3.0 }"));
        assert_ne!(
            normalize("let s = \"a  b\";"),
            normalize("let s = \"a b\";")
        );
        assert_eq!(
            normalize("let s = \"// not a comment\";"),
            "let s = \"// not a comment\";"
        );
    }
}
