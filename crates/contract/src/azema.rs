//! Result tables of the Azéma study (2D biaxial tests of binary disk /
//! rounded-cap rectangle (rcr) mixtures at rcr fraction α and homogeneity
//! M*; spec §4): one row per test (`summary`) and one row per output of
//! each test (`series`), both published.
//!
//! Stresses are compression positive, in N/m (2D: force per unit length).
//! Strains are logarithmic, compression positive: ε₁ = −ln(h/h₀) (vertical),
//! ε₂ = −ln(l/l₀) (negative when the box widens), ε_q = ε₁ − ε₂.
//! Anisotropies follow `analysis::fabric`: the tensor method (A1)/(A2) in
//! the stress's principal frame (signed), partials by contact type (dd:
//! disk–disk, dr: disk–rcr, rr: rcr–rcr) normalised by the total N_c so they
//! add up to the totals; the `_fit` values are the harmonic fits of (6),
//! the signed amplitude along e₁ (`Harmonic::along_sigma`). "Steady mean":
//! the mean over the steady window, ε_q ∈ [0.4, 0.6] (or the profile's
//! window, from `steady_from` to `eps_q_end`).

use crate::TableDecl;

crate::table! {
    /// One row per biaxial test (isotropic compaction + biaxial loading of
    /// one packing).
    pub mod summary = "summary.parquet", "azema_summary" {
        /// Test name, e.g. `a0.50_m0.00`; the series' `test` is the same.
        TEST: "test", Str, "";
        /// Fraction of the particles that are rcr.
        ALPHA: "alpha", F64, "";
        /// Target homogeneity index of the construction (eq 2; 0 homogeneous, 1 segregated).
        M_STAR: "M_star", F64, "";
        /// Lacey M (eq 1) of the construction drawn.
        M_REACHED: "M_reached", F64, "";
        /// Number of particles.
        N_P: "N_p", U64, "";
        /// Packing fraction (solid area / box area) after the isotropic compaction.
        RHO_ISO: "rho_iso", F64, "";
        /// Coordination number after the isotropic compaction.
        Z_ISO: "Z_iso", F64, "";
        /// Largest q/p of the test.
        SINPHI_PEAK: "sinphi_peak", F64, "";
        /// Steady mean of q/p (contact stress): sin φ*.
        SINPHI_STAR: "sinphi_star", F64, "";
        /// Steady mean packing fraction ρ*.
        RHO_STAR: "rho_star", F64, "";
        /// Steady mean coordination number.
        Z_STAR: "Z_star", F64, "";
        /// Fabric anisotropy, tensor method, steady mean.
        A_C: "a_c", F64, "";
        /// Normal branch-length anisotropy, tensor method, steady mean.
        A_LN: "a_ln", F64, "";
        /// Tangential branch-length anisotropy, tensor method, steady mean.
        A_LT: "a_lt", F64, "";
        /// Normal force anisotropy, tensor method, steady mean.
        A_FN: "a_fn", F64, "";
        /// Tangential force anisotropy, tensor method, steady mean.
        A_FT: "a_ft", F64, "";
        /// a_c from the harmonic fit of (6), steady mean.
        A_C_FIT: "a_c_fit", F64, "";
        /// a_ln from the harmonic fit of (6), steady mean.
        A_LN_FIT: "a_ln_fit", F64, "";
        /// a_lt from the harmonic fit of (6), steady mean.
        A_LT_FIT: "a_lt_fit", F64, "";
        /// a_fn from the harmonic fit of (6), steady mean.
        A_FN_FIT: "a_fn_fit", F64, "";
        /// a_ft from the harmonic fit of (6), steady mean.
        A_FT_FIT: "a_ft_fit", F64, "";
        /// Partial strength q_dd/p (eqs 11–12, in the total stress's frame), steady mean.
        SINPHI_DD: "sinphi_dd", F64, "";
        /// Partial strength q_dr/p, steady mean.
        SINPHI_DR: "sinphi_dr", F64, "";
        /// Partial strength q_rr/p, steady mean (the three add up to sin φ*).
        SINPHI_RR: "sinphi_rr", F64, "";
        /// Fraction of the contacts that are disk–disk, steady mean.
        K_DD: "k_dd", F64, "";
        /// Fraction of the contacts that are disk–rcr, steady mean.
        K_DR: "k_dr", F64, "";
        /// Fraction of the contacts that are rcr–rcr, steady mean.
        K_RR: "k_rr", F64, "";
        /// a_c, disk–disk part (eqs 9–10), steady mean.
        A_C_DD: "a_c_dd", F64, "";
        /// a_c, disk–rcr part (eqs 9–10), steady mean.
        A_C_DR: "a_c_dr", F64, "";
        /// a_c, rcr–rcr part (eqs 9–10), steady mean.
        A_C_RR: "a_c_rr", F64, "";
        /// a_ln, disk–disk part (eqs 9–10), steady mean.
        A_LN_DD: "a_ln_dd", F64, "";
        /// a_ln, disk–rcr part (eqs 9–10), steady mean.
        A_LN_DR: "a_ln_dr", F64, "";
        /// a_ln, rcr–rcr part (eqs 9–10), steady mean.
        A_LN_RR: "a_ln_rr", F64, "";
        /// a_lt, disk–disk part: zero by construction (branches along the normal).
        A_LT_DD: "a_lt_dd", F64, "";
        /// a_lt, disk–rcr part (eqs 9–10), steady mean.
        A_LT_DR: "a_lt_dr", F64, "";
        /// a_lt, rcr–rcr part (eqs 9–10), steady mean.
        A_LT_RR: "a_lt_rr", F64, "";
        /// a_fn, disk–disk part (eqs 9–10), steady mean.
        A_FN_DD: "a_fn_dd", F64, "";
        /// a_fn, disk–rcr part (eqs 9–10), steady mean.
        A_FN_DR: "a_fn_dr", F64, "";
        /// a_fn, rcr–rcr part (eqs 9–10), steady mean.
        A_FN_RR: "a_fn_rr", F64, "";
        /// a_ft, disk–disk part (eqs 9–10), steady mean.
        A_FT_DD: "a_ft_dd", F64, "";
        /// a_ft, disk–rcr part (eqs 9–10), steady mean.
        A_FT_DR: "a_ft_dr", F64, "";
        /// a_ft, rcr–rcr part (eqs 9–10), steady mean.
        A_FT_RR: "a_ft_rr", F64, "";
        /// |σ_contact − σ_wall|/p of the static packing at the start of the
        /// test (ε_q = 0), the larger of the two axes; σ_contact is the
        /// assembly's (wall contacts included, branch from the centre to the
        /// contact point).
        STRESS_MATCH: "stress_match", F64, "";
        /// Fraction of the rcr–rcr contacts that are two-point side–side
        /// contacts (spec C.2), steady mean.
        TWO_POINT: "two_point", F64, "";
        /// Largest inertial number I = ε̇ √(m/p) during the test (eq 4).
        INERTIAL_MAX: "inertial_max", F64, "";
        /// ε_q where the steady window starts.
        STEADY_FROM: "steady_from", F64, "";
        /// ε_q at the end of the test.
        EPS_Q_END: "eps_q_end", F64, "";
    }
}

crate::table! {
    /// One row per output (every Δε_q) of each test.
    pub mod series = "series.parquet", "azema_series" {
        /// Test name, as in the summary's `test`.
        TEST: "test", Str, "";
        /// The test's α.
        ALPHA: "alpha", F64, "";
        /// The test's M*.
        M_STAR: "M_star", F64, "";
        /// ε_q = ε₁ − ε₂.
        EPS_Q: "eps_q", F64, "";
        /// −ln(h/h₀), vertical, compression positive.
        EPS_1: "eps_1", F64, "";
        /// −ln(l/l₀), horizontal (negative when the box widens).
        EPS_2: "eps_2", F64, "";
        /// q/p from the contact stress (eq 5).
        SINPHI: "sinphi", F64, "";
        /// Mean stress (σ₁+σ₂)/2 of the contact stress.
        P: "p", F64, "N/m";
        /// Packing fraction (solid area / box area).
        RHO: "rho", F64, "";
        /// Coordination number.
        Z: "Z", F64, "";
        /// a_c, tensor method, at this output.
        A_C: "a_c", F64, "";
        /// a_ln, tensor method, at this output.
        A_LN: "a_ln", F64, "";
        /// a_lt, tensor method, at this output.
        A_LT: "a_lt", F64, "";
        /// a_fn, tensor method, at this output.
        A_FN: "a_fn", F64, "";
        /// a_ft, tensor method, at this output.
        A_FT: "a_ft", F64, "";
        /// Partial strength q_dd/p at this output.
        SINPHI_DD: "sinphi_dd", F64, "";
        /// Partial strength q_dr/p at this output.
        SINPHI_DR: "sinphi_dr", F64, "";
        /// Partial strength q_rr/p at this output.
        SINPHI_RR: "sinphi_rr", F64, "";
        /// Fraction of the contacts that are disk–disk, at this output.
        K_DD: "k_dd", F64, "";
        /// Fraction of the contacts that are disk–rcr, at this output.
        K_DR: "k_dr", F64, "";
        /// Fraction of the contacts that are rcr–rcr, at this output.
        K_RR: "k_rr", F64, "";
        /// Stress on the top wall (vertical).
        WALL_SIGMA_1: "wall_sigma_1", F64, "N/m";
        /// Stress on the right wall (horizontal).
        WALL_SIGMA_2: "wall_sigma_2", F64, "N/m";
        /// |σ_contact − σ_wall|/p at this output (the larger of the two axes).
        STRESS_MATCH: "stress_match", F64, "";
        /// Inertial number I at this output.
        INERTIAL: "inertial", F64, "";
    }
}

crate::table! {
    /// Per output of one test, beside its `series` row (same `eps_q`): the
    /// harmonic fits, the partial anisotropies and the two-point share,
    /// whose steady means the summary takes. Not published.
    pub mod detail = "detail.parquet", "azema_detail" {
        EPS_Q: "eps_q", F64, "";
        A_C_FIT: "a_c_fit", F64, "";
        A_LN_FIT: "a_ln_fit", F64, "";
        A_LT_FIT: "a_lt_fit", F64, "";
        A_FN_FIT: "a_fn_fit", F64, "";
        A_FT_FIT: "a_ft_fit", F64, "";
        A_C_DD: "a_c_dd", F64, "";
        A_LN_DD: "a_ln_dd", F64, "";
        A_LT_DD: "a_lt_dd", F64, "";
        A_FN_DD: "a_fn_dd", F64, "";
        A_FT_DD: "a_ft_dd", F64, "";
        A_C_DR: "a_c_dr", F64, "";
        A_LN_DR: "a_ln_dr", F64, "";
        A_LT_DR: "a_lt_dr", F64, "";
        A_FN_DR: "a_fn_dr", F64, "";
        A_FT_DR: "a_ft_dr", F64, "";
        A_C_RR: "a_c_rr", F64, "";
        A_LN_RR: "a_ln_rr", F64, "";
        A_LT_RR: "a_lt_rr", F64, "";
        A_FN_RR: "a_fn_rr", F64, "";
        A_FT_RR: "a_ft_rr", F64, "";
        /// Share of the rcr–rcr contacts with two points (side–side).
        TWO_POINT: "two_point", F64, "";
    }
}

crate::table! {
    /// The preparation of one test, written by simulate.
    pub mod setup = "setup.parquet", "azema_setup" {
        N_P: "N_p", U64, "";
        /// Lacey M of the construction (NaN for α = 0 or 1).
        M_REACHED: "M_reached", F64, "";
        LACEY_DRAWS: "lacey_draws", U64, "";
        /// Packing fraction of the compacted disk packing.
        RHO_DISKS: "rho_disks", F64, "";
        /// Packing fraction and coordination after the isotropic compaction.
        RHO_ISO: "rho_iso", F64, "";
        Z_ISO: "Z_iso", F64, "";
        KN: "kn", F64, "N/m";
        DT: "dt", F64, "s";
        /// Strain rate ε̇ of the top wall.
        STRAIN_RATE: "strain_rate", F64, "1/s";
        /// Mean particle mass (unit thickness), the m of I = ε̇√(m/p).
        M_MEAN: "m_mean", F64, "kg";
        PREP_STEPS: "prep_steps", U64, "";
        TEST_STEPS: "test_steps", U64, "";
    }
}

/// The per-test analyse output (one row of the summary).
pub const TEST_ROW: TableDecl = TableDecl {
    file: "test.parquet",
    ..summary::TABLE
};

/// Published tables, in report order.
pub const PUBLISHED: &[TableDecl] = &[summary::TABLE, series::TABLE];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn declared_columns() {
        assert_eq!(summary::TABLE.columns.len(), 47);
        assert_eq!(series::TABLE.columns.len(), 25);
        for t in PUBLISHED {
            let mut names = t.names();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), t.columns.len(), "{}: a name twice", t.file);
        }
        assert_eq!(summary::A_FT_RR.name, "a_ft_rr");
        assert_eq!(series::WALL_SIGMA_2.unit, "N/m");
    }
}
