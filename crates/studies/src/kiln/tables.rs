//! The kiln's analysis and result tables (one schema per table, units in the
//! metadata). They live with the study, not in `store`, so that changing a
//! result table does not change the cache key of the simulations.

use store::{ColType::*, TableSchema, col};

/// Per-run time series: ⟨c⟩(n), M(n) and the regime indicators.
pub fn series() -> TableSchema {
    TableSchema {
        name: "kiln_series",
        columns: vec![
            col("n", F64, "rev"),
            col("mean_c", F64, ""),
            col("M", F64, ""),
            col("M_over_M_random", F64, ""),
            col("airborne_fraction", F64, ""),
            col("cataract_fraction", F64, ""),
            col("corotating_fraction", F64, ""),
        ],
    }
}

/// Axial concentration profiles c(x, n) at four times with eq. (5) beside them
/// (3D runs only).
pub fn profiles() -> TableSchema {
    TableSchema {
        name: "kiln_profiles",
        columns: vec![
            col("n", F64, "rev"),
            col("x_over_L", F64, ""),
            col("c", F64, ""),
            col("c_theory", F64, ""),
        ],
    }
}

/// Time-averaged velocity field in the transverse section (all axial positions
/// projected), in units of the wall speed ΩR, on the M(n) grid.
pub fn velocity_field() -> TableSchema {
    TableSchema {
        name: "kiln_velocity_field",
        columns: vec![
            col("y_over_R", F64, ""),
            col("z_over_R", F64, ""),
            col("vy_over_wall", F64, ""),
            col("vz_over_wall", F64, ""),
            col("samples", U64, ""),
        ],
    }
}

/// One kiln run's fitted quantities (also one row of the summary).
pub fn summary() -> TableSchema {
    TableSchema {
        name: "kiln_summary",
        columns: vec![
            col("task", Str, ""),
            col("dim", U64, ""),
            col("Fr", F64, ""),
            col("J", F64, ""),
            col("R_over_r", F64, ""),
            col("N_p", U64, ""),
            col("revolutions", F64, "rev"),
            col("D_over_R2", F64, "1/rev"),
            col("D_over_R2_stderr", F64, "1/rev"),
            col("D_over_R2_eq7", F64, "1/rev"),
            col("D_over_r2", F64, "1/rev"),
            col("D_star", F64, "m^2/s"),
            col("mean_c_fit_r2", F64, ""),
            col("profile_rms", F64, ""),
            col("S", F64, "1/rev"),
            col("S_stderr", F64, "1/rev"),
            col("M_fit_rms", F64, ""),
            col("S_vs_random", F64, "1/rev"),
            col("S_vs_random_stderr", F64, "1/rev"),
            col("airborne_fraction", F64, ""),
            col("cataract_fraction", F64, ""),
            col("corotating_fraction", F64, ""),
            col("regime", Str, ""),
        ],
    }
}

/// Exponent β of D* ∝ Ω^β per (dim, J) over the Froude numbers run.
pub fn exponent() -> TableSchema {
    TableSchema {
        name: "kiln_dstar_exponent",
        columns: vec![
            col("dim", U64, ""),
            col("J", F64, ""),
            col("points", U64, ""),
            col("beta", F64, ""),
            col("beta_stderr", F64, ""),
            col("r2", F64, ""),
        ],
    }
}

/// A per-run table gathered over all runs: the run's identity first.
pub fn gathered(per_run: &TableSchema, name: &'static str) -> TableSchema {
    let mut columns = vec![
        col("task", Str, ""),
        col("dim", U64, ""),
        col("Fr", F64, ""),
        col("J", F64, ""),
    ];
    columns.extend(per_run.columns.iter().cloned());
    TableSchema { name, columns }
}
