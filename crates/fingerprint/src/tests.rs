use super::*;

fn fp(s: &str) -> String {
    hash_hex(normalize(s).as_bytes())
}

#[test]
fn comments_and_layout_do_not_count() {
    let a = "fn f(x: f64) -> f64 {\n    x * 2.0 // double\n}\n";
    let b = "/// Doubles.\nfn f(x: f64)\n  -> f64 { /* twice */ x * 2.0 }";
    assert_eq!(normalize(a), normalize(b));
    assert_eq!(fp(a), fp(b));
}

#[test]
fn code_and_strings_count() {
    let a = "fn f(x: f64) -> f64 { x * 2.0 }";
    assert_ne!(fp(a), fp("fn f(x: f64) -> f64 { x * 3.0 }"));
    assert_ne!(fp("let s = \"a  b\";"), fp("let s = \"a b\";"));
    assert_eq!(
        normalize("let s = \"// not a comment\";"),
        "let s = \"// not a comment\" ;"
    );
}

#[test]
fn raw_strings_keep_quotes_hashes_and_slashes() {
    // a raw string holding `"#`, `//` and `/*`: all of it is the literal
    let a = r####"let s = r##"a "# // b /* c"##; // real comment"####;
    let b = r####"let s = r##"a "# // b /* c"##;"####;
    assert_eq!(fp(a), fp(b));
    assert!(normalize(a).contains(r###"r##"a "# // b /* c"##"###));
    // an edit inside the raw string is a code change
    let c = r####"let s = r##"a "# // B /* c"##;"####;
    assert_ne!(fp(b), fp(c));
}

#[test]
fn nested_block_comments_are_one_comment() {
    let a = "let x = 1; /* outer /* inner */ still comment */ let y = 2;";
    let b = "let x = 1; let y = 2;";
    assert_eq!(fp(a), fp(b));
    // without nesting, `still comment */` would be code
    assert_ne!(fp(a), fp("let x = 1; still comment */ let y = 2;"));
}

#[test]
fn doc_comments_of_every_kind_do_not_count() {
    let plain = "fn f() {}\nstruct S;";
    let documented = "//! Module doc.\n/** Block doc. */\nfn f() {}\n/// Line doc.\n#[doc = \"explicit\"]\nstruct S;";
    assert_eq!(normalize(plain), normalize(documented));
    // other attributes are code
    assert_ne!(fp(plain), fp("fn f() {}\n#[derive(Debug)]\nstruct S;"));
    assert_ne!(fp(plain), fp("#![allow(dead_code)]\nfn f() {}\nstruct S;"));
}

#[test]
fn byte_strings_and_escapes_are_literals() {
    assert_ne!(fp("let b = b\"a\\\"b\";"), fp("let b = b\"a\\\"c\";"));
    // an escaped quote does not end the string: the `//` is inside it
    let a = "let b = b\"x\\\" // y\"; let z = 1;";
    assert!(normalize(a).contains("let z = 1"), "{}", normalize(a));
    assert_ne!(fp("let c = br\"a\";"), fp("let c = br\"b\";"));
}

#[test]
fn lifetimes_and_char_literals_are_told_apart() {
    // `'a'` is a char; `'a` a lifetime: a quote in a char literal starts nothing
    let a = "fn f<'a>(x: &'a str) -> char { '\"' } // \"\nfn g() {}";
    let n = normalize(a);
    assert!(n.contains("'a"), "{n}");
    assert!(
        n.contains("fn g"),
        "the comment after the char must end there: {n}"
    );
    assert_eq!(
        fp(a),
        fp("fn f<'a>(x: &'a str) -> char { '\"' }\nfn g() {}")
    );
    assert_ne!(fp("let c = 'a';"), fp("let c = 'b';"));
    assert_ne!(fp("fn f<'a>(x: &'a u8) {}"), fp("fn f<'b>(x: &'b u8) {}"));
}

#[test]
fn joint_punctuation_stays_joined() {
    let n = normalize("a::b -> c");
    assert_eq!(n, "a :: b -> c");
    // `a : : b` is not `a::b`
    assert_ne!(fp("x: ::y"), fp("x:: y"));
}

#[test]
fn text_that_does_not_lex_still_counts() {
    assert_ne!(fp("fn f( {"), fp("fn f( { "));
}

/// `cargo tree -p analysis -e normal --prefix depth --format {p} --no-dedupe`
/// of a small workspace: argmin (registry) and store (path) below analysis.
const TREE: &str = "0analysis v0.1.0 (/w/crates/analysis)
1argmin v0.11.0
2num-traits v0.2.19
3libm v0.2.16
2rand v0.9.2
2paste v1.0.15 (proc-macro)
1store v0.1.0 (/w/crates/store)
2parquet v60.2.0
3rand v0.8.5
3num-traits v0.2.19
3libm v0.2.16
1thiserror v2.0.21
";

#[test]
fn linked_crates_are_the_registry_crates_of_the_tree() {
    let through = linked_crates(TREE, true);
    let v: Vec<(&str, &str)> = through
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    // two versions are both named; proc macros count; workspace crates are
    // not listed themselves
    assert_eq!(
        v,
        [
            ("argmin", "0.11.0"),
            ("libm", "0.2.16"),
            ("num-traits", "0.2.19"),
            ("parquet", "60.2.0"),
            ("paste", "1.0.15"),
            ("rand", "0.8.5, 0.9.2"),
            ("thiserror", "2.0.21"),
        ]
    );
    // without going through workspace crates, store's subtree is left out
    // (its crates come with store's own list), but what analysis reaches on
    // its own stays
    let own = linked_crates(TREE, false);
    assert_eq!(
        own.keys().map(|k| k.as_str()).collect::<Vec<_>>(),
        ["argmin", "libm", "num-traits", "paste", "rand", "thiserror"]
    );
    assert_eq!(own["rand"], "0.9.2");
}

#[test]
fn a_version_bump_changes_the_linked_text_and_parses_back() {
    let a = linked_crates(TREE, true);
    let b = linked_crates(&TREE.replace("argmin v0.11.0", "argmin v0.11.1"), true);
    assert_eq!(b["argmin"], "0.11.1");
    let (ta, tb) = (linked_text("1.95.0", &a), linked_text("1.95.0", &b));
    assert_ne!(ta, tb);
    let mut expect = a.clone();
    expect.insert("rustc".into(), "1.95.0".into());
    assert_eq!(parse_linked(&ta.replace('\n', ";")), expect);
    assert_eq!(parse_linked(&ta), expect);
}
