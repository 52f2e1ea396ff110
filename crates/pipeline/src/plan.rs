//! Expanding experiments × profile into tasks with stable, readable ids.

use crate::spec::{Experiment, Grid, PipelineSpec};
use crate::stage::{Param, Params, Scope, Stage, Study};
use std::collections::BTreeMap;

/// One unit of work.
pub struct Task<'s> {
    /// `walkers/D=0.0010,rep=1/simulate`
    pub id: String,
    pub experiment: String,
    pub stage_name: &'static str,
    pub stage: &'s dyn Stage,
    /// The stage's code identity, computed once per stage of the plan.
    pub code: std::sync::Arc<crate::stage::Code>,
    pub params: Params,
    pub seed: u64,
    /// Indices of the tasks whose outputs this one reads (always smaller than
    /// this task's own index).
    pub deps: Vec<usize>,
}

pub struct Plan<'s> {
    pub profile: String,
    pub tasks: Vec<Task<'s>>,
    /// Where the finale's (the report's) outputs are published.
    pub finale_dir: Option<std::path::PathBuf>,
}

/// The id of the finale task.
pub const FINALE_ID: &str = "report";

/// Stage names of a study in dependency order, or the cycle.
pub fn stage_order(study: &dyn Study) -> Result<Vec<&'static str>, Vec<String>> {
    let stages = study.stages();
    let names: Vec<&'static str> = stages.iter().map(|(n, _)| *n).collect();
    let mut order = vec![];
    let mut state = vec![0u8; names.len()]; // 0 new, 1 on stack, 2 done
    fn visit(
        k: usize,
        stages: &[(&'static str, Box<dyn Stage>)],
        names: &[&'static str],
        state: &mut [u8],
        order: &mut Vec<&'static str>,
        stack: &mut Vec<&'static str>,
    ) -> Result<(), Vec<String>> {
        if state[k] == 2 {
            return Ok(());
        }
        if state[k] == 1 {
            let start = stack.iter().position(|s| *s == names[k]).unwrap_or(0);
            let mut cyc: Vec<String> = stack[start..].iter().map(|s| s.to_string()).collect();
            cyc.push(names[k].to_string());
            return Err(cyc);
        }
        state[k] = 1;
        stack.push(names[k]);
        for dep in stages[k].1.after() {
            if let Some(d) = names.iter().position(|n| n == dep) {
                visit(d, stages, names, state, order, stack)?;
            }
        }
        stack.pop();
        state[k] = 2;
        order.push(names[k]);
        Ok(())
    }
    for k in 0..names.len() {
        visit(k, &stages, &names, &mut state, &mut order, &mut vec![])?;
    }
    Ok(order)
}

/// The grid of experiment `e` under `profile` (the profile's own, else the
/// experiment's) and the parameters every point shares (the experiment's,
/// with the profile's values over them).
pub(crate) fn profile_grid(e: &Experiment, profile: &str) -> (Grid, Params) {
    let prof = e.profiles.get(profile);
    let grid = prof
        .and_then(|p| p.grid.clone())
        .unwrap_or_else(|| e.grid.clone());
    let mut base: Params = e.params.clone();
    if let Some(p) = prof {
        for (k, v) in &p.set {
            base.insert(k.clone(), v.clone());
        }
    }
    (grid, base)
}

/// The parameters of one grid point: `base` with the point's values over them.
pub(crate) fn point_params(base: &Params, point: &[(String, Param)]) -> Params {
    let mut params = base.clone();
    for (k, v) in point {
        params.insert(k.clone(), v.clone());
    }
    params
}

/// Grid points: (varying labels, parameter values, replicate).
pub(crate) fn points(e: &Experiment, grid: &Grid) -> Vec<(Vec<(String, Param)>, u64)> {
    let nzip = grid.zip.first().map_or(1, |z| z.1.len());
    let mut combos: Vec<Vec<(String, Param)>> = vec![vec![]];
    for (name, vals) in &grid.cartesian {
        let mut next = vec![];
        for c in &combos {
            for v in vals {
                let mut c2 = c.clone();
                c2.push((name.clone(), v.clone()));
                next.push(c2);
            }
        }
        combos = next;
    }
    let _ = e;
    let mut out = vec![];
    for z in 0..nzip {
        for c in &combos {
            let mut point: Vec<(String, Param)> = grid
                .zip
                .iter()
                .map(|(n, v)| (n.clone(), v[z].clone()))
                .collect();
            point.extend(c.iter().cloned());
            for rep in 0..grid.replicates_of(z) {
                out.push((point.clone(), rep));
            }
        }
    }
    out
}

/// Expand the pipeline for `profile`. Studies are looked up by name (the spec
/// was checked against them). With `finale` (a [`Scope::Finale`] stage, the
/// report) and a report directory in the spec, the plan ends with one task
/// `report` after every task that publishes.
pub fn plan<'s>(
    spec: &PipelineSpec,
    studies: &'s [Box<dyn Study>],
    profile: &str,
    stages: &'s mut Vec<Vec<(&'static str, Box<dyn Stage>)>>,
    finale: Option<&'s dyn Stage>,
) -> Plan<'s> {
    // stage implementations live in `stages` so that tasks can borrow them
    stages.clear();
    for e in &spec.experiments {
        let study = studies
            .iter()
            .find(|s| s.name() == e.study)
            .expect("checked");
        stages.push(study.stages());
    }
    let stages: &'s Vec<Vec<(&'static str, Box<dyn Stage>)>> = stages;
    let mut tasks: Vec<Task<'s>> = vec![];
    for (ei, e) in spec.experiments.iter().enumerate() {
        let study = studies
            .iter()
            .find(|s| s.name() == e.study)
            .expect("checked");
        let order = stage_order(study.as_ref()).expect("checked");
        let (grid, base) = profile_grid(e, profile);
        let pts = points(e, &grid);
        // the stages to run: the requested ones and everything they need
        let mut wanted: Vec<&'static str> = vec![];
        let impls = &stages[ei];
        fn need(
            name: &str,
            impls: &[(&'static str, Box<dyn Stage>)],
            wanted: &mut Vec<&'static str>,
        ) {
            if let Some((n, s)) = impls.iter().find(|(n, _)| *n == name) {
                if !wanted.contains(n) {
                    wanted.push(n);
                    for d in s.after() {
                        need(d, impls, wanted);
                    }
                }
            }
        }
        for s in &e.stages {
            need(s, impls, &mut wanted);
        }
        // task index of (stage, point) — aggregates use point usize::MAX
        let mut index: BTreeMap<(&'static str, usize), usize> = BTreeMap::new();
        for name in order.iter().filter(|n| wanted.contains(n)) {
            let (_, st) = impls.iter().find(|(n, _)| n == name).unwrap();
            let st: &'s dyn Stage = st.as_ref();
            let code = std::sync::Arc::new(st.code());
            match st.scope() {
                Scope::PerPoint => {
                    for (pi, (point, rep)) in pts.iter().enumerate() {
                        let params = point_params(&base, point);
                        let mut label: Vec<String> = point
                            .iter()
                            .map(|(k, v)| format!("{k}={}", v.label()))
                            .collect();
                        if grid.max_replicates() > 1 {
                            label.push(format!("rep={rep}"));
                        }
                        let label = if label.is_empty() {
                            "base".to_string()
                        } else {
                            label.join(",")
                        };
                        let deps = st
                            .after()
                            .iter()
                            .filter_map(|d| {
                                index
                                    .get(&(*d, pi))
                                    .or_else(|| index.get(&(*d, usize::MAX)))
                                    .copied()
                            })
                            .collect();
                        index.insert((name, pi), tasks.len());
                        tasks.push(Task {
                            id: format!("{}/{label}/{name}", e.name),
                            experiment: e.name.clone(),
                            stage_name: name,
                            stage: st,
                            code: code.clone(),
                            params,
                            seed: grid.seed + rep,
                            deps,
                        });
                    }
                }
                Scope::Finale => {}
                Scope::Aggregate => {
                    let mut deps = vec![];
                    for d in st.after() {
                        for pi in 0..pts.len() {
                            if let Some(&t) = index.get(&(*d, pi)) {
                                deps.push(t);
                            }
                        }
                        if let Some(&t) = index.get(&(*d, usize::MAX)) {
                            deps.push(t);
                        }
                    }
                    index.insert((name, usize::MAX), tasks.len());
                    tasks.push(Task {
                        id: format!("{}/{name}", e.name),
                        experiment: e.name.clone(),
                        stage_name: name,
                        stage: st,
                        code: code.clone(),
                        params: base.clone(),
                        seed: grid.seed,
                        deps,
                    });
                }
            }
        }
    }
    let finale_dir = spec.report.clone().filter(|_| finale.is_some());
    if let (Some(stage), Some(_)) = (finale, &finale_dir) {
        let deps = (0..tasks.len())
            .filter(|&k| !tasks[k].stage.published().is_empty())
            .collect();
        tasks.push(Task {
            id: FINALE_ID.to_string(),
            experiment: String::new(),
            stage_name: FINALE_ID,
            stage,
            code: std::sync::Arc::new(stage.code()),
            params: Params::new(),
            seed: 0,
            deps,
        });
    }
    Plan {
        profile: profile.to_string(),
        tasks,
        finale_dir,
    }
}

impl Plan<'_> {
    /// Graphviz dot of the task DAG.
    pub fn dot(&self) -> String {
        let mut s = String::from("digraph repro {\n  rankdir=LR;\n");
        for (k, t) in self.tasks.iter().enumerate() {
            s.push_str(&format!(
                "  t{k} [label=\"{}\"];\n",
                t.id.replace('\\', "\\\\").replace('"', "\\\"")
            ));
        }
        for (k, t) in self.tasks.iter().enumerate() {
            for d in &t.deps {
                s.push_str(&format!("  t{d} -> t{k};\n"));
            }
        }
        s.push_str("}\n");
        s
    }

    /// Mermaid flowchart of the task DAG.
    pub fn mermaid(&self) -> String {
        let mut s = String::from("flowchart LR\n");
        for (k, t) in self.tasks.iter().enumerate() {
            s.push_str(&format!("  t{k}[\"{}\"]\n", t.id.replace('"', "#quot;")));
        }
        for (k, t) in self.tasks.iter().enumerate() {
            for d in &t.deps {
                s.push_str(&format!("  t{d} --> t{k}\n"));
            }
        }
        s
    }
}
