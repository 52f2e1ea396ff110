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
