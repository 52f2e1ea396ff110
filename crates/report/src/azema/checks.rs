//! The checks of spec §6.3 "Azéma" and the reference statements of C.4
//! beside ours, with the rules that are ours (the two methods' agreement,
//! the trends, the reduced profiles' loading rate).

use super::*;

/// The rule of the two methods' agreement (ours): after the known
/// second-order difference of their definitions ([`tensor_of_fits`]), the
/// tensor method and the harmonic fits differ by less than this in every
/// anisotropy; what remains are the higher harmonics that (6) leaves out.
pub(super) const METHODS_AGREE: f64 = 0.03;

/// Steps against a rising trend that count as noise (C.4 trends).
pub(super) const TREND_NOISE: f64 = 0.02;

/// What the tensor method (A2) gives for contacts whose distributions are
/// exactly the harmonic forms (6) with the fitted anisotropies (coaxial, in
/// the stress's frame): integrating (6) gives tr χ^l = ⟨ℓ_n⟩(1 + a_c a_ln/2)
/// and 2(χ^l₁ − χ^l₂) = ⟨ℓ_n⟩(a_c + a_ln + a_lt), so a_ln(A2) =
/// (a_c + a_ln)/(1 + a_c a_ln/2) − a_c and a_lt(A2) = a_lt/(1 + a_c a_ln/2),
/// and the same for the forces. The two methods agree to first order; this
/// is their known second-order difference (0.06 at a_c = a_fn = 0.4).
pub(super) fn tensor_of_fits(f: [f64; 5]) -> [f64; 5] {
    let [c, ln, lt, fnn, ft] = f;
    let (dl, df) = (1.0 + 0.5 * c * ln, 1.0 + 0.5 * c * fnn);
    [c, (c + ln) / dl - c, lt / dl, (c + fnn) / df - c, ft / df]
}

/// The two methods compared over every test: the largest raw difference
/// |a_x − a_x_fit| and the largest after [`tensor_of_fits`], each with its
/// anisotropy and test; `None` when a value is not finite (with the test).
pub(super) struct Methods {
    raw: (f64, &'static str, String),
    corrected: (f64, &'static str, String),
    nonfinite: Vec<String>,
}

pub(super) fn methods(sum: &Sum) -> Methods {
    let mut m = Methods {
        raw: (0.0, "", String::new()),
        corrected: (0.0, "", String::new()),
        nonfinite: vec![],
    };
    for t in &sum.tests {
        let tensor = ANIS.each_ref().map(|a| sum.v(a.tensor, t));
        let fits = ANIS.each_ref().map(|a| sum.v(a.fit, t));
        if tensor.iter().chain(&fits).any(|x| !x.is_finite()) {
            m.nonfinite.push(t.name.clone());
            continue;
        }
        let pred = tensor_of_fits(fits);
        for (k, a) in ANIS.iter().enumerate() {
            let raw = (tensor[k] - fits[k]).abs();
            let cor = (tensor[k] - pred[k]).abs();
            if raw > m.raw.0 {
                m.raw = (raw, a.name, t.name.clone());
            }
            if cor > m.corrected.0 {
                m.corrected = (cor, a.name, t.name.clone());
            }
        }
    }
    m
}

impl Methods {
    pub(super) fn ok(&self) -> bool {
        self.nonfinite.is_empty() && self.corrected.0 < METHODS_AGREE
    }
    pub(super) fn found(&self) -> String {
        if !self.nonfinite.is_empty() {
            return format!(
                "an anisotropy is not finite in {}",
                self.nonfinite.join(", ")
            );
        }
        let at = |(v, name, test): &(f64, &str, String)| {
            if name.is_empty() {
                sig(*v, 2)
            } else {
                format!("{} ({name}, {test})", sig(*v, 2))
            }
        };
        format!(
            "largest |a_x − a_x(A2 of the fits)| = {}; raw |a_x − a_x_fit| up to {}",
            at(&self.corrected),
            at(&self.raw)
        )
    }
}

/// A rule that every test of `subset` must pass: the worst value (largest
/// `bad`) with its test, whether all pass; a value that is not finite
/// fails; not testable (with `none`) when the subset is empty.
pub(super) fn every(
    subset: &[&Test],
    value: impl Fn(&Test) -> f64,
    bad: impl Fn(f64) -> f64,
    pass: impl Fn(f64) -> bool,
    name: &str,
    none: &str,
) -> (String, Option<bool>) {
    if subset.is_empty() {
        return (none.into(), None);
    }
    let nonfinite: Vec<&str> = subset
        .iter()
        .filter(|t| !value(t).is_finite())
        .map(|t| t.name.as_str())
        .collect();
    if !nonfinite.is_empty() {
        return (
            format!("{name} not finite in {}", nonfinite.join(", ")),
            Some(false),
        );
    }
    let worst = subset
        .iter()
        .max_by(|a, b| bad(value(a)).total_cmp(&bad(value(b))))
        .unwrap();
    let n = subset.len();
    (
        format!(
            "{n} test{}; worst {name} = {} ({})",
            if n == 1 { "" } else { "s" },
            sig(value(worst), 3),
            worst.name
        ),
        Some(subset.iter().all(|t| pass(value(t)))),
    )
}

/// Whether a trend rises from its first to its last point with no step
/// down larger than the noise; `None` with fewer than two points.
pub(super) fn rises(pts: &[(f64, f64)]) -> Option<bool> {
    (pts.len() >= 2).then(|| {
        pts.last().unwrap().1 > pts[0].1 && pts.windows(2).all(|w| w[1].1 - w[0].1 > -TREND_NOISE)
    })
}

pub(super) fn trend(pts: &[(f64, f64)], x: &str) -> String {
    pts.iter()
        .map(|(a, y)| format!("{} at {x} {}", sig(*y, 3), tick(*a)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The inertial-number limit of a profile: the paper's quasi-static
/// criterion (C.2) for the paper profile (and an unknown one); the reduced
/// profiles load at I = 10⁻³ (quick) and 5×10⁻³ (smoke) by design (spec
/// §6.3), so their limit is twice that (ε̇ = ẏ/y rises as the box shortens).
pub(super) fn inertial_limit(profile: Option<&str>) -> (f64, String) {
    match profile {
        Some("quick") => (
            2e-3,
            "quick loads at I = 10⁻³ (§6.3): I_max < 2×10⁻³".into(),
        ),
        Some("smoke") => (
            1e-2,
            "smoke loads at I = 5×10⁻³ (§6.3): I_max < 10⁻²".into(),
        ),
        _ => (1e-3, "I_max < 10⁻³ (C.2, eq 4)".into()),
    }
}

/// The checks of spec §6.3 "Azéma" (smoke and quick) and C.4, each ✔, ✘
/// or not testable (with the reason) from these results.
pub(super) fn checks(sum: &Sum, profile: Option<&str>) -> ReportTable {
    let mut rows = vec![];
    let mut check = |name: String, (found, ok): (String, Option<bool>)| {
        rows.push(vec![name, found, crate::verdict(ok)]);
    };
    let all = sum.select(|_| true);
    // 1. strength ratio
    let (lo, hi, rule) = if is_paper(profile) {
        (1.25, 1.55, "C.4, paper")
    } else {
        (1.2, 1.6, "§6.3 quick; C.4 gives 1.25–1.55 for the paper")
    };
    check(
        format!("strength ratio sin φ*(α = 1)/sin φ*(α = 0) in {lo}–{hi} ({rule})"),
        match ends(sum) {
            (Some(s0), Some(s1)) => {
                let r = s1 / s0;
                (
                    format!("{} / {} = {}", sig(s1, 3), sig(s0, 3), sig(r, 3)),
                    Some(r.is_finite() && (lo..=hi).contains(&r)),
                )
            }
            (a, b) => (
                format!(
                    "no test at α = {} in these results",
                    match (a, b) {
                        (None, None) => "0 and α = 1",
                        (None, _) => "0",
                        _ => "1",
                    }
                ),
                None,
            ),
        },
    );
    // 2. M*-independence at α = 0.5
    let seg = sum.segregated(0.5);
    let s_hom = sum.mean(&summary::SINPHI_STAR, &sum.at(0.5, Some(0.0)));
    let s_seg = seg.and_then(|m| sum.mean(&summary::SINPHI_STAR, &sum.at(0.5, Some(m))));
    check(
        "|sin φ*(α = 0.5, M* = 0) − sin φ*(α = 0.5, M* = 1)| < 0.04 (§6.3; M* = 1: the largest M*, ≥ 0.97)".into(),
        match (s_hom, s_seg) {
            (Some(a), Some(b)) => (
                format!("{} vs {} (M* = {}): Δ = {}", sig(a, 3), sig(b, 3), tick(seg.unwrap_or(f64::NAN)), sig((a - b).abs(), 2)),
                Some((a - b).abs() < 0.04),
            ),
            _ => (
                format!(
                    "needs α = 0.5 at M* = 0 and at M* ≥ 0.97; these results have M* {{{}}} at α = 0.5",
                    list(&sum.m_at(0.5))
                ),
                None,
            ),
        },
    );
    // 3. a_ln sign
    check(
        "a_ln < 0 for every test with α ≥ 0.5 (tensor method; §6.3, C.4)".into(),
        every(
            &sum.select(|t| t.alpha >= 0.5 - SAME),
            |t| sum.v(&summary::A_LN, t),
            |v| v,
            |v| v < 0.0,
            "a_ln",
            "no test with α ≥ 0.5 in these results",
        ),
    );
    // 4. k_dr when segregated
    check(
        "k_dr < 0.1 in segregated mixtures (0 < α < 1, M* ≥ 0.97; §6.3)".into(),
        every(
            &sum.select(|t| t.mixture() && t.m_star >= SEGREGATED - SAME),
            |t| sum.v(&summary::K_DR, t),
            |v| v,
            |v| v < 0.1,
            "k_dr",
            "no mixture with M* ≥ 0.97 in these results",
        ),
    );
    // 5. partial strengths add up
    check(
        "partial strengths add up: |q_dd/p + q_dr/p + q_rr/p − sin φ*| < 10⁻⁶, every test (§6.3, C.4, eq 12)".into(),
        every(
            &all,
            |t| (partial_sum(sum, t) - sum.v(&summary::SINPHI_STAR, t)).abs(),
            |v| v,
            |v| v < 1e-6,
            "|Σ − sin φ*|",
            "no test",
        ),
    );
    // 6. two-point side contacts
    check(
        "side–side rcr–rcr contacts produce two points: two_point > 0, every test with α > 0 (§6.3 smoke, C.2)".into(),
        every(
            &sum.select(|t| t.alpha > SAME),
            |t| sum.v(&summary::TWO_POINT, t),
            |v| -v,
            |v| v > 0.0,
            "two-point fraction",
            "no test with rcr (α > 0) in these results",
        ),
    );
    // 7. contact stress = wall stress
    check(
        "contact stress matches the wall stress: |σ_c − σ_w|/p < 0.03 in the static packing at the start of the test (σ_c the assembly's, wall contacts included), every test (§6.3 smoke)".into(),
        every(
            &all,
            |t| sum.v(&summary::STRESS_MATCH, t),
            |v| v,
            |v| v < 0.03,
            "|σ_c − σ_w|/p",
            "no test",
        ),
    );
    // 8. construction
    check(
        "construction reaches the homogeneity: |M − M*| < 0.01, every test with 0 < α < 1 (§6.3 smoke, C.1)".into(),
        every(
            &sum.select(|t| t.mixture()),
            |t| (sum.v(&summary::M_REACHED, t) - t.m_star).abs(),
            |v| v,
            |v| v < 0.01,
            "|M − M*|",
            "no mixture (0 < α < 1) in these results",
        ),
    );
    // 9. eq (8)
    let (found, ok) = every(
        &all,
        |t| {
            let s = sum.v(&summary::SINPHI_STAR, t);
            ((s - half_sum(sum, t, false)) / s).abs()
        },
        |v| v,
        |v| v < 0.1,
        "|sin φ* − ½Σa|/sin φ*",
        "no test",
    );
    let fits = all
        .iter()
        .map(|t| {
            let s = sum.v(&summary::SINPHI_STAR, t);
            ((s - half_sum(sum, t, true)) / s).abs()
        })
        .fold(f64::NEG_INFINITY, f64::max);
    check(
        "eq (8): sin φ* ≈ ½(a_c + a_ln + a_lt + a_fn + a_ft) within 10 % (tensor method; C.4)"
            .into(),
        (
            format!("{found}; harmonic fits: worst {}", sig(fits, 3)),
            ok,
        ),
    );
    // 10. both methods
    let m = methods(sum);
    check(
        format!(
            "tensor method (A2) and harmonic fits of (6) agree: |a_x − a_x(A2 of the fits)| < {METHODS_AGREE} for each x and test (ours: the fits mapped through (A2) as if the contacts followed (6) exactly, which removes the cross term a_c·a_x/2 of the tensor ratios)"
        ),
        (m.found(), Some(m.ok())),
    );
    // 11. quasi-static
    let (limit, rule) = inertial_limit(profile);
    check(
        format!("quasi-static: {rule}, every test"),
        every(
            &all,
            |t| sum.v(&summary::INERTIAL_MAX, t),
            |v| v,
            |v| v < limit,
            "I_max",
            "no test",
        ),
    );
    ReportTable {
        id: "azema-checks".into(),
        caption: "Azéma checks (spec §6.3 smoke/quick and C.4), from these results".into(),
        header: ["check", "found", "verdict"].map(String::from).to_vec(),
        rows,
        note: None,
    }
}

/// The reference statements of C.4 beside ours.
pub(super) fn reference_table(sum: &Sum, profile: Option<&str>) -> ReportTable {
    let mut rows = vec![];
    let mut row = |what: &str, (ours, ok): (String, Option<bool>), reference: &str| {
        rows.push(vec![
            what.to_string(),
            ours,
            reference.to_string(),
            crate::verdict(ok),
        ]);
    };
    let all = sum.select(|_| true);
    row(
        "ρ falls from ρ_iso to ρ* (Fig. 4)",
        every(
            &all,
            |t| sum.v(&summary::RHO_STAR, t) - sum.v(&summary::RHO_ISO, t),
            |v| v,
            |v| v < 0.0,
            "ρ* − ρ_iso",
            "no test",
        ),
        "ρ decreases from ρ_iso to ρ*; ρ* reached by ε_q ≈ 0.4",
    );
    // sin φ* linear in α, per M* group
    let fits: Vec<(String, usize, f64)> = sum
        .m_groups()
        .into_iter()
        .filter_map(|(label, ts)| {
            let pts = points(sum, &ts, &|t| t.alpha, &summary::SINPHI_STAR);
            let n = distinct(pts.iter().map(|p| p.0)).len();
            let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
            (n >= 3)
                .then(|| linear_fit(&x, &y).ok())
                .flatten()
                .map(|f| (label, n, f.r2))
        })
        .collect();
    row(
        "sin φ* nearly linear in α, for all M* (Fig. 5)",
        if fits.is_empty() {
            (
                format!(
                    "needs 3 values of α at one M*; these results have α {{{}}}",
                    list(&sum.alphas())
                ),
                None,
            )
        } else {
            (
                fits.iter()
                    .map(|(l, n, r2)| format!("{l}: R² = {} ({n} α)", sig(*r2, 3)))
                    .collect::<Vec<_>>()
                    .join("; "),
                Some(fits.iter().all(|f| f.2 > 0.9)),
            )
        },
        "linear fit R² > 0.9",
    );
    let several = sum.several_m();
    let spreads: Vec<(f64, f64)> = several
        .iter()
        .map(|&a| {
            let v: Vec<f64> = sum
                .m_at(a)
                .into_iter()
                .filter_map(|m| sum.mean(&summary::SINPHI_STAR, &sum.at(a, Some(m))))
                .collect();
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            (a, hi - lo)
        })
        .collect();
    row(
        "sin φ* independent of M* at fixed α (Fig. 5b)",
        if spreads.is_empty() {
            (no_several_m(sum), None)
        } else {
            (
                spreads
                    .iter()
                    .map(|(a, s)| format!("α {}: spread {}", tick(*a), sig(*s, 2)))
                    .collect::<Vec<_>>()
                    .join("; "),
                Some(spreads.iter().all(|s| s.1 <= 0.03)),
            )
        },
        "spread over M* ≤ 0.03 (paper: within error bars)",
    );
    let (s0, s1) = ends(sum);
    row(
        "sin φ*(α = 1)/sin φ*(α = 0) (§II.B: rcr with η = 0.7 ≈ 40 % stronger)",
        match (s0, s1) {
            (Some(a), Some(b)) => (sig(b / a, 3), Some((1.25..=1.55).contains(&(b / a)))),
            _ => ("needs α = 0 and α = 1".into(), None),
        },
        "≈ 1.4; 1.25–1.55",
    );
    row(
        "sin φ* of disks (α = 0), μ = 0.5",
        match s0 {
            Some(a) => (
                format!(
                    "{}{}",
                    sig(a, 3),
                    s1.map_or(String::new(), |b| format!(" (rcr, α = 1: {})", sig(b, 3)))
                ),
                Some((0.22..=0.30).contains(&a)),
            ),
            None => ("no test at α = 0".into(), None),
        },
        "[recall, not in the seed] ≈ 0.25–0.28 in CD (rcr ≈ 0.35–0.39); disks 0.22–0.30",
    );
    let r0 = sum.mean(&summary::RHO_STAR, &sum.at(0.0, None));
    row(
        "ρ* nearly independent of α and M* (Fig. 6)",
        match r0 {
            Some(r0) => every(
                &all,
                |t| (sum.v(&summary::RHO_STAR, t) - r0).abs(),
                |v| v,
                |v| v < 0.02,
                "|ρ* − ρ*(0)|",
                "no test",
            ),
            None => ("no test at α = 0".into(), None),
        },
        "|ρ*(α) − ρ*(0)| < 0.02; typical ≈ 0.80–0.82 [recall]",
    );
    let a_c = sum.per_alpha(&summary::A_C);
    let positive = all.iter().all(|t| sum.v(&summary::A_C, t) > 0.0);
    row(
        "a_c positive and rising with α (Fig. 9)",
        (
            format!("mean over M*: {}", trend(&a_c, "α")),
            rises(&a_c).map(|r| r && positive),
        ),
        "positive, increases with α, nearly independent of M* (trend; steps down < 0.02 count as noise)",
    );
    row(
        "a_ln and a_lt negative for α ≥ 0.5 (Fig. 10)",
        every(
            &sum.select(|t| t.alpha >= 0.5 - SAME),
            |t| sum.v(&summary::A_LN, t).max(sum.v(&summary::A_LT, t)),
            |v| v,
            |v| v < 0.0,
            "max(a_ln, a_lt)",
            "no test with α ≥ 0.5",
        ),
        "small, negative, |·| increases with α; sign negative for α ≥ 0.5",
    );
    let (a_fn, a_ft) = (sum.per_alpha(&summary::A_FN), sum.per_alpha(&summary::A_FT));
    row(
        "a_fn and a_ft rise with α (Fig. 11)",
        (
            format!("a_fn: {}; a_ft: {}", trend(&a_fn, "α"), trend(&a_ft, "α")),
            rises(&a_fn).zip(rises(&a_ft)).map(|(a, b)| a && b),
        ),
        "both increase with α, independent of M* (trend)",
    );
    row(
        "a_ft + a_ln + a_lt ≈ 0 (Fig. 11)",
        every(
            &all,
            |t| {
                (sum.v(&summary::A_FT, t) + sum.v(&summary::A_LN, t) + sum.v(&summary::A_LT, t))
                    .abs()
            },
            |v| v,
            |v| v < 0.05,
            "|a_ft + a_ln + a_lt|",
            "no test",
        ),
        "|a_ft + a_ln + a_lt| < 0.05, so sin φ* ≈ ½(a_c + a_fn)",
    );
    // contact types at α = 0.5
    let k_at = |ts: &[&Test], want: [f64; 3]| -> (String, Option<bool>) {
        let got: Vec<Option<f64>> = TYPES.iter().map(|(_, k, _)| sum.mean(k, ts)).collect();
        if got.iter().any(|g| g.is_none()) {
            return ("no such test".into(), None);
        }
        let got: Vec<f64> = got.into_iter().flatten().collect();
        (
            TYPES
                .iter()
                .zip(&got)
                .map(|((n, _, _), g)| format!("k_{n} {}", sig(*g, 2)))
                .collect::<Vec<_>>()
                .join(", "),
            Some(
                got.iter()
                    .zip(want)
                    .all(|(g, w)| (g - w).abs() <= 0.05 + 1e-9),
            ),
        )
    };
    row(
        "contact types, α = 0.5, M* = 0 (Fig. 13)",
        k_at(&sum.at(0.5, Some(0.0)), [0.25, 0.5, 0.2]),
        "k_dd 0.25, k_dr 0.5, k_rr 0.2 (±0.05)",
    );
    row(
        "contact types, α = 0.5, M* = 1 (largest M* ≥ 0.97; Fig. 13)",
        match seg_tests(sum, 0.5) {
            Some(ts) => k_at(&ts, [0.45, 0.0, 0.55]),
            None => ("no test at α = 0.5 with M* ≥ 0.97".into(), None),
        },
        "k_dd 0.45, k_dr ≈ 0, k_rr 0.55 (±0.05)",
    );
    row(
        "k_dd > k_rr for M* < 0.6 at α = 0.5 (Fig. 13)",
        every(
            &sum.select(|t| t.mixture() && is(t.alpha, 0.5) && t.m_star < 0.6),
            |t| sum.v(&summary::K_DD, t) - sum.v(&summary::K_RR, t),
            |v| -v,
            |v| v > 0.0,
            "k_dd − k_rr",
            "no test at α = 0.5 with M* < 0.6",
        ),
        "k_dd > k_rr for M* < 0.6",
    );
    let m0 = sum.select(|t| t.mixture() && is(t.m_star, 0.0));
    let mut parts = vec![];
    let mut oks = vec![];
    for (a, want) in [(0.1, 0.8), (0.9, 0.05)] {
        if let Some(k) = sum.mean(&summary::K_DD, &sum.at(a, Some(0.0))) {
            parts.push(format!("k_dd(α = {a}) = {}", sig(k, 2)));
            oks.push((k - want).abs() <= 0.05 + 1e-9);
        } else {
            parts.push(format!("α = {a} not run"));
        }
    }
    let band: Vec<&Test> = m0
        .iter()
        .copied()
        .filter(|t| t.alpha >= 0.1 - SAME && t.alpha <= 0.9 + SAME)
        .collect();
    if !band.is_empty() {
        let (found, ok) = every(
            &band,
            |t| sum.v(&summary::K_DR, t),
            |v| (v - 0.35).abs(),
            |v| (0.15..=0.55).contains(&v),
            "k_dr",
            "",
        );
        parts.push(format!("k_dr: {found}"));
        oks.extend(ok);
    }
    row(
        "contact types against α at M* = 0 (Fig. 13)",
        (
            parts.join("; "),
            (!oks.is_empty()).then(|| oks.iter().all(|&o| o)),
        ),
        "k_dd 0.8 (α = 0.1) → 0.05 (α = 0.9); k_dr between 0.2 and 0.5 (±0.05)",
    );
    // partial anisotropies and strengths at α = 0.5 against M*
    let (ts, ms) = half(sum);
    let ends_half = (ms.len() >= 2).then(|| {
        let first: Vec<&Test> = ts.iter().copied().filter(|t| is(t.m_star, ms[0])).collect();
        let last: Vec<&Test> = ts
            .iter()
            .copied()
            .filter(|t| is(t.m_star, *ms.last().unwrap()))
            .collect();
        (first, last)
    });
    let mean_of = |ts: &[&Test], f: &dyn Fn(&Test) -> f64| -> f64 {
        ts.iter().map(|t| f(t)).sum::<f64>() / ts.len() as f64
    };
    row(
        "partial anisotropies at α = 0.5: dr falls, rr rises with M* (Fig. 14; ½Σ_γ a_γ^ξ, lowest vs highest M*)",
        match &ends_half {
            Some((first, last)) => {
                let s = |xi: usize, ts: &[&Test]| mean_of(ts, &|t| half_sum_partial(sum, t, xi));
                let (dd0, dd1, dr0, dr1, rr0, rr1) = (
                    s(0, first),
                    s(0, last),
                    s(1, first),
                    s(1, last),
                    s(2, first),
                    s(2, last),
                );
                (
                    format!(
                        "M* {} → {}: dd {} → {}, dr {} → {}, rr {} → {}, dr + rr {} → {}",
                        tick(ms[0]),
                        tick(*ms.last().unwrap()),
                        sig(dd0, 2),
                        sig(dd1, 2),
                        sig(dr0, 2),
                        sig(dr1, 2),
                        sig(rr0, 2),
                        sig(rr1, 2),
                        sig(dr0 + rr0, 2),
                        sig(dr1 + rr1, 2)
                    ),
                    Some(dr1 < dr0 && rr1 > rr0),
                )
            }
            None => (format!("M* at α = 0.5: {{{}}}; needs two", list(&ms)), None),
        },
        "dd constant; dr decrease; rr increase; a^dr + a^rr ≈ const (trends)",
    );
    row(
        "a_ft^rr > a_ft^dr + a_ft^dd in nearly segregated packings (α = 0.5; Fig. 14)",
        match seg_tests(sum, 0.5) {
            Some(ts) => every(
                &ts,
                |t| {
                    sum.v(&summary::A_FT_RR, t)
                        - sum.v(&summary::A_FT_DR, t)
                        - sum.v(&summary::A_FT_DD, t)
                },
                |v| -v,
                |v| v > 0.0,
                "a_ft^rr − a_ft^dr − a_ft^dd",
                "",
            ),
            None => ("no test at α = 0.5 with M* ≥ 0.97".into(), None),
        },
        "a_ft^rr > a_ft^dr + a_ft^dd",
    );
    row(
        "partial strengths at α = 0.5: q_dr/p falls, q_rr/p rises with M* (Fig. 15)",
        match &ends_half {
            Some((first, last)) => {
                let q = |c: &Column, ts: &[&Test]| mean_of(ts, &|t| sum.v(c, t));
                let (dd0, dd1) = (q(&summary::SINPHI_DD, first), q(&summary::SINPHI_DD, last));
                let (dr0, dr1) = (q(&summary::SINPHI_DR, first), q(&summary::SINPHI_DR, last));
                let (rr0, rr1) = (q(&summary::SINPHI_RR, first), q(&summary::SINPHI_RR, last));
                (
                    format!(
                        "q_dd/p {} → {}, q_dr/p {} → {}, q_rr/p {} → {}",
                        sig(dd0, 2),
                        sig(dd1, 2),
                        sig(dr0, 2),
                        sig(dr1, 2),
                        sig(rr0, 2),
                        sig(rr1, 2)
                    ),
                    Some(dr1 < dr0 && rr1 > rr0),
                )
            }
            None => (format!("M* at α = 0.5: {{{}}}; needs two", list(&ms)), None),
        },
        "q_dd/p ≈ constant; q_dr/p → 0 for segregated; q_rr/p rises, compensating",
    );
    row(
        "eq (13): q_ξ/p ≈ ½ Σ_γ a_γ^ξ (every test and type; ours: within 0.1 sin φ*, eq (8)'s 10 % of the whole)",
        every(
            &all,
            |t| {
                let s = sum.v(&summary::SINPHI_STAR, t);
                (0..3)
                    .map(|xi| (sum.v(TYPES[xi].2, t) - half_sum_partial(sum, t, xi)).abs())
                    .fold(0.0, f64::max)
                    / s
            },
            |v| v,
            |v| v < 0.1,
            "max_ξ |q_ξ/p − ½Σa^ξ| / sin φ*",
            "no test",
        ),
        "eq (13) verified",
    );
    ReportTable {
        id: "azema-reference".into(),
        caption: format!(
            "Azéma: the reference statements of spec C.4 (seed S3; [recall] values are not in the seed) beside ours{}",
            if is_paper(profile) {
                String::new()
            } else {
                " — a reduced profile: fewer particles (noise ±0.02–0.03 in q/p) and a softer substitute, so compare trends, not values".into()
            }
        ),
        header: ["C.4 statement", "ours", "reference (C.4)", "agrees"]
            .map(String::from)
            .to_vec(),
        rows,
        note: None,
    }
}
