//! The stirrer study's parameters, declared once (type, unit, range, paper
//! value or CHOICE; spec §3 B.1–B.4, §6.3); `experiments/stirrer.yaml` sets
//! values. Defaults are the paper's run (2,060 spheres of 12 mm, D = 0.20 m,
//! Y = 5×10⁸ Pa, Δt = 1 µs, 10 s) with the spec's CHOICE screw.

use contract::param::{boolean, float, int, string};

contract::parameters! {
    /// Parameters of one stirrer run.
    pub struct StirrerParams {
        d: f64 = float(0.012).unit("m").min(0.0).paper("particle diameter (9, 12 or 15 mm; monodisperse)"),
        D: f64 = float(0.20).unit("m").min(0.0).paper("vessel diameter (λ = (D − D_s)/2d)"),
        omega_rpm: f64 = float(360.0).unit("rpm").min(0.0).paper("screw speed (36, 180, 360 rpm)"),
        n_particles: u64 = int(2060).min(1.0).paper("number of spheres"),
        vessel_height: f64 = float(0.55).unit("m").min(0.0).paper("vessel height L_c (Y from the flat bottom)"),
        lid: bool = boolean(true).choice("a closed lid at Y = L_c, same material (not stated in the seed)"),
        screw_outer_diameter: f64 = float(0.12823).unit("m").min(0.0).paper("screw outer diameter D_s"),
        shaft_diameter: f64 = float(0.025).unit("m").min(0.0).choice("shaft diameter (full height to the lid)"),
        pitch: f64 = float(0.12823).unit("m").min(0.0).choice("flight pitch (full pitch P = D_s)"),
        flight_thickness: f64 = float(0.002).unit("m").min(0.0).choice("flight thickness along Y"),
        flight_bottom: f64 = float(0.005).unit("m").min(0.0).choice("height of the flight's lower start (clearance below d, so no particle fits under it)"),
        turns: f64 = float(4.0).min(0.0).choice("turns of the flight (top ≈ 3 cm below the lid)"),
        handedness: String = string("right").one_of(&["right", "left"]).choice("helicoid handedness (right: Y rises as φ turns counter-clockwise seen from above)"),
        rotation: String = string("clockwise").one_of(&["clockwise", "counterclockwise"]).choice("sense of rotation seen from above; it must lift material (right-handed turned clockwise, or left-handed counter-clockwise)"),
        segments_per_turn: u64 = int(64).min(8.0).choice("flight triangulation: segments per turn (spec: ≥ 64)"),
        radial_segments: u64 = int(8).min(1.0).choice("flight triangulation: radial segments (spec: ≥ 8)"),
        shaft_segments: u64 = int(32).min(8.0).choice("shaft triangulation: segments around"),
        youngs_modulus: f64 = float(5.0e8).unit("Pa").min(0.0).paper("Young's modulus of particles and walls"),
        poisson_ratio: f64 = float(0.2).range(0.0, 0.5).paper("Poisson ratio"),
        restitution: f64 = float(0.9).range(0.0, 1.0).paper("coefficient of restitution"),
        friction: f64 = float(0.5).min(0.0).paper("sliding friction, particles and walls"),
        density: f64 = float(3600.0).unit("kg/m^3").min(0.0).paper("particle density"),
        g: f64 = float(9.8).unit("m/s^2").min(0.0).paper("gravity (−Y)"),
        dt: f64 = float(1.0e-6).unit("s").min(0.0).paper("time step"),
        fill_batch: u64 = int(500).min(1.0).choice("particles per batch of the rain"),
        fill_interval: f64 = float(0.1).unit("s").min(0.0).choice("time between batches"),
        fill_gap: f64 = float(0.012).unit("m").min(0.0).choice("a batch is released from this height above the level of the particles already in (their 90th height percentile; the bottom for the first batch)"),
        fill_fraction: f64 = float(0.25).range(0.01, 0.5).choice("solid fraction of a batch's release layer (sets its thickness)"),
        fill_speed: f64 = float(1.0).unit("m/s").min(0.0).choice("downward speed at release"),
        settle_ke: f64 = float(1.0e-7).min(0.0).choice("settled when E_kin < settle_ke · N_p m g d (spec B.3 for scaled profiles; the seed's 10⁻¹⁰ J is 1.3×10⁻⁹ of it at d = 12 mm)"),
        settle_max_time: f64 = float(10.0).unit("s").min(0.0).choice("settling time after the last batch: the most (settle_required) or the whole (if the criterion is not met first)"),
        settle_required: bool = boolean(true).choice("fail when the criterion is not met within settle_max_time; false (scaled profiles): start the screw on the bed as it is, recording the E_kin reached"),
        rotation_time: f64 = float(10.0).unit("s").min(0.0).paper("rotation after the step start"),
        frame_interval: f64 = float(0.01).unit("s").min(0.0).choice("frame interval (seed 0.1–0.2 s; 0.01 s resolves the MSD power law and τ_decorr)"),
        gamma_base: f64 = float(0.87).range(0.0, 1.0).paper("R of the mixing index (Siiriä & Yliruusi)"),
        gamma_every_frames: u64 = int(5).min(1.0).choice("Γ every this many frames (an O(N²) sum per frame; the fit needs no finer)"),
        plateau_from: f64 = float(8.0).unit("s").min(0.0).choice("Γ_max as the mean of Γ over t ≥ this"),
        ke_from: f64 = float(5.0).unit("s").min(0.0).choice("mean kinetic energy over t ≥ this"),
        mobilized_height_over_Lc: f64 = float(0.5).range(0.0, 1.0).paper("mobilized: above this fraction of L_c at any frame"),
        msd_fit_max: f64 = float(1.0).unit("s").min(0.0).choice("MSD power law fitted up to the earlier of this or where the local slope drops below 1"),
        vacf_t0: f64 = float(0.1).unit("s").min(0.0).choice("time origin of the paper-like VACF"),
        vacf_stationary_from: f64 = float(2.0).unit("s").min(0.0).choice("stationary VACF: first time origin"),
        vacf_stationary_to: f64 = float(8.0).unit("s").min(0.0).choice("stationary VACF: last time origin"),
        vacf_max_lag: f64 = float(2.0).unit("s").min(0.0).choice("longest lag of the stationary VACF"),
        tau_mix_max_fraction: f64 = float(0.333).range(0.0, 1.0).choice("τ_mix is reported (else NaN) when τ ≤ this × the rotation time, i.e. Γ is within 5 % of its plateau by the end"),
    }
}
