//! Result tables of the screw-conveyor stirrer study (seed 002, spec §3):
//! the per-run tables written by simulate and analyse, and the published
//! ones gathered over all runs by aggregate.
//!
//! Y is vertical (the screw's axis), t = 0 the screw's start. Γ is given
//! for both readings of the seed's g: `_Lc` for g = 1/L_c (as written) and
//! `_d` for g = 1/d (the only one that can reach the paper's Γ_max ≈ 0.7;
//! spec B.4). Overlaps δ/d are in units of the particle diameter.

use crate::TableDecl;

crate::table! {
    /// Derived quantities of one run, fixed in simulate (geometry, mass,
    /// time step, fill and settling as they went); analyse, aggregate and
    /// the report read them.
    pub mod setup = "setup.parquet", "stirrer_setup" {
        N_P: "N_p", U64, "";
        D_PARTICLE: "d", F64, "m";
        D_VESSEL: "D", F64, "m";
        LAMBDA: "lambda", F64, "";
        L_C: "L_c", F64, "m";
        OMEGA: "omega", F64, "rad/s";
        MASS: "mass", F64, "kg";
        DT: "dt", F64, "s";
        STEPS_PER_FRAME: "steps_per_frame", U64, "";
        /// Simulated time of the fill (the last batch's release) and of the
        /// settling after it.
        FILL_TIME: "fill_time", F64, "s";
        SETTLE_TIME: "settle_time", F64, "s";
        /// E_kin (translational + rotational) when the settling stopped.
        SETTLED_KE: "settled_ke", F64, "J";
        /// Height of the settled bed's highest particle top.
        BED_HEIGHT: "bed_height", F64, "m";
        /// Mean and largest δ/d over the contacts of the settled bed.
        OVERLAP_MEAN: "overlap_mean", F64, "";
        OVERLAP_MAX: "overlap_max", F64, "";
        /// Triangles of the screw mesh (flight + shaft).
        TRIANGLES: "triangles", U64, "";
    }
}

crate::table! {
    /// One row per frame of the rotation (simulate): what needs the contacts
    /// or the rotational state, which the frames do not carry in full.
    pub mod frame_stats = "frame_stats.parquet", "stirrer_frame_stats" {
        TIME: "time", F64, "s";
        /// Translational + rotational kinetic energy of all particles.
        KE: "ke", F64, "J";
        OVERLAP_MEAN: "overlap_mean", F64, "";
        OVERLAP_MAX: "overlap_max", F64, "";
    }
}

crate::table! {
    /// The settled bed's contact overlaps by height (seed Fig. 2A): one row
    /// per height bin that holds contacts; `run` names the run when gathered.
    pub mod overlap_profile = "overlap_profile.parquet", "stirrer_overlap_profile" {
        RUN: "run", Str, "";
        HEIGHT: "height", F64, "m";
        OVERLAP_MEAN: "overlap_mean", F64, "";
        CONTACTS: "contacts", U64, "";
    }
}

crate::table! {
    /// One row per frame of one run (analyse; gathered by aggregate). Γ is
    /// computed every `gamma_every_frames` frames and NaN between; the VACF
    /// columns are the paper-like C_α(τ) from t₀ = `vacf_t0` at τ = time − t₀
    /// (NaN before t₀).
    pub mod series = "series.parquet", "stirrer_series" {
        RUN: "run", Str, "";
        TIME: "time", F64, "s";
        GAMMA_LC: "gamma_Lc", F64, "";
        GAMMA_D: "gamma_d", F64, "";
        MSD_X: "msd_x", F64, "m^2";
        MSD_Y: "msd_y", F64, "m^2";
        MSD_Z: "msd_z", F64, "m^2";
        VACF_X: "vacf_x", F64, "";
        VACF_Y: "vacf_y", F64, "";
        VACF_Z: "vacf_z", F64, "";
        KE: "ke", F64, "J";
        /// Fraction of particles above the mobilisation height at this frame.
        ABOVE: "above", F64, "";
    }
}

crate::table! {
    /// The stationary VACF of one run, C_α(τ) averaged over the time origins
    /// t₀ in [`vacf_stationary_from`, `vacf_stationary_to`] (analyse;
    /// gathered by aggregate).
    pub mod vacf = "vacf.parquet", "stirrer_vacf" {
        RUN: "run", Str, "";
        TAU: "tau", F64, "s";
        VACF_X: "vacf_x", F64, "";
        VACF_Y: "vacf_y", F64, "";
        VACF_Z: "vacf_z", F64, "";
    }
}

crate::table! {
    /// One row per run (analyse writes one row as `run.parquet`; aggregate
    /// gathers them into the published summary). `gamma_fit_a`, `tau_mix`
    /// and their errors are for g = 1/d; `_Lc` columns for g = 1/L_c.
    pub mod summary = "summary.parquet", "stirrer_summary" {
        RUN: "run", Str, "";
        D_PARTICLE: "d", F64, "m";
        D_VESSEL: "D", F64, "m";
        LAMBDA: "lambda", F64, "";
        OMEGA_RPM: "omega_rpm", F64, "rpm";
        N_P: "N_p", U64, "";
        SEED: "seed", U64, "";
        YOUNGS_MODULUS: "youngs_modulus", F64, "Pa";
        ROTATION_TIME: "rotation_time", F64, "s";
        /// Mean Γ over t ≥ `plateau_from`.
        GAMMA_MAX_LC: "gamma_max_Lc", F64, "";
        GAMMA_MAX_D: "gamma_max_d", F64, "";
        /// Γ = a(1 − b e^{−t/τ}) fitted over the whole rotation.
        GAMMA_FIT_A: "gamma_fit_a", F64, "";
        GAMMA_FIT_A_STDERR: "gamma_fit_a_stderr", F64, "";
        GAMMA_FIT_B: "gamma_fit_b", F64, "";
        /// τ of the fit, NaN when no plateau is reached (3τ beyond the run).
        TAU_MIX: "tau_mix", F64, "s";
        TAU_MIX_STDERR: "tau_mix_stderr", F64, "s";
        /// τ of the fit whether or not the plateau is reached.
        TAU_FIT: "tau_fit", F64, "s";
        GAMMA_FIT_A_LC: "gamma_fit_a_Lc", F64, "";
        TAU_MIX_LC: "tau_mix_Lc", F64, "s";
        /// Fraction of particles that were above the mobilisation height at
        /// any frame of the rotation.
        MOBILIZED: "mobilized", F64, "";
        /// MSDr = b t^a on the spec's window (first frame to the earlier of
        /// 1 s or where the local slope drops below 1).
        MSD_A: "msd_a", F64, "";
        MSD_LN_B: "msd_ln_b", F64, "";
        MSD_FIT_TO: "msd_fit_to", F64, "s";
        /// First zero of the paper-like C_X(τ) (t₀ = `vacf_t0`), NaN if none.
        TAU_DECORR: "tau_decorr", F64, "s";
        /// The same from the stationary VACF.
        TAU_DECORR_STATIONARY: "tau_decorr_stationary", F64, "s";
        /// Mean E_kin (translational + rotational) over t ≥ `ke_from`.
        KE_MEAN: "ke_mean", F64, "J";
        /// Mean δ/d over the contacts of the settled bed.
        OVERLAP_MEAN: "overlap_mean", F64, "";
        /// E_kin/(N_p m g d) when the screw started (the settling criterion's value).
        SETTLED_KE: "settled_ke", F64, "";
        /// Largest δ/d at any frame of the rotation.
        OVERLAP_MAX: "overlap_max", F64, "";
        PLATEAU_FROM: "plateau_from", F64, "s";
    }
}

/// The per-run analyse output (one row of the summary).
pub const RUN_ROW: TableDecl = TableDecl {
    file: "run.parquet",
    ..summary::TABLE
};

/// The screw (flight and shaft) as a binary STL in the body frame at the
/// screw's start, for ParaView or LIGGGHTS (`fix mesh/surface`): a declared
/// output that is a file, not a table (no columns).
pub const SCREW: TableDecl = TableDecl {
    file: "screw.stl",
    name: "stirrer_screw",
    description: "The screw (helicoid flight and shaft) of the first run as binary STL, metres, Y up, at the screw's start.",
    columns: &[],
};

/// Published tables, in report order.
pub const PUBLISHED: &[TableDecl] = &[
    summary::TABLE,
    series::TABLE,
    vacf::TABLE,
    overlap_profile::TABLE,
    SCREW,
];
