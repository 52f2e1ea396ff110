//! Cache behaviour with fake stages: code fingerprints invalidate exactly the
//! stage and its dependants, identical upstream bytes stop the invalidation
//! (early cutoff), failures stay isolated, and cycles are reported.

use pipeline::*;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

static CODE: Mutex<[&str; 3]> = Mutex::new(["a1", "b1", "c1"]);
/// What each stage links (a build script's `CODE_LINKED` text).
static LINKED: Mutex<[&str; 3]> = Mutex::new([
    "rustc 1.95.0 (59807616e 2026-04-14);nalgebra 0.34.2",
    "rustc 1.95.0 (59807616e 2026-04-14);argmin 0.11.0;num-traits 0.2.19",
    "rustc 1.95.0 (59807616e 2026-04-14)",
]);
/// What stage `a` writes besides its parameter (changing it changes a's bytes).
static A_SALT: Mutex<&str> = Mutex::new("x");
static RUNS: [AtomicUsize; 3] = [
    AtomicUsize::new(0),
    AtomicUsize::new(0),
    AtomicUsize::new(0),
];
static FAIL_AT: Mutex<Option<i64>> = Mutex::new(None);

struct Fake {
    idx: usize,
    kind: &'static str,
    scope: Scope,
    after: &'static [&'static str],
}

impl Stage for Fake {
    fn kind(&self) -> &'static str {
        self.kind
    }
    fn code(&self) -> Code {
        Code::new(
            CODE.lock().unwrap()[self.idx].to_string(),
            &[LINKED.lock().unwrap()[self.idx]],
        )
    }
    fn scope(&self) -> Scope {
        self.scope
    }
    fn after(&self) -> &'static [&'static str] {
        self.after
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        RUNS[self.idx].fetch_add(1, Ordering::SeqCst);
        let x = ctx.params.get("x").and_then(|p| p.as_f64()).unwrap_or(0.0) as i64;
        if self.idx == 1 && *FAIL_AT.lock().unwrap() == Some(x) {
            return Err(StageError::Failed(format!("injected failure at x={x}")));
        }
        let mut text = format!("{} x={x}", self.kind);
        if self.idx == 0 {
            // a's bytes do not depend on its code (to test early cutoff), only on the salt
            text.push_str(&A_SALT.lock().unwrap());
        } else {
            text.push_str(&format!("{:?}", self.code()));
        }
        for i in ctx.inputs {
            text.push_str(&std::fs::read_to_string(&i.path)?);
        }
        std::fs::write(ctx.out_dir.join("out.txt"), text)?;
        Ok(())
    }
}

contract::parameters! {
    struct FakeParams {
        x: i64 = contract::param::int(0).choice("the grid variable"),
        label: String = contract::param::string("a").choice("a text parameter"),
    }
}

static FAKE: contract::StudyDecl = contract::StudyDecl {
    name: "fake",
    title: "fake",
    summary: "fake",
    params: FakeParams::DECLS,
    tables: &[],
};

struct FakeStudy;
impl Study for FakeStudy {
    fn decl(&self) -> &'static contract::StudyDecl {
        &FAKE
    }
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
        vec![
            (
                "a",
                Box::new(Fake {
                    idx: 0,
                    kind: "fake.a",
                    scope: Scope::PerPoint,
                    after: &[],
                }),
            ),
            (
                "b",
                Box::new(Fake {
                    idx: 1,
                    kind: "fake.b",
                    scope: Scope::PerPoint,
                    after: &["a"],
                }),
            ),
            (
                "c",
                Box::new(Fake {
                    idx: 2,
                    kind: "fake.c",
                    scope: Scope::Aggregate,
                    after: &["b"],
                }),
            ),
        ]
    }
}

fn setup(dir: &std::path::Path, xs: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir.join("experiments")).unwrap();
    std::fs::write(
        dir.join("pipeline.yaml"),
        "experiments: [experiments/e.yaml]\ndefault_profile: quick\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("experiments/e.yaml"),
        format!("name: e\nstudy: fake\nparameters:\n  x: 0\ngrid:\n  cartesian:\n    x: [{xs}]\n"),
    )
    .unwrap();
    dir.join("pipeline.yaml")
}

fn run(file: &std::path::Path, keep_going: bool) -> (RunSummary, [usize; 3]) {
    let before: Vec<usize> = RUNS.iter().map(|r| r.load(Ordering::SeqCst)).collect();
    let studies: Vec<Box<dyn Study>> = vec![Box::new(FakeStudy)];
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
            keep_going,
            ..Default::default()
        },
        &NoObserver,
    );
    let after: Vec<usize> = RUNS.iter().map(|r| r.load(Ordering::SeqCst)).collect();
    (
        s,
        [
            after[0] - before[0],
            after[1] - before[1],
            after[2] - before[2],
        ],
    )
}

fn statuses(file: &std::path::Path) -> Vec<TaskStatus> {
    let studies: Vec<Box<dyn Study>> = vec![Box::new(FakeStudy)];
    let spec = pipeline::load(file, &studies).unwrap();
    let mut holder = vec![];
    let plan = pipeline::plan(&spec, &studies, "quick", &mut holder, None);
    pipeline::status(&plan, &Cache::open(&spec.root).unwrap())
}

// one test: the fake stages share global state, so the steps run in order
#[test]
fn invalidation_early_cutoff_grid_growth_and_failures() {
    let dir = std::env::temp_dir().join(format!("repro-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let file = setup(&dir, "1, 2, 3");

    let (s, n) = run(&file, false);
    assert_eq!((s.ran, s.cached, s.failed), (7, 0, 0));
    assert_eq!(n, [3, 3, 1]);

    // second run: everything cached
    let (s, n) = run(&file, false);
    assert_eq!((s.ran, s.cached), (0, 7));
    assert_eq!(n, [0, 0, 0]);
    assert!(statuses(&file).iter().all(|t| t.state == State::Fresh));

    // analysis code (stage b) changed: b and c re-run, a does not
    CODE.lock().unwrap()[1] = "b2";
    let st = statuses(&file);
    let b = st.iter().find(|t| t.id == "e/x=1/b").unwrap();
    assert_eq!(b.state, State::Stale);
    assert!(b.reason.contains("code changed"), "{}", b.reason);
    let (_, n) = run(&file, false);
    assert_eq!(n, [0, 3, 1]);

    // engine code (stage a) changed but its output bytes are identical:
    // a re-runs, b and c stay cached (early cutoff)
    CODE.lock().unwrap()[0] = "a2";
    let (_, n) = run(&file, false);
    assert_eq!(n, [3, 0, 0]);

    // a changed and its output differs: everything downstream re-runs
    CODE.lock().unwrap()[0] = "a3";
    *A_SALT.lock().unwrap() = "y";
    let (_, n) = run(&file, false);
    assert_eq!(n, [3, 3, 1]);

    // `cargo update` of a crate only b links: b and what reads it re-run,
    // and the reason names the crate and both versions
    LINKED.lock().unwrap()[1] =
        "rustc 1.95.0 (59807616e 2026-04-14);argmin 0.11.1;num-traits 0.2.19";
    let st = statuses(&file);
    let b = st.iter().find(|t| t.id == "e/x=2/b").unwrap();
    assert_eq!(b.state, State::Stale);
    assert!(b.reason.contains("argmin 0.11.0 -> 0.11.1"), "{}", b.reason);
    assert!(!b.reason.contains("code changed"), "{}", b.reason);
    let a = st.iter().find(|t| t.id == "e/x=2/a").unwrap();
    assert_eq!(a.state, State::Fresh, "a does not link argmin");
    let (_, n) = run(&file, false);
    assert_eq!(n, [0, 3, 1]);

    // a new compiler is a code change for every stage
    for l in LINKED.lock().unwrap().iter_mut() {
        *l = Box::leak(
            l.replace(
                "1.95.0 (59807616e 2026-04-14)",
                "1.96.0 (0123456789 2026-05-28)",
            )
            .into_boxed_str(),
        );
    }
    let st = statuses(&file);
    assert!(st.iter().all(|t| t.state == State::Stale));
    let a = st.iter().find(|t| t.id == "e/x=1/a").unwrap();
    assert!(
        a.reason
            .contains("rustc 1.95.0 (59807616e 2026-04-14) -> 1.96.0 (0123456789 2026-05-28)"),
        "{}",
        a.reason
    );
    let (_, n) = run(&file, false);
    assert_eq!(n, [3, 3, 1]);

    // one more grid value: only its tasks and the aggregate run
    setup(&dir, "1, 2, 3, 4");
    let (s, n) = run(&file, false);
    assert_eq!(n, [1, 1, 1]);
    assert_eq!(s.cached, 6);

    // a failure: with --keep-going the other points still run, the aggregate is skipped
    CODE.lock().unwrap()[1] = "b3";
    *FAIL_AT.lock().unwrap() = Some(2);
    let (s, n) = run(&file, true);
    assert_eq!(s.failed, 1);
    assert_eq!(n[1], 4);
    assert_eq!(n[2], 0);
    assert_eq!(s.failures[0].0, "e/x=2/b");
    assert!(s.failures[0].1.contains("injected failure"));
    let st = statuses(&file);
    assert_eq!(
        st.iter().find(|t| t.id == "e/x=2/b").unwrap().state,
        State::Failed
    );
    assert_eq!(
        st.iter().find(|t| t.id == "e/x=3/b").unwrap().state,
        State::Fresh
    );
    // fixed: only the failed point and the aggregate run
    *FAIL_AT.lock().unwrap() = None;
    let (s, n) = run(&file, false);
    assert_eq!((s.failed, n), (0, [0, 1, 1]));
    let _ = std::fs::remove_dir_all(&dir);
}

static CYCLIC: contract::StudyDecl = contract::StudyDecl {
    name: "cyclic",
    title: "cyclic",
    summary: "cyclic",
    params: &[],
    tables: &[],
};

struct Cyclic;
impl Study for Cyclic {
    fn decl(&self) -> &'static contract::StudyDecl {
        &CYCLIC
    }
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
        vec![
            (
                "p",
                Box::new(Fake {
                    idx: 0,
                    kind: "c.p",
                    scope: Scope::PerPoint,
                    after: &["r"],
                }),
            ),
            (
                "q",
                Box::new(Fake {
                    idx: 1,
                    kind: "c.q",
                    scope: Scope::PerPoint,
                    after: &["p"],
                }),
            ),
            (
                "r",
                Box::new(Fake {
                    idx: 2,
                    kind: "c.r",
                    scope: Scope::PerPoint,
                    after: &["q"],
                }),
            ),
        ]
    }
}

#[test]
fn cycles_are_printed_as_the_cycle() {
    let c = pipeline::plan::stage_order(&Cyclic).unwrap_err();
    assert_eq!(c, vec!["p", "r", "q", "p"]);
}

#[test]
fn text_values_cannot_forge_task_ids_or_status_lines() {
    let dir = std::env::temp_dir().join(format!("repro-forge-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let file = setup(&dir, "1");
    let studies: Vec<Box<dyn Study>> = vec![Box::new(FakeStudy)];
    // `x=1,label=b` as a value would read as two parameters in the id
    for (value, ok) in [
        ("plain_text-1.5", true),
        ("\"b,x=2\"", false),
        ("\"a/b\"", false),
        ("\"a\\nfresh  e/x=9/a\"", false),
    ] {
        std::fs::write(
            dir.join("experiments/e.yaml"),
            format!(
                "name: e\nstudy: fake\ngrid:\n  cartesian:\n    x: [1]\n    label: [{value}]\n"
            ),
        )
        .unwrap();
        match pipeline::load(&file, &studies) {
            Ok(_) => assert!(ok, "{value} accepted"),
            Err(e) => {
                assert!(!ok, "{value}: {e}");
                assert!(e.to_string().contains("a text value may not hold"), "{e}");
                assert!(e.to_string().contains("e.yaml:6:"), "{e}");
            }
        }
    }
}

#[test]
fn canonical_parameter_text_is_exact() {
    assert_eq!(Param::Float(0.1).canonical(), "0.1");
    assert_eq!(Param::Float(1.0).canonical(), "1.0");
    assert_eq!(Param::Float(1e-5).canonical(), "1e-5");
    assert_eq!(Param::Float(1.0).label(), "1.00");
    assert_eq!(Param::Float(0.3).label(), "0.30");
    assert_eq!(Param::Float(0.125).label(), "0.125");
}

#[test]
fn only_globs_match_whole_ids() {
    use pipeline::exec::glob_matches as g;
    let id = "walkers/D=0.001,rep=0/simulate";
    assert!(g(id, id));
    assert!(g("walkers/*/simulate", id));
    assert!(g("*rep=0*", id));
    assert!(g("walkers/*", id));
    assert!(!g("walkers/*/analyse", id));
    assert!(!g("simulate*D=0.001", id));
    assert!(!g("kiln/*", id));
    assert!(!g("walkers/D=0.001", id), "no `*`: the whole id");
}

#[test]
fn only_selects_exact_ids_globs_or_substrings_and_nothing_is_an_error() {
    let dir = std::env::temp_dir().join(format!("repro-only-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let file = setup(&dir, "1, 2, 12");
    let studies: Vec<Box<dyn Study>> = vec![Box::new(FakeStudy)];
    let spec = pipeline::load(&file, &studies).unwrap();
    let mut holder = vec![];
    let plan = pipeline::plan(&spec, &studies, "quick", &mut holder, None);
    let picked = |pat: &str| -> Vec<String> {
        let hit = pipeline::exec::matching(&plan, pat);
        plan.tasks
            .iter()
            .zip(hit)
            .filter(|(_, h)| *h)
            .map(|(t, _)| t.id.clone())
            .collect()
    };
    // an exact id wins over the substring reading (e/x=1/a is inside e/x=12/a? no: x=1/ is)
    assert_eq!(picked("e/x=1/b"), ["e/x=1/b"]);
    assert_eq!(picked("e/x=1*/a"), ["e/x=1/a", "e/x=12/a"]);
    assert_eq!(picked("x=2/"), ["e/x=2/a", "e/x=2/b"]);
    // the selection closes over what the picked tasks need
    let sel = pipeline::exec::selection(&plan, Some("e/x=2/b")).unwrap();
    let ids: Vec<&str> = plan
        .tasks
        .iter()
        .zip(&sel)
        .filter(|(_, s)| **s)
        .map(|(t, _)| t.id.as_str())
        .collect();
    assert_eq!(ids, ["e/x=2/a", "e/x=2/b"]);
    let e = pipeline::exec::selection(&plan, Some("nope*")).unwrap_err();
    assert!(e.to_string().contains("no task matches"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
