//! The paper's reference values and rules (spec §2 A.6): the regimes of
//! Tables 1–2, when a regime of ours agrees with the paper's, the literature
//! exponents of D* ∝ Ω^β.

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
