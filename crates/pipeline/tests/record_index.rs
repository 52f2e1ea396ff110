//! The record index (`.repro/index/records`): written by a run that found
//! the store quiet and changed nothing, read by the runs after it, and never
//! trusted once a record or an object was added, replaced or removed.

use pipeline::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, SystemTime};

static RUNS: AtomicUsize = AtomicUsize::new(0);

struct Step;
impl Stage for Step {
    fn kind(&self) -> &'static str {
        "index_test.step"
    }
    fn code(&self) -> Code {
        Code::new("v1".into(), &["rustc 1.95.0 (59807616e 2026-04-14)"])
    }
    fn scope(&self) -> Scope {
        Scope::PerPoint
    }
    fn after(&self) -> &'static [&'static str] {
        &[]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        RUNS.fetch_add(1, Ordering::SeqCst);
        let x = ctx.params.get("x").and_then(|p| p.as_f64()).unwrap_or(0.0);
        std::fs::write(ctx.out_dir.join("out.txt"), format!("x={x}"))?;
        Ok(())
    }
}

contract::parameters! {
    struct P {
        x: i64 = contract::param::int(0).choice("the grid variable"),
    }
}

static DECL: contract::StudyDecl = contract::StudyDecl {
    name: "index_test",
    title: "index test",
    summary: "index test",
    params: P::DECLS,
    tables: &[],
};

struct S;
impl Study for S {
    fn decl(&self) -> &'static contract::StudyDecl {
        &DECL
    }
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
        vec![("step", Box::new(Step))]
    }
}

/// (ran, cached) of a run, and the runs the stage saw.
fn run(file: &std::path::Path) -> (usize, usize, usize) {
    let before = RUNS.load(Ordering::SeqCst);
    let studies: Vec<Box<dyn Study>> = vec![Box::new(S)];
    let spec = pipeline::load(file, &studies).unwrap();
    let mut holder = vec![];
    let plan = pipeline::plan(&spec, &studies, "quick", &mut holder, None);
    let cache = Cache::open(&spec.root).unwrap();
    let s = LocalExecutor.execute(
        &plan,
        &cache,
        &spec.root,
        &RunOptions {
            jobs: 2,
            ..Default::default()
        },
        &NoObserver,
    );
    assert_eq!(s.failed, 0);
    (s.ran, s.cached, RUNS.load(Ordering::SeqCst) - before)
}

/// Set back the times of the store's directories, as if it had been left
/// alone for an hour (instead of waiting [`pipeline::cache::QUIET`]).
fn age(store: &std::path::Path) {
    let old = SystemTime::now() - Duration::from_secs(3600);
    let mut dirs = vec![store.join("tasks"), store.join("objects")];
    for e in std::fs::read_dir(store.join("objects")).unwrap().flatten() {
        dirs.push(e.path());
    }
    for d in dirs {
        std::fs::File::open(&d)
            .unwrap()
            .set_times(std::fs::FileTimes::new().set_modified(old))
            .unwrap();
    }
}

#[test]
fn the_index_serves_quiet_stores_and_is_dropped_by_any_change() {
    let dir = std::env::temp_dir().join(format!("repro-index-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("experiments")).unwrap();
    let file = dir.join("pipeline.yaml");
    std::fs::write(
        &file,
        "experiments: [experiments/e.yaml]\ndefault_profile: quick\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("experiments/e.yaml"),
        "name: e\nstudy: index_test\ngrid:\n  cartesian:\n    x: [1, 2, 3]\n",
    )
    .unwrap();
    let store = dir.join(".repro");
    let index = store.join("index/records");

    assert_eq!(run(&file), (3, 0, 3));
    // the store changed while the run had it open: no index
    assert!(!index.exists());
    // just written, not quiet yet: still none
    assert_eq!(run(&file), (0, 3, 0));
    assert!(!index.exists());
    age(&store);
    assert_eq!(run(&file), (0, 3, 0));
    let text = std::fs::read_to_string(&index).unwrap();
    assert_eq!(text.lines().count(), 2 + 3, "{text}");

    // the index alone answers: a record file it covers is not read (here:
    // made unreadable without touching the directory's time)
    let records: Vec<_> = std::fs::read_dir(store.join("tasks"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    std::fs::write(&records[0], "not json").unwrap();
    assert_eq!(run(&file), (0, 3, 0));

    // a record removed: the index is not trusted, the task runs again
    std::fs::remove_file(&records[0]).unwrap();
    assert_eq!(run(&file), (1, 2, 1));

    // an object removed (a damaged store): not trusted either
    age(&store);
    assert_eq!(run(&file), (0, 3, 0));
    let shard = std::fs::read_dir(store.join("objects"))
        .unwrap()
        .flatten()
        .next()
        .unwrap()
        .path();
    let object = std::fs::read_dir(&shard)
        .unwrap()
        .flatten()
        .next()
        .unwrap()
        .path();
    std::fs::remove_file(&object).unwrap();
    assert_eq!(run(&file), (1, 2, 1));

    // a damaged index is ignored, never half-read
    age(&store);
    assert_eq!(run(&file), (0, 3, 0));
    let good = std::fs::read_to_string(&index).unwrap();
    std::fs::write(&index, good.replace('=', " ")).unwrap();
    std::fs::write(&records_of(&store)[1], "not json").unwrap();
    // (the corrupt record is read: the task runs again and rewrites it)
    assert_eq!(run(&file), (1, 2, 1));
    let _ = std::fs::remove_dir_all(&dir);
}

fn records_of(store: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(store.join("tasks"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}
