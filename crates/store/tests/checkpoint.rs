//! A table written in parts (checkpoints at arbitrary rows, a kill after a
//! checkpoint, a stale part of an unfinished checkpoint) is published
//! byte-for-byte like the table written in one go.

use std::path::{Path, PathBuf};
use store::{Cell, ColType, TableMark, TableSchema, TableWriter, col};

fn schema() -> TableSchema {
    TableSchema {
        name: "test",
        columns: vec![
            col("t", ColType::F64, "s"),
            col("id", ColType::U64, ""),
            col("k", ColType::U32, ""),
            col("d", ColType::I64, ""),
            col("b", ColType::Bool, ""),
            col("s", ColType::Str, ""),
        ],
    }
}

fn row(i: u64) -> Vec<Cell> {
    // values with some repetition (dictionary pages) and some noise
    let x = (i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64;
    vec![
        Cell::F64(if i % 5 == 0 { f64::NAN } else { x }),
        Cell::U64(i),
        Cell::U32((i % 17) as u32),
        Cell::I64(-(i as i64) / 3),
        Cell::Bool(i % 3 == 0),
        Cell::Str(format!("r{}", i % 11)),
    ]
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("repro-store-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn meta() -> Vec<(String, String)> {
    vec![("repro.task".into(), "t/1".into())]
}

fn in_one_go(d: &Path, n: u64) -> Vec<u8> {
    let dest = d.join("one.parquet");
    let mut w = TableWriter::create(&dest, schema(), &meta()).unwrap();
    (0..n).for_each(|i| w.push(&row(i)).unwrap());
    w.finish().unwrap();
    std::fs::read(dest).unwrap()
}

#[test]
fn checkpoints_at_any_rows_give_the_same_bytes() {
    let d = dir("any");
    // more than two row groups of the writer (2^18 rows each)
    let n = 600_000;
    let whole = in_one_go(&d, n);
    for cuts in [
        vec![0],
        vec![1, 2, 3],
        vec![262_143, 262_144, 262_145],
        vec![100_000, 350_000, 599_999],
        vec![600_000],
    ] {
        let dest = d.join("parts.parquet");
        let parts = d.join(".checkpoint");
        let mut w = TableWriter::create(&dest, schema(), &meta()).unwrap();
        for i in 0..n {
            if cuts.contains(&i) {
                w.checkpoint(&parts).unwrap();
            }
            w.push(&row(i)).unwrap();
        }
        if cuts.contains(&n) {
            w.checkpoint(&parts).unwrap();
        }
        w.finish().unwrap();
        assert!(std::fs::read(&dest).unwrap() == whole, "cuts {cuts:?}");
        // the parts stay for the checkpoint's owner to remove
        let _ = std::fs::remove_dir_all(&parts);
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_writer_killed_after_a_checkpoint_resumes_to_the_same_bytes() {
    let d = dir("kill");
    let n = 300_000;
    let whole = in_one_go(&d, n);
    let dest = d.join("k.parquet");
    let parts = d.join(".checkpoint");
    let mut w = TableWriter::create(&dest, schema(), &meta()).unwrap();
    let mut mark = TableMark { parts: 0, rows: 0 };
    for i in 0..150_000 {
        if i == 40_000 || i == 120_000 {
            mark = w.checkpoint(&parts).unwrap();
        }
        w.push(&row(i)).unwrap();
    }
    assert_eq!(
        mark,
        TableMark {
            parts: 2,
            rows: 120_000
        }
    );
    // a later checkpoint closed its part but died before its mark was saved
    w.checkpoint(&parts).unwrap();
    // killed: nothing finishes, the stream since the part is lost
    std::mem::forget(w);
    let mut r = TableWriter::resume(&dest, schema(), &meta(), &parts, mark).unwrap();
    assert_eq!(r.rows(), 120_000);
    for i in 120_000..n {
        r.push(&row(i)).unwrap();
    }
    r.finish().unwrap();
    assert!(std::fs::read(&dest).unwrap() == whole);
    // a mark whose part is missing is an error, not a shorter table (the
    // parts stay until the checkpoint's owner removes them)
    assert!(parts.join("k.parquet.part00000").is_file());
    std::fs::remove_dir_all(&parts).unwrap();
    let e = TableWriter::resume(
        &dest,
        schema(),
        &meta(),
        &parts,
        TableMark { parts: 1, rows: 5 },
    )
    .err()
    .expect("missing part");
    assert!(
        e.to_string().contains("part of the checkpoint is missing"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
