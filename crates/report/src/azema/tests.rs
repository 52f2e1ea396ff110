//! Synthetic summary and series tables in a temporary `results/azema/`,
//! rendered: the checks come out ✔, ✘ and not testable as the data says.

use super::checks::tensor_of_fits;
use super::*;
use crate::Results;
use std::path::{Path, PathBuf};
use store::table::{Cell, TableWriter};

static DECL: contract::StudyDecl = contract::StudyDecl {
    name: "azema",
    title: "Azéma (test)",
    summary: "synthetic",
    params: &[],
    tables: contract::azema::PUBLISHED,
};

/// A test: α, M*, and values that replace the consistent defaults.
type Spec<'a> = (f64, f64, &'a [(&'a str, f64)]);

/// The quick profile's four tests.
const QUICK: [Spec<'static>; 4] = [
    (0.0, 0.0, &[]),
    (1.0, 0.0, &[]),
    (0.5, 0.0, &[]),
    (0.5, 1.0, &[]),
];

/// A steady state that passes every check: sin φ* linear in α (ratio
/// 1.42), harmonic fits mapped exactly through (A2), contact types of
/// a random or segregated mixture, partials in proportion to them.
/// The overrides replace values; the partial strengths follow sin φ*
/// and the k's unless they are overridden themselves.
fn summary_values(alpha: f64, m: f64, over: &[(&str, f64)]) -> BTreeMap<&'static str, f64> {
    let mut v = BTreeMap::new();
    let fits = [
        0.3 + 0.12 * alpha,
        -0.1 * alpha,
        -0.05 * alpha,
        0.22 + 0.1 * alpha,
        0.15 * alpha,
    ];
    let tensor = tensor_of_fits(fits);
    for (k, a) in ANIS.iter().enumerate() {
        v.insert(a.fit.name, fits[k]);
        v.insert(a.tensor.name, tensor[k]);
    }
    let mix = alpha * (1.0 - alpha);
    let k = [
        (1.0 - alpha).powi(2) + mix * m,
        2.0 * mix * (1.0 - m),
        alpha * alpha + mix * m,
    ];
    for (xi, (_, kc, _)) in TYPES.iter().enumerate() {
        v.insert(kc.name, k[xi]);
    }
    for a in &ANIS {
        for xi in 0..3 {
            let share = if a.name == "a_lt" {
                if xi == 0 || k[1] + k[2] == 0.0 {
                    0.0
                } else {
                    k[xi] / (k[1] + k[2])
                }
            } else {
                k[xi]
            };
            v.insert(a.partial[xi].name, v[a.tensor.name] * share);
        }
    }
    let named = [
        (&summary::ALPHA, alpha),
        (&summary::M_STAR, m),
        (
            &summary::M_REACHED,
            if alpha > 0.0 && alpha < 1.0 {
                m + 0.002
            } else {
                f64::NAN
            },
        ),
        (&summary::N_P, 1500.0),
        (&summary::RHO_ISO, 0.84),
        (&summary::Z_ISO, 4.0),
        (&summary::SINPHI_STAR, 0.26 + 0.11 * alpha),
        (&summary::SINPHI_PEAK, 0.31 + 0.11 * alpha),
        (&summary::RHO_STAR, 0.81),
        (&summary::Z_STAR, 3.6),
        (&summary::STRESS_MATCH, 0.01),
        (&summary::TWO_POINT, if alpha > 0.0 { 0.3 } else { 0.0 }),
        (&summary::INERTIAL_MAX, 8e-4),
        (&summary::STEADY_FROM, 0.3),
        (&summary::EPS_Q_END, 0.5),
    ];
    for (c, x) in named {
        v.insert(c.name, x);
    }
    for &(name, x) in over {
        let c = summary::TABLE.columns.iter().find(|c| c.name == name);
        v.insert(c.unwrap_or_else(|| panic!("no column {name}")).name, x);
    }
    let star = v[summary::SINPHI_STAR.name];
    let (k0, k1) = (v[summary::K_DD.name], v[summary::K_DR.name]);
    let partial = [star * k0, star * k1, star - star * k0 - star * k1];
    for (xi, (_, _, q)) in TYPES.iter().enumerate() {
        if !over.iter().any(|(n, _)| *n == q.name) {
            v.insert(q.name, partial[xi]);
        }
    }
    v
}

fn name(alpha: f64, m: f64) -> String {
    format!("a{alpha:.2}_m{m:.2}")
}

fn row(decl: &contract::TableDecl, test: &str, v: &BTreeMap<&str, f64>) -> Vec<Cell> {
    decl.columns
        .iter()
        .map(|c| match c.ty {
            store::ColType::Str => Cell::Str(test.to_string()),
            store::ColType::U64 => Cell::U64(v[c.name] as u64),
            _ => Cell::F64(v[c.name]),
        })
        .collect()
}

/// `results/azema/` with the summary and series of `specs`, and the
/// summary's provenance naming `profile`.
fn results(tag: &str, specs: &[Spec], profile: Option<&str>) -> PathBuf {
    let root = std::env::temp_dir().join(format!("repro-azema-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let dir = root.join("results/azema");
    std::fs::create_dir_all(&dir).unwrap();
    let mut sw =
        TableWriter::create(&dir.join("summary.parquet"), summary::TABLE.schema(), &[]).unwrap();
    let mut cw =
        TableWriter::create(&dir.join("series.parquet"), series::TABLE.schema(), &[]).unwrap();
    for &(alpha, m, over) in specs {
        let v = summary_values(alpha, m, over);
        let test = name(alpha, m);
        sw.push(&row(&summary::TABLE, &test, &v)).unwrap();
        let (star, r_iso, r_star) = (
            v[summary::SINPHI_STAR.name],
            v[summary::RHO_ISO.name],
            v[summary::RHO_STAR.name],
        );
        for k in 0..=10 {
            let e = 0.05 * k as f64;
            let q = star * (1.0 + 0.3 * (-e / 0.1).exp()) * (1.0 - (-e / 0.01).exp());
            let mut w = v.clone();
            let p = 1e4;
            for (c, x) in [
                (&series::EPS_Q, e),
                (&series::EPS_1, 0.5 * e),
                (&series::EPS_2, -0.5 * e),
                (&series::SINPHI, q),
                (&series::P, p),
                (&series::RHO, r_star + (r_iso - r_star) * (-e / 0.1).exp()),
                (&series::Z, 3.6),
                (&series::WALL_SIGMA_1, p * (1.0 + q)),
                (&series::WALL_SIGMA_2, p * (1.0 - q)),
                (&series::INERTIAL, 8e-4),
            ] {
                w.insert(c.name, x);
            }
            cw.push(&row(&series::TABLE, &test, &w)).unwrap();
        }
    }
    sw.finish().unwrap();
    cw.finish().unwrap();
    if let Some(p) = profile {
        let prov = serde_json::json!({
            "task": "azema/aggregate",
            "profile": p,
            "code_fingerprint": "test",
            "parameters": {},
        });
        std::fs::write(
            dir.join("summary.parquet.provenance.json"),
            prov.to_string(),
        )
        .unwrap();
    }
    root.join("results")
}

fn render(results: &Path) -> Section {
    section(&SectionInput {
        decl: &DECL,
        experiment: "azema",
        results: Results::new(results, "azema"),
    })
}

fn table<'s>(s: &'s Section, id: &str) -> &'s ReportTable {
    s.blocks
        .iter()
        .find_map(|b| match b {
            Block::Table(t) if t.id == id => Some(t),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no table {id}"))
}

/// The (found, verdict) of the row of table `id` whose first cell contains `key`.
fn verdict(s: &Section, id: &str, key: &str) -> (String, String) {
    let t = table(s, id);
    let r = t
        .rows
        .iter()
        .find(|r| r[0].contains(key))
        .unwrap_or_else(|| panic!("no row {key:?} in {id}: {:#?}", t.rows));
    (r[1].clone(), r.last().unwrap().clone())
}

fn missing(s: &Section) -> Vec<String> {
    s.blocks
        .iter()
        .filter_map(|b| match b {
            Block::Missing { what, reason } => Some(format!("{what}: {reason}")),
            _ => None,
        })
        .collect()
}

fn figures(s: &Section) -> Vec<String> {
    s.blocks
        .iter()
        .filter_map(|b| match b {
            Block::Figure(f) => Some(f.id.clone()),
            _ => None,
        })
        .collect()
}

const NOT_TESTABLE: &str = "not testable in this profile";

#[test]
fn quick_results_pass_every_check_and_draw_every_figure() {
    let r = results("quick", &QUICK, Some("quick"));
    let s = render(&r);
    for row in &table(&s, "azema-checks").rows {
        assert_eq!(row[2], "✔", "{row:?}");
    }
    for key in [
        "ρ falls",
        "nearly linear",
        "independent of M* at fixed α",
        "40 % stronger",
        "a_ln and a_lt negative",
        "a_ft + a_ln + a_lt",
        "M* = 0 (Fig. 13)",
        "eq (13)",
    ] {
        assert_eq!(verdict(&s, "azema-reference", key).1, "✔", "{key}");
    }
    assert!(missing(&s).is_empty(), "{:?}", missing(&s));
    let ids = figures(&s);
    for id in [
        "azema_fig4",
        "azema_fig5",
        "azema_fig6",
        "azema_fig9_alpha",
        "azema_fig9_mstar",
        "azema_fig10_alpha",
        "azema_fig11_mstar",
        "azema_fig13",
        "azema_fig14_fabric",
        "azema_fig14_forces",
        "azema_fig15",
    ] {
        assert!(ids.iter().any(|i| i == id), "no {id} in {ids:?}");
    }
    let text = s
        .blocks
        .iter()
        .filter_map(|b| match b {
            Block::Text(t) => Some(t.as_str()),
            _ => None,
        })
        .collect::<String>();
    assert!(text.contains("profile quick"), "{text}");
    assert!(text.contains("contact dynamics"), "{text}");
    assert!(text.contains("They agree"), "{text}");
    assert_eq!(table(&s, "azema-tests").rows.len(), 4);
    // the page draws every figure
    let out = r.parent().unwrap().join("report");
    let done = crate::page::write(&[s], &out).unwrap();
    assert_eq!(done.figures, ids.len());
    assert!(out.join("figures/azema_fig15.png").is_file());
}

#[test]
fn no_summary_is_not_run_yet() {
    let root = std::env::temp_dir().join(format!("repro-azema-{}-none", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("results/azema")).unwrap();
    let s = render(&root.join("results"));
    assert_eq!(s.blocks.len(), 1);
    let m = missing(&s);
    assert!(m[0].contains("not run yet"), "{m:?}");
    assert!(s.provenance.is_none());
}

#[test]
fn a_missing_test_makes_its_checks_not_testable_never_failed() {
    let specs = [(0.0, 0.0, &[][..]), (0.5, 0.0, &[][..])];
    let s = render(&results("no-rcr", &specs, Some("quick")));
    let (found, v) = verdict(&s, "azema-checks", "strength ratio");
    assert_eq!(v, NOT_TESTABLE);
    assert!(found.contains("no test at α = 1"), "{found}");
    let (found, v) = verdict(&s, "azema-checks", "M* = 1)| < 0.04");
    assert_eq!(v, NOT_TESTABLE);
    assert!(found.contains("M* {0} at α = 0.5"), "{found}");
    assert_eq!(verdict(&s, "azema-checks", "k_dr < 0.1").1, NOT_TESTABLE);
    for row in &table(&s, "azema-checks").rows {
        assert_ne!(row[2], "✘", "{row:?}");
    }
    // one M* per α: no figure against M*, one line each instead
    let m = missing(&s);
    assert!(
        m.iter()
            .any(|l| l.starts_with("Fig. 5b") && l.contains("too few points")),
        "{m:?}"
    );
    assert!(m.iter().any(|l| l.starts_with("Fig. 14")), "{m:?}");
    assert!(
        m.iter().any(|l| l.starts_with("Figs 9–11 against M*")),
        "{m:?}"
    );
    let ids = figures(&s);
    assert!(ids.contains(&"azema_fig4".to_string()));
    assert!(!ids.iter().any(|i| i.ends_with("_mstar")), "{ids:?}");
}

#[test]
fn a_smoke_run_of_one_test() {
    let specs = [(0.5, 0.0, &[("inertial_max", 4e-3)][..])];
    let s = render(&results("smoke", &specs, Some("smoke")));
    assert_eq!(
        verdict(&s, "azema-checks", "strength ratio").1,
        NOT_TESTABLE
    );
    for key in [
        "partial strengths add up",
        "two points",
        "wall stress",
        "construction",
        "quasi-static",
    ] {
        assert_eq!(verdict(&s, "azema-checks", key).1, "✔", "{key}");
    }
    assert_eq!(
        verdict(&s, "azema-reference", "nearly linear").1,
        NOT_TESTABLE
    );
}

#[test]
fn each_check_fails_on_data_that_breaks_it() {
    let cases: [(&str, Spec); 9] = [
        ("a_ln < 0", (0.5, 0.0, &[("a_ln", 0.02)])),
        ("k_dr < 0.1", (0.5, 1.0, &[("k_dr", 0.2)])),
        // 10⁻⁵ off the identity (the default q_rr/p is 0.315 × 0.25)
        (
            "partial strengths add up",
            (0.5, 0.0, &[("sinphi_rr", 0.07876)]),
        ),
        ("two points", (0.5, 0.0, &[("two_point", 0.0)])),
        ("wall stress", (0.0, 0.0, &[("stress_match", 0.05)])),
        ("construction", (0.5, 1.0, &[("M_reached", 0.98)])),
        ("eq (8)", (1.0, 0.0, &[("sinphi_star", 0.5)])),
        ("agree", (0.5, 0.0, &[("a_fn_fit", 0.35)])),
        ("quasi-static", (1.0, 0.0, &[("inertial_max", 3e-3)])),
    ];
    for (key, (alpha, m, over)) in cases {
        let specs: Vec<Spec> = QUICK
            .iter()
            .map(|&(a, mm, o)| {
                if a == alpha && mm == m {
                    (a, mm, over)
                } else {
                    (a, mm, o)
                }
            })
            .collect();
        let s = render(&results("fail", &specs, Some("quick")));
        let (found, v) = verdict(&s, "azema-checks", key);
        assert_eq!(v, "✘", "{key}: {found}");
    }
    // and a strength that depends on M*
    let specs = [
        QUICK[0],
        QUICK[1],
        QUICK[2],
        (0.5, 1.0, &[("sinphi_star", 0.37)][..]),
    ];
    let s = render(&results("fail", &specs, Some("quick")));
    assert_eq!(verdict(&s, "azema-checks", "M* = 1)| < 0.04").1, "✘");
}

#[test]
fn the_profile_sets_the_ratio_and_rate_rules() {
    // ratio 1.58: inside quick's 1.2–1.6, outside the paper's 1.25–1.55;
    // I_max 1.5×10⁻³: under quick's 2×10⁻³, over the paper's 10⁻³
    let over: &[(&str, f64)] = &[("sinphi_star", 0.26 * 1.58), ("inertial_max", 1.5e-3)];
    let specs = [QUICK[0], (1.0, 0.0, over), QUICK[2], QUICK[3]];
    let quick = render(&results("rule-quick", &specs, Some("quick")));
    let paper = render(&results("rule-paper", &specs, Some("paper")));
    for key in ["strength ratio", "quasi-static"] {
        assert_eq!(verdict(&quick, "azema-checks", key).1, "✔", "{key}");
        assert_eq!(verdict(&paper, "azema-checks", key).1, "✘", "{key}");
    }
    assert!(
        verdict(&paper, "azema-checks", "strength ratio")
            .0
            .contains("= 1.58")
    );
    // without provenance: the strict rate rule, and the page's cautious banner
    let none = render(&results("rule-none", &specs, None));
    assert!(none.provenance.is_none());
    assert_eq!(verdict(&none, "azema-checks", "quasi-static").1, "✘");
}

/// The rule of the methods' agreement on contacts that follow the
/// harmonic forms (6) exactly, measured by `analysis::fabric`: the fits
/// mapped through (A2) are the tensor method, the raw fits are not.
#[test]
fn the_fits_mapped_through_a2_are_the_tensor_method() {
    use analysis::fabric::{Contact2, fabric_2d, harmonic_fits_2d};
    use std::f64::consts::PI;
    let (ac, aln, alt, afn, aft) = (0.5, -0.1, -0.06, 0.4, 0.15);
    let n = 40_000;
    let contacts: Vec<Contact2> = (0..n)
        .map(|i| {
            // P(θ) = (1 + a_c cos 2θ)/π by its inverse distribution
            let u = (i as f64 + 0.5) / n as f64 * PI;
            let mut th = u;
            for _ in 0..40 {
                th -= (th + 0.5 * ac * (2.0 * th).sin() - u) / (1.0 + ac * (2.0 * th).cos());
            }
            let (nn, t) = ([th.cos(), th.sin()], [-th.sin(), th.cos()]);
            let (c2, s2) = ((2.0 * th).cos(), (2.0 * th).sin());
            let along = |a: f64, b: f64| [a * nn[0] + b * t[0], a * nn[1] + b * t[1]];
            Contact2 {
                normal: nn,
                branch: along(1.0 + aln * c2, -alt * s2),
                force: along(1.0 + afn * c2, -aft * s2),
                kind: 0,
            }
        })
        .collect();
    let fab = fabric_2d(&contacts, 1.0, 1).unwrap();
    let fits = harmonic_fits_2d(&contacts, 36, fab.theta_sigma).unwrap();
    let f = [fits.a_c, fits.a_ln, fits.a_lt, fits.a_fn, fits.a_ft].map(|h| h.along_sigma);
    for (got, want) in f.iter().zip([ac, aln, alt, afn, aft]) {
        assert!((got - want).abs() < 2e-3, "fit {got} vs {want}");
    }
    let t = fab.total;
    let tensor = [t.a_c, t.a_ln, t.a_lt, t.a_fn, t.a_ft];
    let pred = tensor_of_fits(f);
    for k in 0..5 {
        assert!(
            (tensor[k] - pred[k]).abs() < 2e-3,
            "{}: tensor {} vs mapped fits {}",
            ANIS[k].name,
            tensor[k],
            pred[k]
        );
    }
    // what the mapping removes: 0.08 in a_fn here
    assert!((tensor[3] - f[3]).abs() > 0.05);
}
