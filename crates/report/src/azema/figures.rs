//! The figures of the Azéma section (seed S3 Figs 4–6, 9–11, 13–15), each
//! drawn where the tests have the points for it.

use super::checks::{METHODS_AGREE, methods};
use super::*;

/// Fig. 4 draws every test up to this many; beyond, the pure packings and
/// the mixtures at the smallest M*.
pub(super) const MAX_CURVES: usize = 12;

/// `y` against α, one series per mixture M* (`prefix` before the M*).
pub(super) fn vs_alpha(sum: &Sum, y: &Column, prefix: &str) -> Vec<Series> {
    sum.m_groups()
        .into_iter()
        .map(|(label, ts)| {
            Series::ours(
                format!("{prefix}{label}"),
                points(sum, &ts, &|t| t.alpha, y),
                Mark::LinePoints,
            )
        })
        .collect()
}

/// `y` against M*, one series per mixture α with at least two M*.
pub(super) fn vs_m(sum: &Sum, y: &Column, prefix: &str) -> Vec<Series> {
    sum.several_m()
        .into_iter()
        .map(|a| {
            Series::ours(
                format!("{prefix}α = {}", tick(a)),
                points(sum, &sum.at(a, None), &|t| t.m_star, y),
                Mark::LinePoints,
            )
        })
        .collect()
}

pub(super) fn fig4(sum: &Sum, curves: Result<&Curves, &String>) -> Block {
    let c = match curves {
        Ok(c) => c,
        Err(reason) => {
            return Block::Missing {
                what: "Fig. 4 (q/p and ρ against ε_q)".into(),
                reason: reason.clone(),
            };
        }
    };
    let shown: Vec<&Test> = if sum.tests.len() <= MAX_CURVES {
        sum.tests.iter().collect()
    } else {
        let m0 = sum.mixture_m().first().copied();
        sum.select(|t| t.pure() || m0.is_some_and(|m| t.mixture() && is(t.m_star, m)))
    };
    let (eps, sp, rho) = (
        c.col(&series::EPS_Q),
        c.col(&series::SINPHI),
        c.col(&series::RHO),
    );
    let mut qp = vec![];
    let mut rh = vec![];
    let mut emax = f64::NEG_INFINITY;
    for t in &shown {
        let ks = c.rows(t);
        let pts = |y: &[f64]| -> Vec<(f64, f64)> {
            ks.iter()
                .map(|&k| (eps[k], y[k]))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect()
        };
        let a = pts(&sp);
        emax = a.iter().map(|p| p.0).fold(emax, f64::max);
        qp.push(Series::ours(t.label(), a, Mark::Line));
        rh.push(Series::ours(t.label(), pts(&rho), Mark::Line));
    }
    // C.4's plateau, over the part of [0.4, 0.6] these tests reach
    let plateau = |ss: &[Series]| -> Vec<Band> {
        let ys = ss.iter().flat_map(|s| s.points.iter().map(|p| p.1));
        let lo = ys.clone().fold(f64::INFINITY, f64::min);
        let hi = ys.fold(f64::NEG_INFINITY, f64::max);
        if emax > 0.4 && lo < hi {
            vec![Band {
                label: "C.4: plateau for ε_q ≥ 0.4 (the paper averages over 0.4–0.6)".into(),
                x: (0.4, emax.min(0.6)),
                y: (lo, hi),
            }]
        } else {
            vec![]
        }
    };
    let (bq, br) = (plateau(&qp), plateau(&rh));
    Block::Figure(Figure {
        id: "azema_fig4".into(),
        regenerates: "seed S3 Fig. 4: q/p and ρ against ε_q".into(),
        caption: format!(
            "q/p from the contact stress and the packing fraction against ε_q = ε₁ − ε₂, one line per test{}. C.4 (qualitative): a jump at ε_q = 0 (rigid, dense), a peak, then a decline to a plateau by ε_q ≈ 0.4; ρ falls from ρ_iso to ρ*. Our particles are soft (C.2), so the first rise takes a finite strain.",
            if shown.len() < sum.tests.len() {
                format!(
                    " ({} of {} tests: the pure packings and the mixtures at the smallest M*)",
                    shown.len(),
                    sum.tests.len()
                )
            } else {
                String::new()
            }
        ),
        panels: vec![
            Panel {
                title: "Stress ratio".into(),
                x_label: "ε_q".into(),
                y_label: "q/p".into(),
                series: qp,
                bands: bq,
                ..Default::default()
            },
            Panel {
                title: "Packing fraction".into(),
                x_label: "ε_q".into(),
                y_label: "ρ".into(),
                series: rh,
                bands: br,
                ..Default::default()
            },
        ],
    })
}

pub(super) fn fig5(sum: &Sum) -> Vec<Block> {
    let mut out = vec![];
    let mut a = vs_alpha(sum, &summary::SINPHI_STAR, "");
    let pts = points(
        sum,
        &sum.select(|_| true),
        &|t| t.alpha,
        &summary::SINPHI_STAR,
    );
    let n_alpha = distinct(pts.iter().map(|p| p.0)).len();
    let fit_note = if n_alpha >= 3 {
        let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
        match linear_fit(&x, &y) {
            Ok(f) => {
                a.push(Series::ours(
                    format!(
                        "linear fit, all tests: {} + {} α, R² = {}",
                        sig(f.intercept, 3),
                        sig(f.slope, 3),
                        sig(f.r2, 3)
                    ),
                    vec![(0.0, f.intercept), (1.0, f.intercept + f.slope)],
                    Mark::Dashed,
                ));
                String::new()
            }
            Err(e) => format!(" No linear fit: {e}."),
        }
    } else {
        format!(" No linear fit: {n_alpha} values of α (it needs 3).")
    };
    if let (Some(s0), _) = ends(sum) {
        a.push(Series::reference(
            "C.4: nearly linear in α, sin φ*(1) ≈ 1.4 sin φ*(0)",
            vec![(0.0, s0), (1.0, 1.4 * s0)],
            Mark::Dashed,
        ));
        a.push(
            Series::reference(
                "C.4: sin φ*(1)/sin φ*(0) = 1.25–1.55",
                vec![(1.0, 1.4 * s0)],
                Mark::Points,
            )
            .with_errors(vec![0.15 * s0]),
        );
    }
    let mut panels = vec![Panel {
        title: "Steady strength against α".into(),
        x_label: "α (rcr fraction)".into(),
        y_label: "sin φ*".into(),
        series: a,
        ..Default::default()
    }];
    let b = vs_m(sum, &summary::SINPHI_STAR, "");
    if b.is_empty() {
        out.push(too_few("Fig. 5b, sin φ* against M*", no_several_m(sum)));
    } else {
        panels.push(Panel {
            title: "Steady strength against M*".into(),
            x_label: "M* (0 homogeneous, 1 segregated)".into(),
            y_label: "sin φ*".into(),
            series: b,
            ..Default::default()
        });
    }
    out.insert(0, Block::Figure(Figure {
        id: "azema_fig5".into(),
        regenerates: "seed S3 Fig. 5: sin φ* against α (per M*) and against M* (per α)".into(),
        caption: format!(
            "Steady strength (mean q/p over the steady window). The pure packings (α = 0, 1) have no M* and end every M* line. C.4: sin φ* rises nearly linearly with α for all M* (linear fit R² > 0.9), is independent of M* at fixed α (spread ≤ 0.03), and rcr are ≈ 40 % stronger than disks (ratio 1.25–1.55; the grey line and bar start from our disks).{fit_note}"
        ),
        panels,
    }));
    out
}

pub(super) fn fig6(sum: &Sum) -> Vec<Block> {
    let mut out = vec![];
    let mut a = vs_alpha(sum, &summary::RHO_STAR, "");
    if let Some(r0) = sum.mean(&summary::RHO_STAR, &sum.at(0.0, None)) {
        for (sign, label) in [(1.0, "C.4: ρ*(0) + 0.02"), (-1.0, "C.4: ρ*(0) − 0.02")] {
            a.push(Series::reference(
                label,
                vec![(0.0, r0 + sign * 0.02), (1.0, r0 + sign * 0.02)],
                Mark::Dashed,
            ));
        }
    }
    let mut panels = vec![Panel {
        title: "Steady packing fraction against α".into(),
        x_label: "α (rcr fraction)".into(),
        y_label: "ρ*".into(),
        series: a,
        bands: vec![Band {
            label: "[recall] typical ρ* 0.80–0.82".into(),
            x: (0.0, 1.0),
            y: (0.80, 0.82),
        }],
        ..Default::default()
    }];
    let b = vs_m(sum, &summary::RHO_STAR, "");
    if b.is_empty() {
        out.push(too_few("Fig. 6 against M*", no_several_m(sum)));
    } else {
        panels.push(Panel {
            title: "Steady packing fraction against M*".into(),
            x_label: "M*".into(),
            y_label: "ρ*".into(),
            series: b,
            ..Default::default()
        });
    }
    out.insert(0, Block::Figure(Figure {
        id: "azema_fig6".into(),
        regenerates: "seed S3 Fig. 6: ρ* against α".into(),
        caption: "Steady packing fraction (solid area / box area). C.4: ρ* is nearly independent of α and M* (|ρ*(α) − ρ*(0)| < 0.02, the dashed lines around our disks), rcr (η = 0.7) ≈ disks; typically ≈ 0.80–0.82 [recall, not in the seed].".into(),
        panels,
    }));
    out
}

/// Figs 9–11: the anisotropies against α (and against M*), tensor method
/// per group, harmonic fits beside, and a line on whether they agree.
pub(super) fn anisotropy_figures(sum: &Sum) -> Vec<Block> {
    let mut out = vec![];
    let several = sum.several_m();
    let at_several = sum.select(|t| t.mixture() && several.iter().any(|&a| is(t.alpha, a)));
    let everyone = sum.select(|_| true);
    let reference_alpha = |name: &str| -> Vec<Series> {
        match name {
            "a_ln" | "a_lt" => vec![Series::reference(
                "0 (C.4: a_ln, a_lt < 0 for α ≥ 0.5)",
                vec![(0.0, 0.0), (1.0, 0.0)],
                Mark::Dashed,
            )],
            "a_ft" => vec![Series::reference(
                "C.4: a_ft from ≈ 0 to 0.2 with α (≈ −(a_ln + a_lt))",
                vec![(0.0, 0.0), (1.0, 0.2)],
                Mark::Dashed,
            )],
            _ => vec![],
        }
    };
    let reference_m = |name: &str| -> Vec<Series> {
        match name {
            "a_c" => vec![Series::reference(
                "C.4: α = 0.6–0.7, a_c 0.42 → ≈ 0.62 with M*",
                vec![(0.0, 0.42), (SEGREGATED, 0.62)],
                Mark::Dashed,
            )],
            "a_ln" => vec![Series::reference(
                "C.4: α = 0.6–0.7, a_ln −0.05 → −0.18 with M*",
                vec![(0.0, -0.05), (SEGREGATED, -0.18)],
                Mark::Dashed,
            )],
            _ => vec![],
        }
    };
    // the panels of one figure: the tensor method per group, the fits as
    // points and C.4's reference, against α or (`against_m`) against M*
    let panels_of = |which: &[usize], against_m: bool| -> Vec<Panel> {
        which
            .iter()
            .map(|&k| {
                let a = &ANIS[k];
                let (mut s, fits, axis) = if against_m {
                    (
                        vs_m(sum, a.tensor, "tensor (A2), "),
                        points(sum, &at_several, &|t| t.m_star, a.fit),
                        "M*",
                    )
                } else {
                    (
                        vs_alpha(sum, a.tensor, "tensor (A2), "),
                        points(sum, &everyone, &|t| t.alpha, a.fit),
                        "α",
                    )
                };
                s.push(Series::ours(
                    "harmonic fits of (6), all tests",
                    fits,
                    Mark::Points,
                ));
                s.extend(if against_m {
                    reference_m(a.name)
                } else {
                    reference_alpha(a.name)
                });
                Panel {
                    title: format!("{} against {axis}", a.name),
                    x_label: axis.into(),
                    y_label: a.name.into(),
                    series: s,
                    ..Default::default()
                }
            })
            .collect()
    };
    let groups: [(&str, &str, &[usize], &str); 3] = [
        (
            "9",
            "fabric anisotropy a_c",
            &[0],
            "C.4: a_c positive, rising with α, nearly independent of M* (for α = 0.6–0.7 a slight rise with M*, 0.42 → ≈ 0.62).",
        ),
        (
            "10",
            "branch-length anisotropies a_ln and a_lt",
            &[1, 2],
            "C.4: a_ln and a_lt small and negative, |·| rising with α (sign negative for α ≥ 0.5); for α = 0.6–0.7, |a_ln| from 0.05 to 0.18 with M*.",
        ),
        (
            "11",
            "force anisotropies a_fn and a_ft",
            &[3, 4],
            "C.4: a_fn and a_ft rise with α, independent of M*; a_ft and |a_ln + a_lt| both range 0 → 0.2, so a_ft + a_ln + a_lt ≈ 0 and sin φ* ≈ ½(a_c + a_fn).",
        ),
    ];
    let mut missing_m = false;
    for (fig, what, which, statement) in groups {
        let panels = panels_of(which, false);
        out.push(Block::Figure(Figure {
            id: format!("azema_fig{fig}_alpha"),
            regenerates: format!("seed S3 Fig. {fig}: the {what} against α"),
            caption: format!("Steady means, tensor method (A1)/(A2) in the stress's principal frame (lines, per M*; the pure packings end every line), and the harmonic fits of (6) (points, the signed amplitude along e₁). {statement}"),
            panels,
        }));
        if several.is_empty() {
            missing_m = true;
            continue;
        }
        let panels = panels_of(which, true);
        out.push(Block::Figure(Figure {
            id: format!("azema_fig{fig}_mstar"),
            regenerates: format!("seed S3 Fig. {fig}: the {what} against M*"),
            caption: format!("Steady means against M*, one line per α with several M* (tensor method), with the harmonic fits of (6) (points). {statement}"),
            panels,
        }));
    }
    if missing_m {
        out.push(too_few("Figs 9–11 against M*", no_several_m(sum)));
    }
    let m = methods(sum);
    out.push(Block::Text(format!(
        "Both methods (tensor (A2) and harmonic fits of (6)): {}. They {} by our rule: the tensor method's ratios carry the cross term a_c·a_x/2 in the trace, so the fits are first mapped through (A2) for distributions that are exactly (6) (see the checks table), and then differ by less than {METHODS_AGREE} in every anisotropy.",
        m.found(),
        if m.ok() { "agree" } else { "do not agree" }
    )));
    out
}

pub(super) fn fig13(sum: &Sum) -> Vec<Block> {
    let mut out = vec![];
    let mut panels = vec![];
    let (ts, ms) = half(sum);
    if ms.len() >= 2 {
        let mut s: Vec<Series> = TYPES
            .iter()
            .map(|(n, k, _)| {
                Series::ours(
                    format!("k_{n}"),
                    points(sum, &ts, &|t| t.m_star, k),
                    Mark::LinePoints,
                )
            })
            .collect();
        for (n, a, b) in [("dd", 0.25, 0.45), ("dr", 0.5, 0.0), ("rr", 0.2, 0.55)] {
            s.push(
                Series::reference(
                    format!("C.4: k_{n} {} → {} (±0.05)", tick(a), tick(b)),
                    vec![(0.0, a), (1.0, b)],
                    Mark::Points,
                )
                .with_errors(vec![0.05, 0.05]),
            );
        }
        panels.push(Panel {
            title: "Contact types against M* (α = 0.5)".into(),
            x_label: "M*".into(),
            y_label: "fraction of the contacts".into(),
            series: s,
            ..Default::default()
        });
    } else {
        out.push(too_few(
            "Fig. 13 against M* at α = 0.5",
            format!("M* at α = 0.5: {{{}}}; it needs two", list(&ms)),
        ));
    }
    let ts0 = sum.select(|t| t.pure() || (t.mixture() && is(t.m_star, 0.0)));
    let alphas = distinct(ts0.iter().map(|t| t.alpha));
    if alphas.len() >= 2 {
        let mut s: Vec<Series> = TYPES
            .iter()
            .map(|(n, k, _)| {
                Series::ours(
                    format!("k_{n}"),
                    points(sum, &ts0, &|t| t.alpha, k),
                    Mark::LinePoints,
                )
            })
            .collect();
        s.push(
            Series::reference(
                "C.4: k_dd 0.8 (α = 0.1) → 0.05 (α = 0.9) (±0.05)",
                vec![(0.1, 0.8), (0.9, 0.05)],
                Mark::Points,
            )
            .with_errors(vec![0.05, 0.05]),
        );
        panels.push(Panel {
            title: "Contact types against α (M* = 0)".into(),
            x_label: "α".into(),
            y_label: "fraction of the contacts".into(),
            series: s,
            bands: vec![Band {
                label: "C.4: k_dr between 0.2 and 0.5 (M* = 0)".into(),
                x: (0.1, 0.9),
                y: (0.2, 0.5),
            }],
            ..Default::default()
        });
    } else {
        out.push(too_few(
            "Fig. 13 against α at M* = 0",
            format!("α at M* = 0: {{{}}}; it needs two", list(&alphas)),
        ));
    }
    if !panels.is_empty() {
        out.insert(0, Block::Figure(Figure {
            id: "azema_fig13".into(),
            regenerates: "seed S3 Fig. 13: the proportions of contact types k_dd, k_dr, k_rr".into(),
            caption: "Fractions of the contacts that are disk–disk, disk–rcr and rcr–rcr (steady means). C.4: at α = 0.5, k_dr falls from 0.5 (M* = 0) to ≈ 0 (M* = 1), k_dd rises 0.25 → 0.45, k_rr 0.2 → 0.55, k_dd > k_rr for M* < 0.6; at M* = 0, k_dd falls from 0.8 (α = 0.1) to 0.05 (α = 0.9), k_dr between 0.2 and 0.5 (all ±0.05).".into(),
            panels,
        }));
    }
    out
}

pub(super) fn fig14(sum: &Sum) -> Vec<Block> {
    let (ts, ms) = half(sum);
    if ms.len() < 2 {
        return vec![too_few(
            "Fig. 14, partial anisotropies against M* at α = 0.5",
            format!("M* at α = 0.5: {{{}}}; it needs two", list(&ms)),
        )];
    }
    let panel = |a: &Anis| {
        let mut s: Vec<Series> = TYPES
            .iter()
            .zip(a.partial)
            .map(|((n, _, _), c)| {
                Series::ours(
                    n.to_string(),
                    points(sum, &ts, &|t| t.m_star, c),
                    Mark::LinePoints,
                )
            })
            .collect();
        s.push(Series::ours(
            "dr + rr",
            ts.iter()
                .map(|t| (t.m_star, sum.v(a.partial[1], t) + sum.v(a.partial[2], t)))
                .filter(|p| p.1.is_finite())
                .collect(),
            Mark::Dashed,
        ));
        Panel {
            title: format!("{} by contact type (α = 0.5)", a.name),
            x_label: "M*".into(),
            y_label: format!("{}^ξ", a.name),
            series: s,
            ..Default::default()
        }
    };
    let caption = "Partial anisotropies (9)–(10) by contact type, normalised by the total N_c so that they add up to the totals (steady means, α = 0.5). C.4: dd constant with M*, dr falling, rr rising, a^dr + a^rr ≈ constant; in nearly segregated packings a_ft^rr > a_ft^dr + a_ft^dd. a_lt^dd = 0 by construction.";
    vec![
        Block::Figure(Figure {
            id: "azema_fig14_fabric".into(),
            regenerates:
                "seed S3 Fig. 14: partial anisotropies a_c, a_ln, a_lt against M* (α = 0.5)".into(),
            caption: caption.into(),
            panels: ANIS[..3].iter().map(panel).collect(),
        }),
        Block::Figure(Figure {
            id: "azema_fig14_forces".into(),
            regenerates: "seed S3 Fig. 14: partial anisotropies a_fn, a_ft against M* (α = 0.5)"
                .into(),
            caption: caption.into(),
            panels: ANIS[3..].iter().map(panel).collect(),
        }),
    ]
}

pub(super) fn fig15(sum: &Sum) -> Vec<Block> {
    let mut out = vec![];
    let mut panels = vec![];
    let (ts, ms) = half(sum);
    if ms.len() >= 2 {
        let mut s: Vec<Series> = TYPES
            .iter()
            .map(|(n, _, q)| {
                Series::ours(
                    format!("q_{n}/p"),
                    points(sum, &ts, &|t| t.m_star, q),
                    Mark::LinePoints,
                )
            })
            .collect();
        s.push(Series::ours(
            "Σ_ξ q_ξ/p",
            ts.iter()
                .map(|t| (t.m_star, partial_sum(sum, t)))
                .filter(|p| p.1.is_finite())
                .collect(),
            Mark::Dashed,
        ));
        s.push(Series::ours(
            "sin φ*",
            points(sum, &ts, &|t| t.m_star, &summary::SINPHI_STAR),
            Mark::Points,
        ));
        panels.push(Panel {
            title: "Partial strengths against M* (α = 0.5)".into(),
            x_label: "M*".into(),
            y_label: "q_ξ/p".into(),
            series: s,
            ..Default::default()
        });
    } else {
        out.push(too_few(
            "Fig. 15a, partial strengths against M* at α = 0.5",
            format!("M* at α = 0.5: {{{}}}; it needs two", list(&ms)),
        ));
    }
    let mut s = vec![];
    let mut hi: f64 = 0.0;
    for (xi, (n, _, q)) in TYPES.iter().enumerate() {
        let pts: Vec<(f64, f64)> = sum
            .tests
            .iter()
            .map(|t| (half_sum_partial(sum, t, xi), sum.v(q, t)))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        hi = pts.iter().map(|p| p.0.max(p.1)).fold(hi, f64::max);
        s.push(Series::ours(n.to_string(), pts, Mark::Points));
    }
    s.push(Series::reference(
        "eq (13): q_ξ/p = ½ Σ_γ a_γ^ξ",
        vec![(0.0, 0.0), (hi * 1.05, hi * 1.05)],
        Mark::Dashed,
    ));
    panels.push(Panel {
        title: "Eq. (13), every test".into(),
        x_label: "½ Σ_γ a_γ^ξ".into(),
        y_label: "q_ξ/p".into(),
        series: s,
        ..Default::default()
    });
    out.insert(0, Block::Figure(Figure {
        id: "azema_fig15".into(),
        regenerates: "seed S3 Fig. 15: partial strengths q_dd/p, q_dr/p, q_rr/p and their sum against M* (α = 0.5)".into(),
        caption: "Partial strengths (11)–(12), q_ξ = ½(e₁·σ_ξ·e₁ − e₂·σ_ξ·e₂) in the total stress's frame, over p (steady means). Their sum is sin φ* exactly, by linearity. C.4: at α = 0.5 q_dd/p ≈ constant, q_dr/p → 0 for segregated packings and q_rr/p rises, exactly compensating; eq (13) q_ξ/p ≈ ½ Σ_γ a_γ^ξ holds.".into(),
        panels,
    }));
    out
}
