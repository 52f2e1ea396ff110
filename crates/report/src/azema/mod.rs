//! The Azéma section (seed S3, spec §4): strength and packing fraction
//! against the rcr fraction α and the homogeneity M* (Figs 4–6), the fabric
//! and force anisotropies by both methods (Figs 9–11), the contact types
//! (Fig. 13), the partial anisotropies and strengths (Figs 14–15), the
//! checks of spec §6.3 "Azéma" and the reference statements of C.4 beside
//! ours, and a table per test.
//!
//! The seed's figures are not available (spec C.5): its statements (C.4)
//! are written beside ours, and drawn where they are numbers. A figure is
//! drawn only where the profile that ran has the points for it; otherwise
//! one line says so. Decision: the pure packings (α = 0 and α = 1) have no
//! M*, so they belong to every "M* = …" series against α (their ends).
//!
//! Layout: this file (the entry point, the summary's tests and what they
//! share), [`figures`], [`checks`] (the checks of §6.3 and the C.4
//! statements, with their rules), [`tables`].

use crate::figure::tick;
use crate::table::{ReportTable, sig};
use crate::{Band, Block, Figure, Mark, Panel, Section, SectionInput, Series};
use analysis::fit::linear_fit;
use contract::azema::{series, summary};
use contract::table::Column;
use std::collections::BTreeMap;
use store::Table;

mod checks;
mod figures;
mod tables;
#[cfg(test)]
mod tests;

/// α or M* values closer than this are the same.
const SAME: f64 = 1e-6;

/// From this M* on a mixture is the segregated end ("M* = 1"; the paper's
/// largest M* is 0.97).
const SEGREGATED: f64 = 0.97;

/// The anisotropies: name, tensor-method column, harmonic-fit column,
/// partial columns (dd, dr, rr).
struct Anis {
    name: &'static str,
    tensor: &'static Column,
    fit: &'static Column,
    partial: [&'static Column; 3],
}

const ANIS: [Anis; 5] = [
    Anis {
        name: "a_c",
        tensor: &summary::A_C,
        fit: &summary::A_C_FIT,
        partial: [&summary::A_C_DD, &summary::A_C_DR, &summary::A_C_RR],
    },
    Anis {
        name: "a_ln",
        tensor: &summary::A_LN,
        fit: &summary::A_LN_FIT,
        partial: [&summary::A_LN_DD, &summary::A_LN_DR, &summary::A_LN_RR],
    },
    Anis {
        name: "a_lt",
        tensor: &summary::A_LT,
        fit: &summary::A_LT_FIT,
        partial: [&summary::A_LT_DD, &summary::A_LT_DR, &summary::A_LT_RR],
    },
    Anis {
        name: "a_fn",
        tensor: &summary::A_FN,
        fit: &summary::A_FN_FIT,
        partial: [&summary::A_FN_DD, &summary::A_FN_DR, &summary::A_FN_RR],
    },
    Anis {
        name: "a_ft",
        tensor: &summary::A_FT,
        fit: &summary::A_FT_FIT,
        partial: [&summary::A_FT_DD, &summary::A_FT_DR, &summary::A_FT_RR],
    },
];

/// Contact types: name and the summary's fraction and partial-strength columns.
const TYPES: [(&str, &Column, &Column); 3] = [
    ("dd", &summary::K_DD, &summary::SINPHI_DD),
    ("dr", &summary::K_DR, &summary::SINPHI_DR),
    ("rr", &summary::K_RR, &summary::SINPHI_RR),
];

fn is(v: f64, x: f64) -> bool {
    (v - x).abs() < SAME
}

/// Distinct finite values, ascending.
fn distinct(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < SAME);
    v
}

fn list(v: &[f64]) -> String {
    v.iter().map(|&x| tick(x)).collect::<Vec<_>>().join(", ")
}

/// One test of the summary.
struct Test {
    name: String,
    alpha: f64,
    m_star: f64,
    row: usize,
}

impl Test {
    fn pure(&self) -> bool {
        is(self.alpha, 0.0) || is(self.alpha, 1.0)
    }
    fn mixture(&self) -> bool {
        self.alpha > SAME && self.alpha < 1.0 - SAME
    }
    fn label(&self) -> String {
        if is(self.alpha, 0.0) {
            "α = 0 (disks)".into()
        } else if is(self.alpha, 1.0) {
            "α = 1 (rcr)".into()
        } else {
            format!("α = {}, M* = {}", tick(self.alpha), tick(self.m_star))
        }
    }
}

/// The summary: its tests, sorted by (α, M*), and its numeric columns.
struct Sum {
    tests: Vec<Test>,
    cols: BTreeMap<&'static str, Vec<f64>>,
}

impl Sum {
    fn new(t: &Table) -> Sum {
        let names = t.strings(summary::TEST.name).unwrap_or(&[]);
        let cols: BTreeMap<&'static str, Vec<f64>> = summary::TABLE
            .columns
            .iter()
            .filter_map(|c| t.f64(c.name).map(|v| (c.name, v)))
            .collect();
        let get = |c: &Column, k: usize| cols.get(c.name).map_or(f64::NAN, |v| v[k]);
        let mut tests: Vec<Test> = (0..t.rows())
            .map(|row| Test {
                name: names.get(row).cloned().unwrap_or_default(),
                alpha: get(&summary::ALPHA, row),
                m_star: get(&summary::M_STAR, row),
                row,
            })
            .collect();
        tests.sort_by(|a, b| {
            a.alpha
                .total_cmp(&b.alpha)
                .then(a.m_star.total_cmp(&b.m_star))
                .then(a.name.cmp(&b.name))
        });
        Sum { tests, cols }
    }
    fn v(&self, c: &Column, t: &Test) -> f64 {
        self.cols.get(c.name).map_or(f64::NAN, |v| v[t.row])
    }
    fn select(&self, f: impl Fn(&Test) -> bool) -> Vec<&Test> {
        self.tests.iter().filter(|t| f(t)).collect()
    }
    /// Tests at α (and at M*, for mixtures; pure packings have none).
    fn at(&self, a: f64, m: Option<f64>) -> Vec<&Test> {
        self.select(|t| is(t.alpha, a) && (t.pure() || m.is_none_or(|m| is(t.m_star, m))))
    }
    fn mean(&self, c: &Column, ts: &[&Test]) -> Option<f64> {
        (!ts.is_empty()).then(|| ts.iter().map(|t| self.v(c, t)).sum::<f64>() / ts.len() as f64)
    }
    fn alphas(&self) -> Vec<f64> {
        distinct(self.tests.iter().map(|t| t.alpha))
    }
    /// The M* values of the mixtures.
    fn mixture_m(&self) -> Vec<f64> {
        distinct(self.tests.iter().filter(|t| t.mixture()).map(|t| t.m_star))
    }
    /// The M* values at a mixture α.
    fn m_at(&self, a: f64) -> Vec<f64> {
        distinct(self.at(a, None).iter().map(|t| t.m_star))
    }
    /// Mixture α values with at least two M* (what a panel against M* needs).
    fn several_m(&self) -> Vec<f64> {
        distinct(self.tests.iter().filter(|t| t.mixture()).map(|t| t.alpha))
            .into_iter()
            .filter(|&a| self.m_at(a).len() >= 2)
            .collect()
    }
    /// The segregated end at a mixture α: its largest M*, if ≥ 0.97.
    fn segregated(&self, a: f64) -> Option<f64> {
        self.m_at(a)
            .last()
            .copied()
            .filter(|&m| m >= SEGREGATED - SAME)
    }
    /// The series against α: one per mixture M*, each with the pure
    /// packings at its ends (all tests in one when there is no mixture).
    fn m_groups(&self) -> Vec<(String, Vec<&Test>)> {
        let ms = self.mixture_m();
        if ms.is_empty() {
            return vec![("all tests".into(), self.tests.iter().collect())];
        }
        ms.into_iter()
            .map(|m| {
                (
                    format!("M* = {}", tick(m)),
                    self.select(|t| t.pure() || (t.mixture() && is(t.m_star, m))),
                )
            })
            .collect()
    }
    /// Mean of `c` per α over all tests (C.4's "independent of M*" trends).
    fn per_alpha(&self, c: &Column) -> Vec<(f64, f64)> {
        self.alphas()
            .into_iter()
            .filter_map(|a| self.mean(c, &self.at(a, None)).map(|y| (a, y)))
            .collect()
    }
}

/// The series table, with each test's rows found by its name.
struct Curves {
    t: Table,
    names: Vec<String>,
    alpha: Vec<f64>,
    m_star: Vec<f64>,
    eps: Vec<f64>,
}

impl Curves {
    fn new(t: Table) -> Curves {
        let col = |c: &Column| t.f64(c.name).unwrap_or_else(|| vec![f64::NAN; t.rows()]);
        Curves {
            names: t.strings(series::TEST.name).unwrap_or(&[]).to_vec(),
            alpha: col(&series::ALPHA),
            m_star: col(&series::M_STAR),
            eps: col(&series::EPS_Q),
            t,
        }
    }
    fn col(&self, c: &Column) -> Vec<f64> {
        self.t
            .f64(c.name)
            .unwrap_or_else(|| vec![f64::NAN; self.t.rows()])
    }
    /// The rows of a test, by ε_q: those of its name, or (when no row has
    /// it) those of its α and M*.
    fn rows(&self, test: &Test) -> Vec<usize> {
        let n = self.t.rows();
        let mut ks: Vec<usize> = (0..n).filter(|&k| self.names[k] == test.name).collect();
        if ks.is_empty() {
            ks = (0..n)
                .filter(|&k| {
                    is(self.alpha[k], test.alpha)
                        && (test.pure() || is(self.m_star[k], test.m_star))
                })
                .collect();
        }
        ks.sort_by(|&a, &b| self.eps[a].total_cmp(&self.eps[b]));
        ks
    }
}

/// The profile of the published results (`None`: unknown).
fn is_paper(profile: Option<&str>) -> bool {
    profile == Some("paper")
}

pub fn section(input: &SectionInput) -> Section {
    let results = &input.results;
    let mut s = Section {
        id: input.experiment.to_string(),
        title: input.decl.title.to_string(),
        provenance: results.provenance(summary::TABLE.file),
        blocks: vec![],
    };
    let table = match results.table(&summary::TABLE) {
        Ok(t) if t.rows() > 0 => t,
        Ok(_) => {
            s.blocks.push(Block::Missing {
                what: "every Azéma figure and table (seed S3 Figs 4–6, 9–11, 13–15)".into(),
                reason: format!(
                    "{} has no rows: no test has finished",
                    results.path(summary::TABLE.file)
                ),
            });
            return s;
        }
        Err(reason) => {
            s.blocks.push(Block::Missing {
                what: "every Azéma figure and table (seed S3 Figs 4–6, 9–11, 13–15)".into(),
                reason: format!("not run yet: {reason}; run `repro run pipeline.yaml`"),
            });
            return s;
        }
    };
    let sum = Sum::new(&table);
    let profile = s.provenance.as_ref().and_then(|p| p.profile.clone());
    s.blocks
        .push(Block::Text(intro(input, &s, &sum, profile.as_deref())));
    let curves = results.table(&series::TABLE).map(Curves::new);
    s.blocks.push(figures::fig4(&sum, curves.as_ref()));
    s.blocks.extend(figures::fig5(&sum));
    s.blocks.extend(figures::fig6(&sum));
    s.blocks.extend(figures::anisotropy_figures(&sum));
    s.blocks.extend(figures::fig13(&sum));
    s.blocks.extend(figures::fig14(&sum));
    s.blocks.extend(figures::fig15(&sum));
    s.blocks
        .push(Block::Table(checks::checks(&sum, profile.as_deref())));
    s.blocks.push(Block::Table(checks::reference_table(
        &sum,
        profile.as_deref(),
    )));
    s.blocks.push(Block::Table(tables::test_table(&sum)));
    s.blocks.push(Block::Table(tables::anisotropy_table(&sum)));
    s
}

fn intro(input: &SectionInput, s: &Section, sum: &Sum, profile: Option<&str>) -> String {
    let n_p = distinct(sum.tests.iter().map(|t| sum.v(&summary::N_P, t)));
    let from = match (profile, &s.provenance) {
        (Some(p), Some(prov)) => format!("These results come from profile {p} ({}).", prov.file),
        (None, Some(prov)) => format!(
            "The profile of these results is not recorded ({}): treat them as a reduced run.",
            prov.file
        ),
        (_, None) => format!(
            "The provenance of {} is missing or unreadable: the profile is unknown; treat these as a reduced run.",
            input.results.path(summary::TABLE.file)
        ),
    };
    let choices = s
        .provenance
        .as_ref()
        .map(|p| crate::choices_used(input.decl, p))
        .unwrap_or_default();
    format!(
        "{from} {} biaxial tests of {} particles (disks and rounded-cap rectangles, rcr, η = 0.7), α ∈ {{{}}}, {}. Substitution: the paper used contact dynamics (rigid particles, Coulomb friction, e = 0); we use the spec's soft-DEM substitute (C.2): a linear spring–dashpot with k_n/σ₀ = 10⁴ in the paper profile and 10³ in quick and smoke, k_t/k_n = 0.5, e_n = 0.1, and side–side rcr–rcr contacts as two contact points (the ends of the common interval, each with the full k_n), as CD's double contacts; expect agreement in the steady state, not in transients. The CHOICE values (box aspect and size, n_b = 10 bands, the segregated band thickness ε, the deposition algorithm, the loading rate; spec C.5) are ours, not the paper's{}. Stresses compression positive, in N/m; sin φ = q/p from the contact stress; steady means over the steady window (ε_q ∈ [0.4, 0.6] in the paper, the profile's window otherwise).",
        sum.tests.len(),
        list(&n_p),
        list(&sum.alphas()),
        match sum.mixture_m() {
            m if m.is_empty() => "no mixtures".to_string(),
            m => format!("M* ∈ {{{}}} (mixtures)", list(&m)),
        },
        if choices.is_empty() {
            String::new()
        } else {
            format!(": {}", choices.join("; "))
        }
    )
}

/// "Not available" for a figure or panel that the profile's tests cannot
/// draw.
fn too_few(what: &str, why: String) -> Block {
    Block::Missing {
        what: what.into(),
        reason: format!("the profile that ran has too few points for it ({why})"),
    }
}

/// Finite (x, y) points of tests.
fn points(sum: &Sum, ts: &[&Test], x: &dyn Fn(&Test) -> f64, y: &Column) -> Vec<(f64, f64)> {
    ts.iter()
        .map(|t| (x(t), sum.v(y, t)))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect()
}

fn no_several_m(sum: &Sum) -> String {
    format!(
        "M* ∈ {{{}}}: no α has two M* values",
        list(&sum.mixture_m())
    )
}

/// sin φ* at α = 0 and α = 1 (means over their tests).
fn ends(sum: &Sum) -> (Option<f64>, Option<f64>) {
    (
        sum.mean(&summary::SINPHI_STAR, &sum.at(0.0, None)),
        sum.mean(&summary::SINPHI_STAR, &sum.at(1.0, None)),
    )
}

/// Mixture tests at α = 0.5 (Figs 13–15), and their M* values.
fn half(sum: &Sum) -> (Vec<&Test>, Vec<f64>) {
    let ts = sum.select(|t| t.mixture() && is(t.alpha, 0.5));
    let ms = distinct(ts.iter().map(|t| t.m_star));
    (ts, ms)
}

/// ½ Σ_γ a_γ^ξ of contact type ξ (0 dd, 1 dr, 2 rr): eq (13)'s estimate of q_ξ/p.
fn half_sum_partial(sum: &Sum, t: &Test, xi: usize) -> f64 {
    0.5 * ANIS.iter().map(|a| sum.v(a.partial[xi], t)).sum::<f64>()
}

fn half_sum(sum: &Sum, t: &Test, fit: bool) -> f64 {
    0.5 * ANIS
        .iter()
        .map(|a| sum.v(if fit { a.fit } else { a.tensor }, t))
        .sum::<f64>()
}

fn partial_sum(sum: &Sum, t: &Test) -> f64 {
    TYPES.iter().map(|(_, _, q)| sum.v(q, t)).sum()
}

/// The tests of the segregated end at α.
fn seg_tests(sum: &Sum, a: f64) -> Option<Vec<&Test>> {
    sum.segregated(a).map(|m| sum.at(a, Some(m)))
}
