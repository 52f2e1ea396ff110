//! Finnie, Kruyt et al. 2005 (rotary kiln): Figs. 4–10, Tables 1–2 and the
//! D* exponent, from `results/<experiment>/*.parquet` of an experiment of the
//! `rotary_kiln` study (tables: `contract::kiln`). Reference values: spec §2 A.6.
//!
//! One file per concern: `paper` (the paper's values and rules), `figures`,
//! `tables`, `checks` (the quick profile's trends); here the entry point
//! [`section`], the runs read from the summary and the helpers they share.

use crate::{Block, Section, SectionInput};
use contract::kiln::{setup, setup_all, summary};
use std::collections::BTreeMap;
use store::Table;

mod checks;
mod figures;
mod paper;
mod tables;

/// One run of the summary table.
#[derive(Clone, Debug)]
struct Run {
    task: String,
    dim: u64,
    fr: f64,
    j: f64,
    /// The drum speed simulate recorded (rad/s; NaN when not recorded).
    omega: f64,
    v: BTreeMap<String, f64>,
    regime: String,
}

impl Run {
    fn get(&self, k: &str) -> f64 {
        self.v.get(k).copied().unwrap_or(f64::NAN)
    }
    fn label(&self) -> String {
        format!("Fr {:.2}, J {:.0} %", self.fr, self.j * 100.0)
    }
}

/// The run part of a task id (`kiln/dim=3,Fr=1.00/analyse` → `kiln/dim=3,Fr=1.00`).
fn run_of(task: &str) -> &str {
    task.rsplit_once('/').map_or(task, |(run, _)| run)
}

/// The runs of the summary, with the Ω simulate recorded (from `setup`), in
/// report order: 3D first, then by J and Fr.
fn runs(t: &Table, setup: Option<&Table>) -> Vec<Run> {
    let mut omega_of = BTreeMap::new();
    if let Some(st) = setup {
        if let (Some(tasks), Some(om)) = (st.strings(summary::TASK.name), st.f64(setup::OMEGA.name))
        {
            for (task, o) in tasks.iter().zip(om) {
                omega_of.insert(run_of(task).to_string(), o);
            }
        }
    }
    let tasks = t
        .strings(summary::TASK.name)
        .map(|s| s.to_vec())
        .unwrap_or_default();
    let regimes = t
        .strings(summary::REGIME.name)
        .map(|s| s.to_vec())
        .unwrap_or_default();
    let mut cols = BTreeMap::new();
    for name in &t.order {
        if let Some(v) = t.f64(name) {
            cols.insert(name.clone(), v);
        }
    }
    let mut out: Vec<Run> = (0..t.rows())
        .map(|k| Run {
            task: tasks.get(k).cloned().unwrap_or_default(),
            dim: cols.get(summary::DIM.name).map_or(0, |c| c[k] as u64),
            fr: cols.get(summary::FR.name).map_or(f64::NAN, |c| c[k]),
            j: cols.get(summary::J.name).map_or(f64::NAN, |c| c[k]),
            omega: tasks
                .get(k)
                .and_then(|t| omega_of.get(run_of(t)).copied())
                .unwrap_or(f64::NAN),
            v: cols.iter().map(|(n, c)| (n.clone(), c[k])).collect(),
            regime: regimes.get(k).cloned().unwrap_or_default(),
        })
        .collect();
    out.sort_by(|a, b| {
        (b.dim, a.j, a.fr)
            .partial_cmp(&(a.dim, b.j, b.fr))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    out
}

/// Rows of a gathered table (task column first) grouped by task.
fn by_task(t: &Table) -> BTreeMap<String, Vec<usize>> {
    let mut m: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    if let Some(tasks) = t.strings(summary::TASK.name) {
        for (k, id) in tasks.iter().enumerate() {
            m.entry(id.clone()).or_default().push(k);
        }
    }
    m
}

/// A numeric column, all NaN when the table lacks it.
fn col(t: &Table, c: &str) -> Vec<f64> {
    t.f64(c).unwrap_or_else(|| vec![f64::NAN; t.rows()])
}

fn dim_name(dim: u64) -> &'static str {
    if dim == 3 { "3D" } else { "2D" }
}

/// The kiln section of one experiment (`lib.rs` dispatches the `rotary_kiln` study here).
pub(crate) fn section(input: &SectionInput) -> Section {
    let results = &input.results;
    let mut s = Section {
        id: input.experiment.to_string(),
        title: input.decl.title.to_string(),
        provenance: results.provenance(summary::TABLE.file),
        blocks: vec![],
    };
    let summary = match results.table(&summary::TABLE) {
        Ok(t) => t,
        Err(reason) => {
            s.blocks.push(Block::Missing {
                what: "every kiln figure and table (Figs. 4–10, Tables 1–2, the D* exponent)"
                    .into(),
                reason: format!("{reason}; run `repro run pipeline.yaml`"),
            });
            return s;
        }
    };
    let runs = runs(&summary, results.table(&setup_all::TABLE).ok().as_ref());
    if let Some(p) = &s.provenance {
        // every CHOICE the study declares, with the value the results used
        let lines = crate::choices_used(input.decl, p);
        s.blocks.push(Block::Text(format!(
            "{} runs ({} in 3D, {} in 2D). CHOICE values (ours, not the paper's; spec A.7): {}; end walls co-rotate with the drum; rotation starts as a step at n = 0. 2D runs are spheres restricted to the transverse plane (spec A.4 CHOICE; the grid uses disk-area fractions). Grid-dependent quantities (M, S) use the slice/grid spacing above.",
            runs.len(),
            runs.iter().filter(|r| r.dim == 3).count(),
            runs.iter().filter(|r| r.dim == 2).count(),
            lines.join("; ")
        )));
    }
    s.blocks.extend(figures::velocity_figures(results, &runs));
    s.blocks.push(figures::mean_c_figure(results, &runs));
    s.blocks.push(figures::profile_figure(results, &runs));
    s.blocks.push(figures::d_figure(&runs));
    s.blocks.push(figures::exponent_figure(&runs));
    s.blocks.extend(tables::exponent_table(results));
    s.blocks.push(figures::m_figure(results, &runs));
    for dim in [3, 2] {
        s.blocks.push(figures::s_figure(&runs, dim));
    }
    for dim in [3, 2] {
        s.blocks
            .push(Block::Table(tables::regime_table(&runs, dim)));
    }
    s.blocks.push(Block::Table(tables::fit_table(&runs)));
    let used = s
        .provenance
        .as_ref()
        .map_or(vec![], |p| p.parameters.clone());
    if let Some(t) = tables::calibration_table(&runs, &used) {
        s.blocks.push(Block::Table(t));
    }
    let (checks, notes) = checks::trend_checks(results, &runs);
    s.blocks.push(Block::Table(checks));
    if let Some(t) = checks::paper_scale_checks(results, &runs) {
        s.blocks.push(Block::Table(t));
    }
    s.blocks.extend(notes.into_iter().map(Block::Text));
    // figure ids are file names: prefixed by the experiment when it is not `kiln`
    if input.experiment != "kiln" {
        for b in &mut s.blocks {
            if let Block::Figure(f) = b {
                f.id = f.id.replacen("kiln", input.experiment, 1);
            }
        }
    }
    s
}

/// A block saying that `what` could not be drawn, and why.
fn missing(what: &str, reason: String) -> Block {
    Block::Missing {
        what: what.into(),
        reason,
    }
}

/// The runs of `dim` by J (in %), each sorted by Fr.
/// R/r̄ of the drum a dimension's sweep runs in: the one most of its runs
/// have (a profile may add runs in another drum, e.g. the 3D slab at the 2D
/// runs' R/r̄ for S_2D > S_3D; those stay out of the Fr and J sweeps).
fn sweep_r(runs: &[Run], dim: u64) -> f64 {
    let mut counts: Vec<(f64, usize)> = vec![];
    for r in runs.iter().filter(|r| r.dim == dim) {
        let rr = r.get(summary::R_OVER_R.name);
        match counts.iter_mut().find(|(x, _)| *x == rr) {
            Some(c) => c.1 += 1,
            None => counts.push((rr, 1)),
        }
    }
    counts
        .iter()
        .max_by_key(|(_, n)| *n)
        .map_or(f64::NAN, |(x, _)| *x)
}

/// The runs of a dimension's sweep (see [`sweep_r`]).
fn sweep<'a>(runs: &'a [Run], dim: u64) -> impl Iterator<Item = &'a Run> {
    let rr = sweep_r(runs, dim);
    runs.iter()
        .filter(move |r| r.dim == dim && r.get(summary::R_OVER_R.name) == rr)
}

fn group<'a>(runs: &'a [Run], dim: u64) -> BTreeMap<i64, Vec<&'a Run>> {
    let mut m: BTreeMap<i64, Vec<&Run>> = BTreeMap::new();
    for r in sweep(runs, dim) {
        m.entry((r.j * 100.0).round() as i64).or_default().push(r);
    }
    for v in m.values_mut() {
        v.sort_by(|a, b| a.fr.total_cmp(&b.fr));
    }
    m
}
