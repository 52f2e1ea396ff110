//! Result tables of the studies (one schema per table, units in the metadata).

use crate::table::{ColType::*, TableSchema, col};

/// One diffusion-coefficient fit (random-walker study).
pub fn diffusion_fit_schema() -> TableSchema {
    TableSchema {
        name: "diffusion_fit",
        columns: vec![
            col("walkers", U64, ""),
            col("seed", U64, ""),
            col("D_true", F64, "m^2/s"),
            col("D_linear", F64, "m^2/s"),
            col("D_linear_stderr", F64, "m^2/s"),
            col("D_fit", F64, "m^2/s"),
            col("D_fit_stderr", F64, "m^2/s"),
            col("fit_rms", F64, "m^2"),
        ],
    }
}

/// Summary of the random-walker experiment: one row per grid point.
pub fn walkers_summary_schema() -> TableSchema {
    TableSchema {
        name: "walkers_summary",
        columns: vec![
            col("task", Str, ""),
            col("walkers", U64, ""),
            col("seed", U64, ""),
            col("D_true", F64, "m^2/s"),
            col("D_fit", F64, "m^2/s"),
            col("D_fit_stderr", F64, "m^2/s"),
            col("D_linear", F64, "m^2/s"),
            col("relative_error", F64, ""),
        ],
    }
}

/// Per-frame statistics written by the kiln simulation.
pub fn kiln_frame_stats_schema() -> TableSchema {
    TableSchema {
        name: "kiln_frame_stats",
        columns: vec![col("n", F64, "rev"), col("airborne_fraction", F64, "")],
    }
}

/// Per-run time series of the kiln analysis.
pub fn kiln_series_schema() -> TableSchema {
    TableSchema {
        name: "kiln_series",
        columns: vec![
            col("n", F64, "rev"),
            col("mean_c", F64, ""),
            col("M", F64, ""),
            col("M_over_M_random", F64, ""),
            col("airborne_fraction", F64, ""),
            col("corotating_fraction", F64, ""),
        ],
    }
}

/// One kiln run's fitted quantities (also one row of the summary).
pub fn kiln_summary_schema() -> TableSchema {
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
            col("S", F64, "1/rev"),
            col("S_stderr", F64, "1/rev"),
            col("M_fit_rms", F64, ""),
            col("S_vs_random", F64, "1/rev"),
            col("S_vs_random_stderr", F64, "1/rev"),
            col("airborne_fraction", F64, ""),
            col("corotating_fraction", F64, ""),
            col("regime", Str, ""),
        ],
    }
}

/// Exponent β of D* ∝ Ω^β per (dim, J) over the Froude numbers run.
pub fn kiln_exponent_schema() -> TableSchema {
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
