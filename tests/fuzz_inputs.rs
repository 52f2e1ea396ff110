//! Property-based fuzzing of the readers of untrusted input (issue #15): the
//! scenario reader, the pipeline spec reader (with every registered study)
//! and the Parquet reader, fed mutations of the project's own example files.
//! Each must return — never panic, abort or hang — and every problem it
//! reports must name `file:line:col`. 10,000 cases per target per run
//! (`PROPTEST_CASES` overrides); the failing cases proptest finds are kept
//! below as regression tests.

use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn runner() -> proptest::test_runner::TestRunner {
    proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    })
}

/// A text mutation strategy: which seed, then 1–4 (op, position, pick).
fn mutations(seeds: usize) -> impl Strategy<Value = (usize, Vec<(u8, usize, usize)>)> {
    (
        0..seeds,
        proptest::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..5),
    )
}

fn mutated(seed: &str, ops: Vec<(u8, usize, usize)>) -> String {
    ops.into_iter().fold(seed.to_string(), |t, (op, at, pick)| {
        mutate(&t, op, at, pick)
    })
}

/// A small table written by the store, `rows` rows of a time, an id, a text
/// and a flag.
fn small_table(path: &Path, rows: u64) {
    use store::table::{Cell, ColType, TableSchema, TableWriter, col};
    let mut w = TableWriter::create(
        path,
        TableSchema {
            name: "fuzz",
            columns: vec![
                col("t", ColType::F64, "s"),
                col("id", ColType::U64, ""),
                col("name", ColType::Str, ""),
                col("ok", ColType::Bool, ""),
            ],
        },
        &[],
    )
    .unwrap();
    for k in 0..rows {
        w.push(&[
            Cell::F64(k as f64 * 0.5),
            Cell::U64(k),
            Cell::Str(format!("row{k}")),
            Cell::Bool(k % 3 == 0),
        ])
        .unwrap();
    }
    w.finish().unwrap();
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(10_000)
}

/// Values that have broken readers elsewhere: wrong types, extremes, YAML 1.1
/// booleans, null, anchors, tags, unbalanced flow collections.
const POOL: &[&str] = &[
    "-1",
    "0",
    "1e308",
    "-1e308",
    "1e-300",
    ".nan",
    ".inf",
    "nan",
    "y",
    "no",
    "on",
    "~",
    "null",
    "[]",
    "{}",
    "[1, 2",
    "{a: 1",
    "''",
    "\"\"",
    "'x'",
    "-",
    ":",
    "? x",
    "&a 1",
    "*a",
    "!!binary x",
    "18446744073709551616",
    "99999999999999999999",
    "0x10",
    "1_000",
    "true",
    "[[[[[]]]]]",
    "\t",
];

/// One mutation of a text, chosen by `op` and positioned by `at`.
fn mutate(text: &str, op: u8, at: usize, pick: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let n = lines.len().max(1);
    let k = at % n;
    let word = POOL[pick % POOL.len()];
    match op % 7 {
        // a value replaced by one of the pool
        0 => {
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            if let Some(l) = out.get_mut(k) {
                if let Some(c) = l.find(": ") {
                    l.replace_range(c + 2.., word);
                } else {
                    l.push_str(word);
                }
            }
            out.join("\n")
        }
        // a line dropped, repeated, or a pool line inserted
        1 => lines
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != k)
            .map(|(_, l)| *l)
            .collect::<Vec<_>>()
            .join("\n"),
        2 => {
            let mut out = lines.clone();
            out.insert(k, lines.get(k).copied().unwrap_or(""));
            out.join("\n")
        }
        3 => {
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            out.insert(k, format!("{}key_{pick}: {word}", " ".repeat(pick % 5)));
            out.join("\n")
        }
        // truncated anywhere (on a char boundary)
        4 => {
            let mut cut = at % (text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text[..cut].to_string()
        }
        // indentation broken
        5 => {
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            if let Some(l) = out.get_mut(k) {
                *l = format!("{}{}", " ".repeat(pick % 7), l.trim_start());
            }
            out.join("\n")
        }
        // a byte changed (as text: invalid UTF-8 is replaced)
        _ => {
            let mut b = text.as_bytes().to_vec();
            if !b.is_empty() {
                let i = at % b.len();
                b[i] = b[i].wrapping_add(1 + (pick % 200) as u8);
            }
            String::from_utf8_lossy(&b).to_string()
        }
    }
}

/// Every reported problem names the file with a line and a column.
fn names_positions(text: &str, file: &str, problems: usize) {
    let ok = |l: &str| {
        l.strip_prefix(file)
            .and_then(|r| r.strip_prefix(':'))
            .is_some_and(|r| {
                let mut it = r.splitn(3, ':');
                let (a, b) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
                !a.is_empty()
                    && a.chars().all(|c| c.is_ascii_digit())
                    && !b.is_empty()
                    && b.chars().all(|c| c.is_ascii_digit())
            })
    };
    let named = text.lines().filter(|l| ok(l)).count();
    assert!(
        named >= problems.max(1),
        "{problems} problem(s), {named} with file:line:col:\n{text}"
    );
}

fn scenario_seeds() -> Vec<String> {
    let dir = root().join("experiments/scenarios");
    // the scenario files (not the meshes/ they refer to)
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    v.sort();
    v.iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect()
}

fn check_scenario(text: &str) {
    match scenario::load_str(text, "fuzz.yaml") {
        Ok(_) => {}
        Err(scenario::ScenarioError::Invalid(p)) => {
            names_positions(&p.to_string(), "fuzz.yaml", p.len())
        }
        Err(e) => panic!("reading a scenario gave another error: {e}"),
    }
}

#[test]
fn the_scenario_reader_survives_mutated_examples() {
    let seeds = scenario_seeds();
    let mut runner = runner();
    runner
        .run(&mutations(seeds.len()), |(s, ops)| {
            let text = mutated(&seeds[s], ops);
            check_scenario(&text);
            Ok(())
        })
        .unwrap();
}

#[test]
fn the_pipeline_spec_reader_survives_mutated_experiments() {
    let studies = studies::registry();
    let dir = std::env::temp_dir().join(format!("repro-fuzz-spec-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("experiments")).unwrap();
    std::fs::write(
        dir.join("pipeline.yaml"),
        "experiments: [experiments/e.yaml]\nreport: report\n",
    )
    .unwrap();
    let seeds: Vec<String> = ["walkers.yaml", "kiln.yaml", "kiln_calibration.yaml"]
        .iter()
        .map(|f| std::fs::read_to_string(root().join("experiments").join(f)).unwrap())
        .collect();
    let file = dir.join("experiments/e.yaml");
    let shown = file.display().to_string();
    let mut runner = runner();
    runner
        .run(&mutations(seeds.len()), |(s, ops)| {
            let text = mutated(&seeds[s], ops);
            std::fs::write(&file, &text).unwrap();
            if let Err(e) = pipeline::load(&dir.join("pipeline.yaml"), &studies) {
                // every problem is the experiment's: it names that file
                names_positions(&e.to_string(), &shown, e.count());
            }
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_parquet_reader_survives_damaged_tables() {
    let dir = std::env::temp_dir().join(format!("repro-fuzz-parquet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.parquet");
    small_table(&good, 200);
    let bytes = std::fs::read(&good).unwrap();
    assert_eq!(store::read_table(&good).unwrap().rows(), 200);
    let bad = dir.join("bad.parquet");
    let mut runner = runner();
    runner
        .run(
            &(
                proptest::collection::vec((any::<usize>(), any::<u8>()), 1..9),
                any::<usize>(),
                any::<bool>(),
            ),
            |(flips, cut, truncate)| {
                let mut b = bytes.clone();
                for (at, x) in flips {
                    let i = at % b.len();
                    b[i] ^= x | 1;
                }
                if truncate {
                    b.truncate(cut % (b.len() + 1));
                }
                std::fs::write(&bad, &b).unwrap();
                // Ok (a flip in padding) or an error: never a panic
                let _ = store::read_table(&bad);
                Ok(())
            },
        )
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// Regressions of the fuzzer's finds: byte flips that make a column chunk's
/// range negative or run past the end of the file made the parquet crate
/// panic ("column start and length should not be negative"); they are now
/// caught by the range check before the reader runs. Other flips still make
/// the crate panic inside its decoders ("Decoder for dict should have been
/// set"): those panics are caught and returned as a damaged file, so no
/// damaged table aborts a run.
#[test]
fn damaged_tables_are_errors_not_aborts() {
    let dir = std::env::temp_dir().join(format!("repro-fuzz-ranges-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.parquet");
    small_table(&good, 50);
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.join("bad.parquet");
    let (mut ranges, mut panics) = (0, 0);
    // the fuzzer's mutation (1–8 byte flips), from a fixed seed
    let mut rng = dem::rng::Rng::new(17);
    for _ in 0..20_000 {
        {
            let mut b = bytes.clone();
            for _ in 0..1 + rng.next_u64() % 8 {
                let i = (rng.next_u64() % b.len() as u64) as usize;
                b[i] ^= (rng.next_u64() as u8) | 1;
            }
            std::fs::write(&bad, &b).unwrap();
            match store::read_table(&bad) {
                Err(store::StoreError::Damaged { message, .. })
                    if message.contains("claims bytes") =>
                {
                    ranges += 1
                }
                Err(store::StoreError::Damaged { .. }) => panics += 1,
                _ => {}
            }
        }
    }
    assert!(ranges > 0, "no flip reached the range check");
    eprintln!("{ranges} range-check errors, {panics} reader panics caught as damaged files");
    let _ = std::fs::remove_dir_all(&dir);
}
