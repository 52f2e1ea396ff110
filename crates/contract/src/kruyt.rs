//! Result tables of the Kruyt study (2D periodic biaxial tests of disks at
//! various friction; spec §5): the per-test tables written by simulate and
//! analyse, and the published ones gathered by aggregate.
//!
//! Stresses are compression positive (N/m in 2D); energies are densities,
//! the cell totals divided by the cell area at the start of the test (N/m,
//! so that W/p₀ is a strain); strains are the cell's logarithmic strains,
//! compression positive (ε_V > 0 is compaction).

use crate::TableDecl;

crate::table! {
    /// Derived quantities of one test, fixed in simulate's setup and
    /// preparation; analyse, aggregate and the report read them.
    pub mod setup = "setup.parquet", "kruyt_setup" {
        N_P: "N_p", U64, "";
        R_MEAN: "r_mean", F64, "m";
        M_MEAN: "m_mean", F64, "kg";
        KN: "kn", F64, "N/m";
        DT: "dt", F64, "s";
        P0: "p0", F64, "N/m";
        STRAIN_RATE: "strain_rate", F64, "1/s";
        /// Cell area at the start of the test.
        AREA0: "area0", F64, "m^2";
        /// Solid fraction and coordination number of the prepared packing.
        PHI0: "phi0", F64, "";
        Z0: "Z0", F64, "";
        /// E_kin/(N p₀ r̄²) at the end of the relaxation (the criterion's value).
        RELAX_KE: "relax_ke", F64, "";
        PREP_STEPS: "prep_steps", U64, "";
        TEST_STEPS: "test_steps", U64, "";
    }
}

crate::table! {
    /// One row per output (every Δε₁) of one test; `test` names it in the
    /// published, gathered table.
    pub mod series = "series.parquet", "kruyt_series" {
        TEST: "test", Str, "";
        EPS_1: "eps_1", F64, "";
        EPS_2: "eps_2", F64, "";
        EPS_S: "eps_S", F64, "";
        EPS_V: "eps_V", F64, "";
        P: "p", F64, "N/m";
        Q: "q", F64, "N/m";
        /// Mean p over the output interval (the servo's record).
        P_WINDOW: "p_window", F64, "N/m";
        A_C: "a_c", F64, "";
        A_N: "a_n", F64, "";
        A_T: "a_t", F64, "";
        U_N: "U_n", F64, "N/m";
        U_T: "U_t", F64, "N/m";
        W: "W", F64, "N/m";
        D_FRIC: "D_fric", F64, "N/m";
        D_DAMP: "D_damp", F64, "N/m";
        E_KIN: "E_kin", F64, "N/m";
        Z: "Z", F64, "";
        PHI: "phi", F64, "";
    }
}

crate::table! {
    /// One row per test (analyse writes one row as `test.parquet`;
    /// aggregate gathers them into the published summary).
    pub mod summary = "summary.parquet", "kruyt_summary" {
        TEST: "test", Str, "";
        MU: "mu", F64, "";
        STATE: "state", Str, "";
        N_P: "N_p", U64, "";
        SEED: "seed", U64, "";
        INERTIAL_NUMBER: "inertial_number", F64, "";
        QP_PEAK: "qp_peak", F64, "";
        EPS_S_PEAK: "eps_S_peak", F64, "";
        /// Mean q/p over the steady window (ε_S ≥ the steady start).
        QP_INF: "qp_inf", F64, "";
        QP_INF_STDERR: "qp_inf_stderr", F64, "";
        PHI_INF: "phi_inf", F64, "";
        Z_INF: "Z_inf", F64, "";
        /// −dε_V/dε_S at the peak (total strains; plastic ≈ total, spec D.2 default).
        DILATANCY_PEAK: "dilatancy_peak", F64, "";
        /// (σ₁−σ₂)/(σ₁+σ₂) and ½(a_c+a_n+a_t), steady-window means.
        SFA_LHS: "sfa_lhs", F64, "";
        SFA_RHS: "sfa_rhs", F64, "";
        UT_OVER_UN_MEAN: "ut_over_un_mean", F64, "";
        UT_OVER_UN_CV: "ut_over_un_cv", F64, "";
        DU_DW_LATE: "dU_dW_late", F64, "";
        D_OVER_W_LATE: "D_over_W_late", F64, "";
        /// |(W − ΔU − ΔE_kin) − (D_fric + D_damp)| / (D_fric + D_damp) at the end.
        ENERGY_CLOSURE: "energy_closure", F64, "";
        /// max |⟨p⟩ − p₀|/p₀ over the output intervals after the servo's start-up.
        P_ERROR: "p_error", F64, "";
        /// Where the steady window starts.
        STEADY_FROM_EPS_S: "steady_from_eps_S", F64, "";
        PHI0: "phi0", F64, "";
    }
}

/// The per-test analyse output (one row of the summary).
pub const TEST_ROW: TableDecl = TableDecl {
    file: "test.parquet",
    ..summary::TABLE
};

crate::table! {
    /// The strength–dilatancy relation over the μ set (dense tests):
    /// (−dε_V/dε_S)_peak = α [(q/p)_peak − (q/p)_∞] fitted through the origin.
    pub mod dilatancy = "dilatancy_fit.parquet", "kruyt_dilatancy_fit" {
        STATE: "state", Str, "";
        POINTS: "points", U64, "";
        ALPHA: "alpha", F64, "";
        ALPHA_STDERR: "alpha_stderr", F64, "";
        R2: "r2", F64, "";
    }
}

/// Published tables, in report order.
pub const PUBLISHED: &[TableDecl] = &[summary::TABLE, series::TABLE, dilatancy::TABLE];
