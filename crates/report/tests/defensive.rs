//! The report reads `results/` defensively (issue #15): a FIFO or a device
//! in place of a table or of its provenance must not hang it, a dangling
//! link is named as one, and a table with the wrong columns is "not
//! available" with the columns it has and those expected, not a page of NaN.

use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

static WALKERS: contract::StudyDecl = contract::StudyDecl {
    name: "random_walkers",
    title: "Random walkers",
    summary: "walkers",
    params: &[],
    tables: contract::walkers::PUBLISHED,
};

/// The reasons the walkers section gives for what it cannot show, within
/// ten seconds (a hang fails the test instead of stopping it).
fn missing_reasons(results: &Path) -> Vec<String> {
    let results = results.to_path_buf();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let exps = vec!["w".to_string()];
        let entries = [report::StudyEntry {
            decl: &WALKERS,
            experiments: &exps,
        }];
        let sections = report::sections(&results, &entries);
        let reasons: Vec<String> = sections
            .iter()
            .flat_map(|s| s.blocks.iter())
            .filter_map(|b| match b {
                report::Block::Missing { reason, .. } => Some(reason.clone()),
                _ => None,
            })
            .collect();
        let _ = tx.send(reasons);
    });
    rx.recv_timeout(Duration::from_secs(10))
        .expect("the report hung reading results/")
}

fn fresh(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("repro-defensive-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("results/w")).unwrap();
    d
}

fn mkfifo(p: &Path) {
    let ok = std::process::Command::new("mkfifo")
        .arg(p)
        .status()
        .unwrap()
        .success();
    assert!(ok, "mkfifo {}", p.display());
}

#[test]
fn a_fifo_table_or_provenance_does_not_hang_the_report() {
    let d = fresh("fifo");
    mkfifo(&d.join("results/w/summary.parquet"));
    mkfifo(&d.join("results/w/summary.parquet.provenance.json"));
    let reasons = missing_reasons(&d.join("results"));
    assert!(
        reasons
            .iter()
            .any(|r| r.contains("results/w/summary.parquet is not a regular file")),
        "{reasons:?}"
    );
}

#[test]
fn a_dangling_link_is_named() {
    let d = fresh("link");
    std::os::unix::fs::symlink(
        "/nonexistent/summary.parquet",
        d.join("results/w/summary.parquet"),
    )
    .unwrap();
    let reasons = missing_reasons(&d.join("results"));
    assert!(
        reasons
            .iter()
            .any(|r| r.contains("is a dangling symbolic link (to /nonexistent/summary.parquet)")),
        "{reasons:?}"
    );
}

#[test]
fn a_table_with_the_wrong_columns_is_not_available_with_both_column_lists() {
    use store::table::{Cell, ColType, TableSchema, TableWriter, col};
    let d = fresh("schema");
    let mut w = TableWriter::create(
        &d.join("results/w/summary.parquet"),
        TableSchema {
            name: "walkers_summary",
            columns: vec![
                col("D_true", ColType::F64, "m^2/s"),
                col("other", ColType::U64, ""),
            ],
        },
        &[],
    )
    .unwrap();
    w.push(&[Cell::F64(1e-3), Cell::U64(1)]).unwrap();
    w.finish().unwrap();
    let reasons = missing_reasons(&d.join("results"));
    let r = reasons
        .iter()
        .find(|r| r.contains("has columns"))
        .unwrap_or_else(|| panic!("{reasons:?}"));
    assert!(
        r.contains("results/w/summary.parquet has columns D_true, other; expected "),
        "{r}"
    );
    assert!(r.contains("(missing or of another type: "), "{r}");
}

#[test]
fn results_without_provenance_keep_the_cautious_banner() {
    use store::table::TableWriter;
    let d = fresh("noprov");
    let decl = &contract::walkers::summary::TABLE;
    let mut w =
        TableWriter::create(&d.join("results/w/summary.parquet"), decl.schema(), &[]).unwrap();
    let row: Vec<store::Cell> = decl
        .columns
        .iter()
        .map(|c| match c.ty {
            store::ColType::F64 => store::Cell::F64(1e-3),
            store::ColType::I64 => store::Cell::I64(1),
            store::ColType::U64 => store::Cell::U64(1),
            store::ColType::U32 => store::Cell::U32(1),
            store::ColType::Bool => store::Cell::Bool(true),
            store::ColType::Str => store::Cell::Str("w/x".into()),
        })
        .collect();
    w.push(&row).unwrap();
    w.finish().unwrap();
    // a provenance file that is not JSON
    std::fs::write(
        d.join("results/w/summary.parquet.provenance.json"),
        "{broken",
    )
    .unwrap();
    let exps = vec!["w".to_string()];
    let entries = [report::StudyEntry {
        decl: &WALKERS,
        experiments: &exps,
    }];
    report::render(&d.join("results"), &entries, &d.join("report")).unwrap();
    let md = std::fs::read_to_string(d.join("report/README.md")).unwrap();
    assert!(md.contains(report::UNKNOWN_PROVENANCE), "{md}");
}
