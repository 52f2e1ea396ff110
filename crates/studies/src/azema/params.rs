//! The Azéma study's parameters, declared once (type, unit, range, paper
//! value or CHOICE; spec §4 C.1–C.5); `experiments/azema.yaml` sets values.

use contract::param::{float, int};

contract::parameters! {
    /// Parameters of one packing and its biaxial test (spec §4).
    pub struct AzemaParams {
        alpha: f64 = float(0.5).range(0.0, 1.0).paper("fraction α of the particles that are rounded-cap rectangles (rcr)"),
        m_star: f64 = float(0.0).range(0.0, 1.0).paper("target homogeneity M* of the Lacey construction (0 homogeneous, 1 segregated; eq 1–2)"),
        n_particles: u64 = int(13000).min(16.0).paper("number of particles"),
        d_min: f64 = float(1.0e-3).unit("m").min(0.0).choice("smallest disk diameter (only ratios matter); d ∈ [d_min, 2 d_min], uniform by volume fraction"),
        eta: f64 = float(0.7).range(0.0, 1.0).paper("rcr elongation η = ΔR/R (L = 2ηR, R′ = (1 − η)R; λ = 1/(1 − η) = 3.33)"),
        density: f64 = float(2500.0).unit("kg/m^3").min(0.0).choice("areal density × unit thickness (only ratios matter)"),
        sigma0: f64 = float(1.0e4).unit("N/m").min(0.0).choice("confining stress σ₀ (2D: force per unit length)"),
        kappa: f64 = float(1.0e4).min(1.0).choice("stiffness level k_n/σ₀ of the DEM substitute (C.2; near-rigid)"),
        kt_over_kn: f64 = float(0.5).min(0.0).choice("tangential over normal stiffness (C.2)"),
        restitution: f64 = float(0.1).range(0.0, 1.0).choice("normal restitution e_n of the DEM substitute (C.2; CD has e = 0); the same damping ratio tangentially"),
        mu: f64 = float(0.5).min(0.0).paper("particle–particle friction of the biaxial test"),
        mu_wall: f64 = float(0.0).min(0.0).paper("particle–wall friction"),
        box_aspect: f64 = float(1.0).min(0.1).choice("width over height of the initial box (C.1: square)"),
        gas_fraction: f64 = float(0.3).range(0.01, 0.6).choice("solid fraction of the initial disk gas (a jittered square lattice) that is compressed into the dense disk packing (C.1's CHOICE alternative to the deposition: a random gas compressed with μ = 0)"),
        n_bands: u64 = int(10).min(1.0).choice("n_b, the bands of the homogeneous and intermediate constructions (C.1)"),
        lacey_tolerance: f64 = float(0.01).range(0.0, 1.0).paper("redraw the construction until |M − M*| < this"),
        lacey_draws: u64 = int(20000).min(1.0).choice("draws of the construction before the task fails naming the closest M"),
        lacey_realisations: u64 = int(200).min(2.0).choice("realisations of the homogeneous construction whose mean variance is S_r²"),
        compaction_inertial_number: f64 = float(0.005).min(0.0).choice("largest wall speed of the compactions, as ε̇√(m̄/σ₀) of the box"),
        servo_response: f64 = float(0.3).min(0.0).choice("servo walls' response time τ in units of √(m̄/k_n) against the wall contacts' summed stiffness (dem::WallControl::Stress; the walls are undamped, else their dashpots chatter against the servo)"),
        servo_contact_force: f64 = float(2.0).min(0.0).choice("the most a servo wall asks of one contact, in σ₀ d_max (d_max = 2 d_min): a wall touching a few particles of the loose mixture pressed its whole load σ₀ L onto them, 40 % of a thin rcr's cap at κ = 10³, and its release shot them through the gas (dem::WallControl::Stress); a dense packing's wall contacts carry about σ₀ d̄ each, well under the cap"),
        servo_integral: f64 = float(100.0).min(0.0).choice("servo walls' integral time in response times (a lateral wall that must keep moving does so without a standing stress error; 0: proportional only)"),
        settle_every: u64 = int(200).min(1.0).choice("steps between the compaction's checks of φ and Z"),
        settle_tolerance: f64 = float(1.0e-3).range(0.0, 1.0).paper("compacted when φ and Z change by less than this (relative) between checks and the wall stresses are within 1 % of σ₀ (C.1: 0.1 %)"),
        settle_checks: u64 = int(5).min(1.0).choice("consecutive checks the compaction criterion must hold"),
        settle_budget: f64 = float(40.0).min(1.0).choice("compaction budget: this many times the steps of crossing the box at the largest wall speed"),
        inertial_number: f64 = float(5.0e-4).min(0.0).paper("loading rate I = ε̇√(m̄/p) of the top wall (C.2: 5×10⁻⁴, ≤ 10⁻³)"),
        eps_q_end: f64 = float(0.6).min(0.0).paper("the test ends at ε_q = ε₁ − ε₂"),
        output_eps_q: f64 = float(0.005).min(0.0).paper("output every Δε_q"),
        steady_from: f64 = float(0.4).min(0.0).paper("the residual state: outputs with ε_q ≥ this (C.2: [0.4, 0.6])"),
        dt_factor: f64 = float(0.1).range(0.0, 1.0).choice("Δt = dt_factor √(m_min/k_n) (C.2)"),
        bins: u64 = int(18).min(4.0).choice("orientation bins on [0, π) of the harmonic fits of eq (6)"),
    }
}
