//! The tables of the Azéma section: one row per test, and the anisotropies
//! by both methods.

use super::*;

pub(super) fn test_table(sum: &Sum) -> ReportTable {
    let cols: [(&Column, &str); 15] = [
        (&summary::M_REACHED, "M reached"),
        (&summary::N_P, "N_p"),
        (&summary::RHO_ISO, "ρ_iso"),
        (&summary::Z_ISO, "Z_iso"),
        (&summary::SINPHI_PEAK, "sin φ peak"),
        (&summary::SINPHI_STAR, "sin φ*"),
        (&summary::RHO_STAR, "ρ*"),
        (&summary::Z_STAR, "Z*"),
        (&summary::K_DD, "k_dd"),
        (&summary::K_DR, "k_dr"),
        (&summary::K_RR, "k_rr"),
        (&summary::TWO_POINT, "two-point rr"),
        (&summary::STRESS_MATCH, "|σ_c − σ_w|/p"),
        (&summary::INERTIAL_MAX, "I max"),
        (&summary::STEADY_FROM, "steady from ε_q"),
    ];
    let mut header = vec!["test".to_string(), "α".into(), "M*".into()];
    header.extend(cols.iter().map(|(_, h)| h.to_string()));
    header.push("ε_q end".into());
    ReportTable {
        id: "azema-tests".into(),
        caption: "Azéma: one row per test (steady means over the steady window)".into(),
        header,
        rows: sum
            .tests
            .iter()
            .map(|t| {
                let mut r = vec![t.name.clone(), sig(t.alpha, 3), sig(t.m_star, 3)];
                r.extend(cols.iter().map(|(c, _)| sig(sum.v(c, t), 3)));
                r.push(sig(sum.v(&summary::EPS_Q_END, t), 3));
                r
            })
            .collect(),
        note: None,
    }
}

pub(super) fn anisotropy_table(sum: &Sum) -> ReportTable {
    let mut header = vec!["test".to_string()];
    header.extend(ANIS.iter().map(|a| format!("{} (A2 / fit)", a.name)));
    header.extend(["½Σa (A2 / fit)", "sin φ*", "q_dd/p", "q_dr/p", "q_rr/p"].map(String::from));
    ReportTable {
        id: "azema-anisotropies".into(),
        caption: "Azéma: anisotropies by both methods (tensor (A2) / harmonic fit of (6)), eq (8) and the partial strengths, steady means".into(),
        header,
        rows: sum
            .tests
            .iter()
            .map(|t| {
                let mut r = vec![t.name.clone()];
                r.extend(ANIS.iter().map(|a| {
                    format!("{} / {}", sig(sum.v(a.tensor, t), 3), sig(sum.v(a.fit, t), 3))
                }));
                r.push(format!(
                    "{} / {}",
                    sig(half_sum(sum, t, false), 3),
                    sig(half_sum(sum, t, true), 3)
                ));
                r.push(sig(sum.v(&summary::SINPHI_STAR, t), 3));
                r.extend(TYPES.iter().map(|(_, _, q)| sig(sum.v(q, t), 3)));
                r
            })
            .collect(),
        note: None,
    }
}
