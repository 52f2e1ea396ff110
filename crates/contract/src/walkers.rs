//! Result tables of the random-walker study (synthetic: recovers a known D).

crate::table! {
    /// One diffusion-coefficient fit of one run (analyse output).
    pub mod diffusion = "diffusion.parquet", "diffusion_fit" {
        WALKERS: "walkers", U64, "";
        SEED: "seed", U64, "";
        D_TRUE: "D_true", F64, "m^2/s";
        D_LINEAR: "D_linear", F64, "m^2/s";
        D_LINEAR_STDERR: "D_linear_stderr", F64, "m^2/s";
        D_FIT: "D_fit", F64, "m^2/s";
        D_FIT_STDERR: "D_fit_stderr", F64, "m^2/s";
        FIT_RMS: "fit_rms", F64, "m^2";
    }
}

crate::table! {
    /// One row per grid point (published).
    pub mod summary = "summary.parquet", "walkers_summary" {
        TASK: "task", Str, "";
        WALKERS: "walkers", U64, "";
        SEED: "seed", U64, "";
        D_TRUE: "D_true", F64, "m^2/s";
        D_FIT: "D_fit", F64, "m^2/s";
        D_FIT_STDERR: "D_fit_stderr", F64, "m^2/s";
        D_LINEAR: "D_linear", F64, "m^2/s";
        RELATIVE_ERROR: "relative_error", F64, "";
    }
}

/// Published tables, in report order.
pub const PUBLISHED: &[crate::TableDecl] = &[summary::TABLE];
