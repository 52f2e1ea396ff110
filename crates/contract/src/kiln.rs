//! Result tables of the rotary-kiln study (Finnie et al. 2005; spec §2): the
//! per-run tables written by simulate and analyse, and the published ones
//! gathered over all runs by aggregate.

use crate::TableDecl;
use store::Column;

crate::table! {
    /// Per-frame regime indicators written beside the frames (simulate).
    pub mod frame_stats = "frame_stats.parquet", "kiln_frame_stats" {
        N: "n", F64, "rev";
        AIRBORNE_FRACTION: "airborne_fraction", F64, "";
        CATARACT_FRACTION: "cataract_fraction", F64, "";
    }
}

crate::table! {
    /// Derived physical quantities of one run, computed once in simulate's
    /// setup (g, Ω from Fr, drum size, particle count and mass, stiffness,
    /// time step); analyse, aggregate and the report read them.
    pub mod setup = "setup.parquet", "kiln_setup" {
        G: "g", F64, "m/s^2";
        OMEGA: "omega", F64, "rad/s";
        R: "R", F64, "m";
        L: "L", F64, "m";
        N_P: "N_p", U64, "";
        R_MEAN: "r_mean", F64, "m";
        M_MEAN: "m_mean", F64, "kg";
        KN: "kn", F64, "N/m";
        DT: "dt", F64, "s";
        STEPS_PER_FRAME: "steps_per_frame", U64, "";
        /// Cells per side of the transverse M(n) grid, chosen on the settled bed.
        GRID_CELLS: "grid_cells", U64, "";
        /// M of random colourings of the settled bed on that grid.
        M_RANDOM: "M_random", F64, "";
        /// Simulated settling time before colouring.
        SETTLE_TIME: "settle_time", F64, "s";
    }
}

crate::table! {
    /// Per-run time series: ⟨c⟩(n), M(n) and the regime indicators.
    pub mod series = "series.parquet", "kiln_series" {
        N: "n", F64, "rev";
        MEAN_C: "mean_c", F64, "";
        M: "M", F64, "";
        M_OVER_M_RANDOM: "M_over_M_random", F64, "";
        AIRBORNE_FRACTION: "airborne_fraction", F64, "";
        CATARACT_FRACTION: "cataract_fraction", F64, "";
        COROTATING_FRACTION: "corotating_fraction", F64, "";
    }
}

crate::table! {
    /// Axial concentration profiles c(x, n) at four times with eq. (5) beside
    /// them (3D runs only).
    pub mod profiles = "profiles.parquet", "kiln_profiles" {
        N: "n", F64, "rev";
        X_OVER_L: "x_over_L", F64, "";
        C: "c", F64, "";
        C_THEORY: "c_theory", F64, "";
    }
}

crate::table! {
    /// Time-averaged velocity field in the transverse section (all axial
    /// positions projected), in units of the wall speed ΩR, on the M(n) grid.
    pub mod velocity_field = "velocity_field.parquet", "kiln_velocity_field" {
        Y_OVER_R: "y_over_R", F64, "";
        Z_OVER_R: "z_over_R", F64, "";
        VY_OVER_WALL: "vy_over_wall", F64, "";
        VZ_OVER_WALL: "vz_over_wall", F64, "";
        SAMPLES: "samples", U64, "";
    }
}

crate::table! {
    /// One run's fitted quantities (analyse writes one row per run as
    /// `fit.parquet`; aggregate gathers them into the published summary).
    pub mod summary = "summary.parquet", "kiln_summary" {
        TASK: "task", Str, "";
        DIM: "dim", U64, "";
        FR: "Fr", F64, "";
        J: "J", F64, "";
        R_OVER_R: "R_over_r", F64, "";
        N_P: "N_p", U64, "";
        REVOLUTIONS: "revolutions", F64, "rev";
        D_OVER_R2: "D_over_R2", F64, "1/rev";
        D_OVER_R2_STDERR: "D_over_R2_stderr", F64, "1/rev";
        D_OVER_R2_EQ7: "D_over_R2_eq7", F64, "1/rev";
        D_OVER_SMALL_R2: "D_over_r2", F64, "1/rev";
        D_STAR: "D_star", F64, "m^2/s";
        MEAN_C_FIT_R2: "mean_c_fit_r2", F64, "";
        PROFILE_RMS: "profile_rms", F64, "";
        S: "S", F64, "1/rev";
        S_STDERR: "S_stderr", F64, "1/rev";
        M_FIT_RMS: "M_fit_rms", F64, "";
        S_VS_RANDOM: "S_vs_random", F64, "1/rev";
        S_VS_RANDOM_STDERR: "S_vs_random_stderr", F64, "1/rev";
        AIRBORNE_FRACTION: "airborne_fraction", F64, "";
        CATARACT_FRACTION: "cataract_fraction", F64, "";
        COROTATING_FRACTION: "corotating_fraction", F64, "";
        REGIME: "regime", Str, "";
        L_OVER_R: "L_over_R", F64, "";
        SEED: "seed", U64, "";
        /// Orbital rate of the wall layer over Ω (1: no slip on the mantle).
        SLIP_RATIO: "slip_ratio", F64, "";
        /// M of random colourings of the settled bed on the M(n) grid.
        M_RANDOM: "M_random", F64, "";
        GRID_CELLS: "grid_cells", U64, "";
        /// rms of M(n) against 1 − (1 − M₀) e^(−S n).
        S_FIT_RMS: "S_fit_rms", F64, "";
        /// The time origin of the eq. (7) fit (free, fitted for n ≥ 1).
        D_EQ7_N0: "D_eq7_n0", F64, "rev";
    }
}

/// The per-run analyse output (one row of the summary).
pub const FIT: TableDecl = TableDecl {
    file: "fit.parquet",
    ..summary::TABLE
};

crate::table! {
    /// Exponent β of D* ∝ Ω^β per (dim, R/r̄, J) over the Froude numbers run.
    pub mod exponent = "dstar_exponent.parquet", "kiln_dstar_exponent" {
        DIM: "dim", U64, "";
        R_OVER_R: "R_over_r", F64, "";
        J: "J", F64, "";
        POINTS: "points", U64, "";
        BETA: "beta", F64, "";
        BETA_STDERR: "beta_stderr", F64, "";
        R2: "r2", F64, "";
    }
}

/// The columns that identify a run in a gathered table (first, in this order).
pub const RUN_ID: [Column; 4] = [summary::TASK, summary::DIM, summary::FR, summary::J];

macro_rules! gathered {
    ($(#[doc = $doc:literal])* $m:ident = $file:literal, $name:literal, $per_run:ident [$($c:ident),*]) => {
        $(#[doc = $doc])*
        pub mod $m {
            use super::*;
            /// The per-run table gathered over all runs, the run's identity first.
            pub const TABLE: TableDecl = TableDecl {
                file: $file,
                name: $name,
                description: concat!($($doc),*),
                columns: &[summary::TASK, summary::DIM, summary::FR, summary::J, $($per_run::$c),*],
            };
        }
    };
}

gathered! {
    /// Every run's time series (published).
    series_all = "series.parquet", "series", series
        [N, MEAN_C, M, M_OVER_M_RANDOM, AIRBORNE_FRACTION, CATARACT_FRACTION, COROTATING_FRACTION]
}
gathered! {
    /// Every 3D run's axial profiles (published).
    profiles_all = "profiles.parquet", "profiles", profiles [N, X_OVER_L, C, C_THEORY]
}
gathered! {
    /// Every run's velocity field (published).
    velocity_field_all = "velocity_field.parquet", "velocity_field", velocity_field
        [Y_OVER_R, Z_OVER_R, VY_OVER_WALL, VZ_OVER_WALL, SAMPLES]
}
gathered! {
    /// Every run's derived quantities (published).
    setup_all = "setup.parquet", "setup", setup
        [G, OMEGA, R, L, N_P, R_MEAN, M_MEAN, KN, DT, STEPS_PER_FRAME, GRID_CELLS, M_RANDOM, SETTLE_TIME]
}

/// Published tables, in report order.
pub const PUBLISHED: &[TableDecl] = &[
    summary::TABLE,
    exponent::TABLE,
    series_all::TABLE,
    profiles_all::TABLE,
    velocity_field_all::TABLE,
    setup_all::TABLE,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gathered_tables_start_with_the_run_identity() {
        for t in [
            &series_all::TABLE,
            &profiles_all::TABLE,
            &velocity_field_all::TABLE,
        ] {
            assert_eq!(&t.names()[..4], ["task", "dim", "Fr", "J"]);
        }
        assert_eq!(
            series_all::TABLE.columns.len(),
            4 + series::TABLE.columns.len()
        );
    }

    #[test]
    fn published_files_are_distinct() {
        let mut f: Vec<&str> = PUBLISHED.iter().map(|t| t.file).collect();
        f.sort();
        f.dedup();
        assert_eq!(f.len(), PUBLISHED.len());
    }
}
