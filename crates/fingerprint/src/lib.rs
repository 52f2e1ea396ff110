//! Code fingerprints for the pipeline's cache keys.
//!
//! A stage's code is identified by two things, both computed at build time:
//! - the **source fingerprint**: a 128-bit hash of the Rust token stream of
//!   the files that implement it, with every comment, doc comment and all
//!   formatting removed, so that editing a comment, a doc line or the layout
//!   changes nothing while any change to code does;
//! - the **linked crates**: the compiler version and the locked version (from
//!   `Cargo.lock`) of every registry crate its code links, so that a
//!   `cargo update` of a numerical dependency or a new `rustc` is a code
//!   change for exactly the stages that use them.
//!
//! Build scripts call [`emit_crate`] (or [`files`]/[`linked_crates`]) and the
//! crates expose the results as constants (`CODE_FINGERPRINT`, `CODE_LINKED`).

use proc_macro2::{Delimiter, TokenStream, TokenTree};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The token-significant text of Rust source: the tokens as rustc's lexer
/// sees them (through `proc-macro2`), one space apart, with comments dropped
/// and doc comments (which the lexer turns into `#[doc = "…"]` attributes)
/// dropped as well. Literals keep their exact text (raw strings, byte
/// strings, escapes). Text that does not lex (unbalanced delimiters) is
/// returned as it is, so any change to it counts.
pub fn normalize(src: &str) -> String {
    match TokenStream::from_str(src) {
        Ok(ts) => {
            let mut out = String::with_capacity(src.len());
            write_tokens(ts, &mut out);
            out
        }
        Err(_) => src.to_string(),
    }
}

fn write_tokens(ts: TokenStream, out: &mut String) {
    let mut glue = false;
    write_stream(ts, out, &mut glue);
}

/// Tokens one space apart, except after joint punctuation (`::`, `->`, the
/// `'` of a lifetime), which stays joined to what follows.
fn write_stream(ts: TokenStream, out: &mut String, glue: &mut bool) {
    let tokens: Vec<TokenTree> = ts.into_iter().collect();
    let mut i = 0;
    while i < tokens.len() {
        if let Some(n) = doc_attribute_len(&tokens[i..]) {
            i += n;
            continue;
        }
        if !out.is_empty() && !*glue {
            out.push(' ');
        }
        *glue = false;
        match &tokens[i] {
            TokenTree::Group(g) => {
                let (open, close) = match g.delimiter() {
                    Delimiter::Parenthesis => ("(", ")"),
                    Delimiter::Brace => ("{", "}"),
                    Delimiter::Bracket => ("[", "]"),
                    Delimiter::None => ("", ""),
                };
                out.push_str(open);
                write_stream(g.stream(), out, glue);
                out.push(' ');
                *glue = false;
                out.push_str(close);
            }
            TokenTree::Punct(p) => {
                out.push(p.as_char());
                *glue = p.spacing() == proc_macro2::Spacing::Joint;
            }
            t => out.push_str(&t.to_string()),
        }
        i += 1;
    }
}

/// Length of a doc attribute (`# [doc …]` or `# ! [doc …]`) at the start of
/// `t`, if there is one.
fn doc_attribute_len(t: &[TokenTree]) -> Option<usize> {
    let TokenTree::Punct(p) = t.first()? else {
        return None;
    };
    if p.as_char() != '#' {
        return None;
    }
    let mut j = 1;
    if let Some(TokenTree::Punct(b)) = t.get(1)
        && b.as_char() == '!'
    {
        j = 2;
    }
    let TokenTree::Group(g) = t.get(j)? else {
        return None;
    };
    if g.delimiter() != Delimiter::Bracket {
        return None;
    }
    match g.stream().into_iter().next() {
        Some(TokenTree::Ident(id)) if id == "doc" => Some(j + 1),
        _ => None,
    }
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

/// The registry crates in a `cargo tree --prefix depth --format {p}
/// --no-dedupe -e normal` listing, with their versions: each line is a depth
/// followed by `name vVERSION`, then ` (proc-macro)` and, for workspace
/// (path) crates, ` (/path)`. With `through_workspace`, everything below the
/// root counts; without, the subtrees of workspace crates are left out (for a
/// crate whose stages name the workspace crates they call on their own).
/// A crate present at two versions is listed with both.
pub fn linked_crates(tree: &str, through_workspace: bool) -> BTreeMap<String, String> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    // depth of the workspace crate whose subtree is being skipped
    let mut skip_below: Option<usize> = None;
    for line in tree.lines() {
        let digits = line.chars().take_while(|c| c.is_ascii_digit()).count();
        let Ok(depth) = line[..digits].parse::<usize>() else {
            continue;
        };
        if let Some(d) = skip_below {
            if depth > d {
                continue;
            }
            skip_below = None;
        }
        let mut words = line[digits..].split_whitespace();
        let (Some(name), Some(version)) = (words.next(), words.next()) else {
            continue;
        };
        if depth == 0 {
            continue;
        }
        // a path crate is printed with its directory: ` (/…)` (or ` (C:\…)`)
        let is_path = line.contains(" (/") || line.contains(":\\");
        if is_path {
            if !through_workspace {
                skip_below = Some(depth);
            }
            continue;
        }
        out.entry(name.to_string())
            .or_default()
            .insert(version.trim_start_matches('v').to_string());
    }
    out.into_iter()
        .map(|(k, v)| (k, v.into_iter().collect::<Vec<_>>().join(", ")))
        .collect()
}

/// The `CODE_LINKED` text: `rustc <version>` and one `<crate> <version>`
/// line per linked crate.
pub fn linked_text(rustc: &str, crates: &BTreeMap<String, String>) -> String {
    let mut s = format!("rustc {rustc}");
    for (k, v) in crates {
        s.push_str(&format!("\n{k} {v}"));
    }
    s
}

/// Parse a `CODE_LINKED` text (lines, or `;`-separated as the build
/// scripts' environment variable carries it) back into (name, version) pairs.
pub fn parse_linked(text: &str) -> BTreeMap<String, String> {
    text.split(['\n', ';'])
        .filter_map(|l| {
            let (k, v) = l.split_once(' ')?;
            Some((k.to_string(), v.to_string()))
        })
        .collect()
}

/// For a build script: the version of the compiler that builds this crate
/// (`rustc -V` without the leading `rustc `).
pub fn rustc_version() -> String {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    std::process::Command::new(rustc)
        .arg("-V")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().trim_start_matches("rustc ").to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// For a build script: set `CODE_LINKED` (see [`linked_text`]) for this
/// crate, from `cargo tree` of this crate for the target being built (normal
/// dependencies only: dev- and build-dependencies are not linked into its
/// code; features and platform as resolved for this target), and ask cargo to
/// re-run when `Cargo.lock` changes.
pub fn emit_linked(through_workspace: bool) {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("build script"));
    let name = std::env::var("CARGO_PKG_NAME").expect("build script");
    if let Some(lock) = dir
        .ancestors()
        .map(|d| d.join("Cargo.lock"))
        .find(|p| p.is_file())
    {
        println!("cargo:rerun-if-changed={}", lock.display());
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = std::process::Command::new(cargo);
    cmd.current_dir(&dir).args([
        "tree",
        "--frozen",
        "-e",
        "normal",
        "--prefix",
        "depth",
        "--format",
        "{p}",
        "--no-dedupe",
        "-p",
        &name,
    ]);
    if let Ok(target) = std::env::var("TARGET") {
        cmd.args(["--target", &target]);
    }
    let o = cmd.output().expect("cargo tree");
    assert!(
        o.status.success(),
        "cargo tree -p {name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let crates = linked_crates(&String::from_utf8_lossy(&o.stdout), through_workspace);
    // an environment variable is one line: the lines are joined by `;`
    println!(
        "cargo:rustc-env=CODE_LINKED={}",
        linked_text(&rustc_version(), &crates).replace('\n', ";")
    );
}

/// For a build script: set `CODE_FINGERPRINT` to the fingerprint of the
/// crate's `src/` and `CODE_LINKED` to what it links (through workspace
/// crates), and ask cargo to re-run when either changes.
pub fn emit_crate() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("build script")).join("src");
    println!("cargo:rerun-if-changed={}", dir.display());
    println!(
        "cargo:rustc-env=CODE_FINGERPRINT={}",
        of_files(&rust_files(&dir))
    );
    emit_linked(true);
}

#[cfg(test)]
mod tests;
