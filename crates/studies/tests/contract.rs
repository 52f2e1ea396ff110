//! Adding a study through the contract: one module (`tiny` below: its
//! parameters, one result table, one stage) and one registration line. Its
//! experiment is checked at load time against the declarations (a float for
//! an integer parameter is a `file:line:col` error), it runs through the
//! local executor, and the report gives it a section from its declared
//! table with no report code of its own.

mod tiny {
    use contract::param::{float, int};
    use pipeline::{Scope, Stage, StageContext, StageError, Study};

    contract::parameters! {
        pub struct TinyParams {
            count: u64 = int(3).min(1.0).choice("how many rows"),
            speed: f64 = float(1.5).unit("m/s").min(0.0).paper("a speed"),
        }
    }

    contract::table! {
        /// One row per count.
        pub mod rows = "rows.parquet", "tiny_rows" {
            K: "k", U64, "";
            DISTANCE: "distance", F64, "m";
        }
    }

    pub static DECL: contract::StudyDecl = contract::StudyDecl {
        name: "tiny",
        title: "A tiny study",
        summary: "distances",
        params: TinyParams::DECLS,
        tables: &[rows::TABLE],
    };

    pub struct Tiny;
    struct Measure;

    impl Stage for Measure {
        fn kind(&self) -> &'static str {
            "tiny.measure"
        }
        fn code(&self) -> pipeline::Code {
            pipeline::Code::new(rows::TABLE.fingerprint(), &[])
        }
        fn scope(&self) -> Scope {
            Scope::Aggregate
        }
        fn after(&self) -> &'static [&'static str] {
            &[]
        }
        fn published(&self) -> &'static [contract::TableDecl] {
            DECL.tables
        }
        fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
            let p = TinyParams::read(ctx.params)?;
            let mut w = store::TableWriter::create(
                &ctx.out_dir.join(rows::TABLE.file),
                rows::TABLE.schema(),
                &[],
            )?;
            for k in 0..p.count {
                w.push(&[store::Cell::U64(k), store::Cell::F64(k as f64 * p.speed)])?;
            }
            w.finish()?;
            Ok(())
        }
    }

    impl Study for Tiny {
        fn decl(&self) -> &'static contract::StudyDecl {
            &DECL
        }
        fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
            vec![("measure", Box::new(Measure))]
        }
    }
}

use pipeline::{Cache, Executor, LocalExecutor, NoObserver, RunOptions};

fn workspace(name: &str, experiment: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("repro-contract-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("experiments")).unwrap();
    std::fs::write(
        d.join("pipeline.yaml"),
        "experiments: [experiments/tiny.yaml]\ndefault_profile: quick\n",
    )
    .unwrap();
    std::fs::write(d.join("experiments/tiny.yaml"), experiment).unwrap();
    d
}

#[test]
fn a_study_added_through_the_contract_is_checked_run_and_reported() {
    let mut registry = studies::registry();
    registry.push(Box::new(tiny::Tiny)); // the one registration line

    // a mistyped value fails at load time, with file:line:col and the key
    let d = workspace(
        "bad",
        "name: t\nstudy: tiny\nparameters:\n  count: 500.5\nprofiles:\n  smoke: {speed: -1.0, cuont: 2}\n",
    );
    let e = pipeline::load(&d.join("pipeline.yaml"), &registry).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("tiny.yaml:4:10: `parameters.count`: `count` is an integer parameter, got a float (500.5)"),
        "{text}"
    );
    assert!(
        text.contains("`profiles.smoke.speed`: `speed` = -1.0 is out of range"),
        "{text}"
    );
    assert!(
        text.contains(
            "`profiles.smoke.cuont`: unknown parameter of study `tiny`; did you mean `count`?"
        ),
        "{text}"
    );
    assert_eq!(e.count(), 3, "{text}");

    // a correct one runs and publishes its declared table
    let d = workspace("good", "name: t\nstudy: tiny\nparameters:\n  count: 4\n");
    let spec = pipeline::load(&d.join("pipeline.yaml"), &registry).unwrap();
    let mut holder = vec![];
    let plan = pipeline::plan(&spec, &registry, "quick", &mut holder, None);
    let cache = Cache::open(&d).unwrap();
    let s = LocalExecutor.execute(
        &plan,
        &cache,
        &d,
        &RunOptions {
            jobs: 1,
            ..Default::default()
        },
        &NoObserver,
    );
    assert_eq!((s.ran, s.failed), (1, 0));
    let t = store::read_table(&d.join("results/t/rows.parquet")).unwrap();
    assert_eq!(t.f64("distance").unwrap(), [0.0, 1.5, 3.0, 4.5]);

    // the report: a section for every registered study, the tiny one built
    // from its declared table
    let exps: Vec<Vec<String>> = registry
        .iter()
        .map(|s| {
            if s.name() == "tiny" {
                vec!["t".to_string()]
            } else {
                vec![]
            }
        })
        .collect();
    let entries: Vec<report::StudyEntry> = registry
        .iter()
        .zip(&exps)
        .map(|(s, e)| report::StudyEntry {
            decl: s.decl(),
            experiments: e,
        })
        .collect();
    let sections = report::sections(&d.join("results"), &entries);
    assert_eq!(sections.len(), registry.len());
    let tiny = sections.iter().find(|s| s.title == "A tiny study").unwrap();
    let table = tiny
        .blocks
        .iter()
        .find_map(|b| match b {
            report::Block::Table(t) => Some(t),
            _ => None,
        })
        .expect("the declared table is shown");
    assert_eq!(table.header, ["k", "distance (m)"]);
    assert_eq!(table.rows.len(), 4);
    assert!(tiny.provenance.is_some(), "its provenance is found");
    // the studies that no experiment uses say so in place
    let kiln = sections.iter().find(|s| s.id == "rotary_kiln").unwrap();
    assert!(matches!(kiln.blocks[0], report::Block::Missing { .. }));
    let _ = std::fs::remove_dir_all(&d);
}
