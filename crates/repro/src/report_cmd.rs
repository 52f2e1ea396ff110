//! The report as the pipeline's last node (`Scope::Finale`): the stage that
//! renders `report/` from the published tables, and `repro report`, which
//! runs just that node over `results/` as they are.

use anyhow::{Context, Result};
use pipeline::{Scope, Stage, StageContext, StageError};
use std::path::Path;

/// The report stage: the registry's studies with the experiments that use
/// them, rendered from the published files it is handed.
pub struct ReportStage {
    /// (study declaration, experiment names) in registry order.
    pub studies: Vec<(&'static contract::StudyDecl, Vec<String>)>,
}

impl ReportStage {
    pub fn new(l: &crate::pipe::Loaded) -> ReportStage {
        ReportStage {
            studies: l
                .studies
                .iter()
                .map(|s| {
                    let exps = l
                        .spec
                        .experiments
                        .iter()
                        .filter(|e| e.study == s.name())
                        .map(|e| e.name.clone())
                        .collect();
                    (s.decl(), exps)
                })
                .collect(),
        }
    }
}

impl Stage for ReportStage {
    fn kind(&self) -> &'static str {
        "report"
    }
    fn code(&self) -> pipeline::Code {
        // the report code, and which studies and experiments it lays out
        let mut s = report::CODE_FINGERPRINT.to_string();
        for (d, exps) in &self.studies {
            s.push_str(&format!("\n{}={}", d.name, exps.join(",")));
        }
        pipeline::Code::new(store::hash_bytes(s.as_bytes()), &[report::CODE_LINKED])
    }
    fn scope(&self) -> Scope {
        Scope::Finale
    }
    fn after(&self) -> &'static [&'static str] {
        &[]
    }
    fn run(&self, ctx: &StageContext) -> Result<(), StageError> {
        // the inputs are results/<experiment>/<file> (and provenance): lay
        // them out as a results tree for the renderer
        let tree = ctx.out_dir.join(".results");
        std::fs::create_dir_all(&tree)?;
        for i in ctx.inputs {
            let rel = i.name.strip_prefix("results/").unwrap_or(&i.name);
            let dest = tree.join(rel);
            std::fs::create_dir_all(dest.parent().unwrap_or(&tree))?;
            std::fs::copy(&i.path, &dest)?;
        }
        let entries: Vec<report::StudyEntry> = self
            .studies
            .iter()
            .map(|(decl, exps)| report::StudyEntry {
                decl,
                experiments: exps,
            })
            .collect();
        let r = report::render(&tree, &entries, ctx.out_dir)
            .map(|_| ())
            .map_err(|e| StageError::Failed(e.to_string()));
        std::fs::remove_dir_all(&tree)?;
        r
    }
}

pub fn run(file: &Path, open: bool) -> Result<i32> {
    let l = match crate::pipe::load(file)? {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let root = &l.spec.root;
    let mut spec = l.spec.clone();
    if spec.report.is_none() {
        spec.report = Some(root.join("report"));
    }
    let stage = ReportStage::new(&l);
    let mut holder = vec![];
    let plan = pipeline::plan(
        &spec,
        &l.studies,
        &spec.default_profile,
        &mut holder,
        Some(&stage),
    );
    let cache = pipeline::Cache::open(root).context("opening .repro/")?;
    let _lock = match crate::pipe::lock(&cache) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let k = plan.tasks.len() - 1;
    let (ins, inputs) = pipeline::exec::finale_inputs(&plan.tasks[k], &plan, root);
    let parts = pipeline::KeyParts::of(&plan.tasks[k], ins);
    let commit = pipeline::exec::git_commit(root);
    let cached = cache.record(&parts.key());
    let (_, ran, _) = pipeline::exec::run_and_publish(
        &plan,
        k,
        &parts,
        &inputs,
        &cache,
        root,
        cached.map(pipeline::cache::Stored::Record),
        &pipeline::runner::RunTask {
            checkpoint_every: None,
            adopt_any_host: false,
            threads: 1,
            progress: &|_| {},
            git_commit: commit.as_deref(),
            commit: true,
            notice: Some(&|m: &str| eprintln!("notice {m}")),
        },
    )
    .map_err(|e| anyhow::anyhow!("report: {e}"))?;
    let dest = plan
        .finale_dir
        .clone()
        .unwrap_or_else(|| root.join("report"));
    let index = dest.join("index.html");
    let index = index.canonicalize().unwrap_or(index);
    if open {
        println!("{}", index.display());
    } else {
        println!(
            "report: {} ({})",
            if ran { "ran" } else { "cached" },
            index.display()
        );
    }
    Ok(0)
}
