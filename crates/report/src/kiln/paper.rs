//! The paper's reference values and rules (spec §2 A.6): the regimes of
//! Tables 1–2, when a regime of ours agrees with the paper's, the literature
//! exponents of D* ∝ Ω^β, and the bands and lines the figures draw from it.

use crate::Band;

/// How the report cites the paper.
pub(super) const PAPER: &str = "Finnie et al. 2005";

/// Paper regimes (Tables 1 and 2, spec A.6) by (dim, J %, Fr label).
pub(super) fn paper_regime(dim: u64, j: f64, fr: f64) -> Option<&'static str> {
    let jp = (j * 100.0).round() as i64;
    let f = (fr * 100.0).round() as i64;
    if ![20, 30, 40].contains(&jp) {
        return None;
    }
    Some(match (dim, f) {
        (_, 25) | (_, 56) => "rolling",
        (3, 100) => "rolling/cataracting",
        (3, 156) | (3, 225) => "cataracting",
        (2, 100) if jp < 40 => "rolling/cataracting",
        (2, 100) => "cataracting",
        (2, 156) if jp < 40 => "cataracting",
        (2, 156) => "cataracting/centrifuging",
        (2, 225) if jp < 40 => "cataracting",
        (2, 225) => "centrifuging",
        _ => return None,
    })
}

/// Whether our regime matches the paper's; a mixed paper regime ("a/b") or a
/// mixed one of ours matches either neighbour (spec A.6).
pub(super) fn regimes_agree(ours: &str, paper: &str) -> bool {
    let parts = |s: &str| -> Vec<String> { s.split('/').map(|p| p.trim().to_string()).collect() };
    let (a, b) = (parts(ours), parts(paper));
    a.iter().any(|x| b.contains(x))
}

/// Literature exponents of D* ∝ Ω^β (spec A.6).
pub(super) const LITERATURE: &[(&str, f64)] = &[
    ("Finnie et al. 2005 (paper)", 1.0),
    ("Rao et al. 1991", 1.0),
    ("Dury & Ristow 1999", 2.0),
    ("Rutgers 1965", 0.5),
    ("Sherritt et al. 2003", 0.4),
];

/// A range of values the paper reports, drawn as a band behind our points.
pub(super) struct PaperBand {
    label: &'static str,
    /// Over this range of the x axis (Fr).
    x: (f64, f64),
    y: (f64, f64),
}

impl PaperBand {
    pub(super) fn band(&self) -> Band {
        Band {
            label: self.label.into(),
            x: self.x,
            y: self.y,
        }
    }
}

/// Fig. 7, left: D/R² at Fr = 1, J = 30 % (R/r̄ = 40), 1/rev.
pub(super) const D_OVER_R2_FR1_J30: PaperBand = PaperBand {
    label: "paper: D/R² = 1.25–1.5e-3 at Fr 1, J 30 % (R/r_mean 40)",
    x: (0.93, 1.07),
    y: (1.25e-3, 1.5e-3),
};

/// Fig. 7, right: the same D as D/r̄², 1/rev.
pub(super) const D_OVER_SMALL_R2_FR1_J30: PaperBand = PaperBand {
    label: "paper: D/r_mean² = 2.0–2.4 at Fr 1, J 30 %",
    x: (0.93, 1.07),
    y: (2.0, 2.4),
};

/// Fig. 5 (Fr 1, J 30 %, R/r̄ = 40): how far ⟨c⟩ falls from 0.25 in the
/// first 40 revolutions, with the value it reaches as the paper prints it.
pub(super) const MEAN_C_FALL_BY_N40: [(f64, &str); 2] = [(0.025, "0.225"), (0.030, "0.220")];

/// Figs. 9 and 10: the top of the paper's S axis (1/rev); all its S lie in (0, top].
pub(super) fn s_axis_top(dim: u64) -> f64 {
    if dim == 3 { 0.6 } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regime_agreement_rules() {
        assert!(regimes_agree("rolling", "rolling"));
        assert!(regimes_agree("rolling", "rolling/cataracting"));
        assert!(regimes_agree("rolling/cataracting", "cataracting"));
        assert!(regimes_agree("centrifuging", "cataracting/centrifuging"));
        assert!(!regimes_agree("rolling", "cataracting"));
        assert!(!regimes_agree("cataracting", "centrifuging"));
    }

    #[test]
    fn paper_tables() {
        assert_eq!(paper_regime(3, 0.3, 0.25), Some("rolling"));
        assert_eq!(paper_regime(3, 0.2, 1.0), Some("rolling/cataracting"));
        assert_eq!(paper_regime(2, 0.4, 1.0), Some("cataracting"));
        assert_eq!(paper_regime(2, 0.4, 2.25), Some("centrifuging"));
        assert_eq!(paper_regime(2, 0.2, 2.25), Some("cataracting"));
        assert_eq!(paper_regime(3, 0.3, 0.7), None);
    }
}
