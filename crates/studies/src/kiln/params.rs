//! The kiln's parameters, declared once (type, unit, range, paper value or
//! CHOICE); `experiments/kiln.yaml` sets values, the loader checks them.

use contract::param::{float, int};

contract::parameters! {
    /// Parameters of one kiln run (spec §2, A.1–A.7).
    pub struct KilnParams {
        dim: u64 = int(3).range(2.0, 3.0).paper("3: spheres in a drum; 2: disks in its cross-section"),
        Fr: f64 = float(1.0).min(0.0).paper("Froude number Ω²R/g"),
        J: f64 = float(0.3).range(0.01, 0.6).paper("filling degree (N_p = J·53,333 at R/r̄ = 40, L/R = 2)"),
        R_over_r: f64 = float(40.0).min(2.0).paper("drum radius over mean particle radius"),
        L_over_R: f64 = float(2.0).min(0.1).paper("drum length over radius (3D)"),
        r_mean: f64 = float(0.0025).unit("m").min(0.0).choice("absolute particle size"),
        density: f64 = float(2500.0).unit("kg/m^3").min(0.0).choice("particle density"),
        g: f64 = float(9.81).unit("m/s^2").min(0.0).choice("gravitational acceleration"),
        std_over_mean: f64 = float(0.04).min(0.0).paper("radius distribution: standard deviation over mean"),
        max_over_min: f64 = float(1.4).min(1.0).paper("radius distribution: truncation r_max/r_min"),
        phi_2d: f64 = float(0.78).range(0.0, 1.0).paper("2D: N_p = J φ (R/r̄)²"),
        kappa: f64 = float(2.0e4).min(1.0).choice("stiffness k_n r̄/(m̄ g)"),
        dt_factor: f64 = float(30.0).min(1.0).paper("Δt = Δt_crit / dt_factor, Δt_crit = 2√(m*_min/k_n)"),
        restitution: f64 = float(0.71).range(0.0, 1.0).paper("coefficient of restitution"),
        kt_over_kn: f64 = float(0.29).min(0.0).paper("tangential over normal stiffness"),
        mu_particles: f64 = float(0.5).min(0.0).paper("friction between particles"),
        mu_mantle: f64 = float(1.5).min(0.0).paper("friction particle–mantle"),
        mu_end_walls: f64 = float(0.01).min(0.0).paper("friction particle–end walls"),
        revolutions: f64 = float(40.0).min(1.0).paper("drum revolutions after the start of rotation"),
        frames_per_rev: u64 = int(4).min(1.0).choice("output every 1/frames_per_rev revolution"),
        fill_spacing: f64 = float(2.2).min(2.0).choice("fill lattice spacing / r_max"),
        cell_over_r: f64 = float(2.5).min(2.0).choice("axial slice size Δ = cell_over_r · r̄ ≥ d_max (⟨c⟩), and the finest transverse cell tried"),
        grid_m_random_min: f64 = float(0.95).range(0.0, 1.0).choice("the transverse M(n) grid is the finest on which random colourings of the settled bed give M ≥ this (spec A.7)"),
        slip_layer_over_r: f64 = float(2.0).min(0.0).choice("wall layer for the slip ratio: particles within this many r̄ of the mantle"),
        settle_ke: f64 = float(1.0e-4).min(0.0).choice("E_kin/(N m̄ g r̄) below which the bed counts as settled"),
        settle_speed: f64 = float(1.0e-2).min(0.0).choice("max|v|/√(g r̄) below which the bed counts as settled (spec 1e-3; 1e-2 so rattlers do not stall the fill)"),
        settle_max_time: f64 = float(2.0).unit("s").min(0.0).choice("longest settling time"),
        cataract_fall_over_R: f64 = float(0.5).min(0.0).choice("a particle is in a cataract after no contact for the time of a free fall over this many R"),
        regime_rolling_below: f64 = float(0.003).min(0.0).choice("rolling below this fraction of particles in a cataract"),
        regime_cataracting_above: f64 = float(0.01).min(0.0).choice("cataracting above this fraction in a cataract"),
        regime_centrifuging_above: f64 = float(0.9).min(0.0).choice("centrifuging above this co-rotating fraction"),
    }
}
