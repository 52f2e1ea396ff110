//! The Kruyt study's parameters, declared once (type, unit, range, paper
//! value or CHOICE; spec §5 D.1); `experiments/kruyt.yaml` sets values.

use contract::param::{float, int, string};

contract::parameters! {
    /// Parameters of one biaxial test (spec §5 D.1, D.4).
    pub struct KruytParams {
        mu: f64 = float(0.5).min(0.0).paper("interparticle friction of the test (S0: 'various', 0 and ∞; 10 stands for ∞)"),
        state: String = string("dense").one_of(&["dense", "loose"]).paper("initial state: dense or loose assembly"),
        n_particles: u64 = int(50000).min(16.0).paper("number of disks"),
        r_mean: f64 = float(1.0e-3).unit("m").min(0.0).choice("mean disk radius (only ratios matter)"),
        std_over_mean: f64 = float(0.25).range(0.0, 1.0).choice("lognormal radii: standard deviation over mean (prevents 2D crystallisation)"),
        r_min_over_mean: f64 = float(0.5).range(0.0, 1.0).choice("truncation of the radii below, over r̄"),
        r_max_over_mean: f64 = float(2.0).min(1.0).choice("truncation of the radii above, over r̄"),
        density: f64 = float(2500.0).unit("kg/m^3").min(0.0).choice("disk density (disks of unit thickness)"),
        p0: f64 = float(1.0e4).unit("N/m").min(0.0).choice("confining pressure (2D)"),
        kappa: f64 = float(1000.0).min(1.0).choice("stiffness level κ = k_n/p₀"),
        kt_over_kn: f64 = float(0.5).min(0.0).choice("tangential over normal stiffness"),
        spring_rotation: String = string("rotate").one_of(&["rotate", "project"]).choice("the tangential spring turns with the contact keeping its length (rotate), or loses its normal part (project, LIGGGHTS): project drops spring energy that no ledger term counts"),
        restitution: f64 = float(0.5).range(0.0, 1.0).choice("normal restitution (viscous normal damping; no tangential or global damping, so all dissipation enters D)"),
        mu_dense_prep: f64 = float(0.0).min(0.0).choice("friction during the compaction of a dense assembly"),
        mu_loose_prep: f64 = float(10.0).min(0.0).choice("friction during the compaction of a loose assembly"),
        gas_fraction: f64 = float(0.15).range(0.01, 0.5).choice("solid fraction of the initial gas (a jittered square lattice)"),
        compaction_inertial_number: f64 = float(0.02).min(0.0).choice("largest compaction rate ε̇√(m̄/p₀) of the isotropic servo (which slows in proportion to (p₀ − σ)/p₀)"),
        prep_tolerance: f64 = float(0.01).range(0.0, 1.0).choice("compaction ends when both principal stresses are within this fraction of p₀"),
        relax_window: u64 = int(2000).min(10.0).choice("relaxation by kinetic-energy quenches: most steps of one cycle (from rest until E_kin passes its maximum)"),
        relax_ke: f64 = float(1.0e-8).min(0.0).paper("relaxed when the largest E_kin/(N p₀ r̄²) of a quench cycle is below this (spec D.1)"),
        relax_max_windows: u64 = int(2000).min(1.0).choice("quench cycles before the task fails (the criterion and its reached value are named)"),
        inertial_number: f64 = float(1.0e-4).min(0.0).paper("loading rate I = ε̇₁√(m̄/p₀) (paper ≤ 10⁻⁴)"),
        eps1_end: f64 = float(0.15).min(0.0).choice("the test ends at this axial strain ε₁ (ε_S ≈ 0.3 at constant p)"),
        output_strain: f64 = float(1.0e-3).min(0.0).choice("output every Δε₁"),
        servo_response: f64 = float(0.05).min(0.0).choice("servo response time in wave-transit times of the cell's affine stiffness (dem::domain; the affine stiffness overestimates a packing's, so this is well below 1: 0.02 and 0.05 hold p within 1 % in the engine test, 0.1 does not; replaces the spec's K_p ≈ 20, whose proportional law alone runs p 2.5–3.5 % high)"),
        servo_integral: f64 = float(100.0).min(0.0).choice("servo integral time in response times (removes the offset of the volume-keeping feed-forward under dilatancy)"),
        dt_factor: f64 = float(10.0).min(1.0).choice("Δt = Δt_crit / dt_factor, Δt_crit = 2√(m*_min/k_n)"),
        steady_from_eps_s: f64 = float(0.1).min(0.0).choice("the steady ('∞') state: outputs with ε_S ≥ this (spec D.3)"),
        peak_window: u64 = int(5).min(1.0).choice("the peak of q/p is that of a running mean over this many outputs"),
        slope_window: u64 = int(9).min(3.0).choice("outputs for the dilatancy slope at the peak"),
    }
}
