# Rotary kiln mixing, 3D and 2D (Finnie, Kruyt et al. 2005; spec §2).
# Defaults are the paper's values; CHOICE values of the spec are marked.
name: kiln
study: rotary_kiln
description: Longitudinal diffusion D, transverse mixing speed S and flow regimes in a horizontal drum.
parameters:
  dim: {default: 3, min: 2, max: 3}
  Fr: {default: 1.0, min: 0.0, description: "Froude number Ω²R/g"}
  J: {default: 0.3, min: 0.01, max: 0.6, description: "filling degree (N_p = J·53,333 at R/r̄ = 40)"}
  R_over_r: {default: 40.0, min: 2.0}
  L_over_R: {default: 2.0, min: 0.1}
  r_mean: {default: 0.0025, unit: m, min: 0.0, description: "CHOICE: absolute size"}
  density: {default: 2500.0, unit: kg/m^3, min: 0.0, description: "CHOICE"}
  std_over_mean: {default: 0.04, min: 0.0}
  max_over_min: {default: 1.4, min: 1.0}
  phi_2d: {default: 0.78, min: 0.0, max: 1.0, description: "2D: N_p = J φ (R/r̄)²"}
  kappa: {default: 2.0e4, min: 1.0, description: "CHOICE: k_n r̄/(m̄ g)"}
  dt_factor: {default: 30.0, min: 1.0, description: "Δt = Δt_crit / dt_factor, Δt_crit = 2√(m*_min/k_n)"}
  restitution: {default: 0.71, min: 0.0, max: 1.0}
  kt_over_kn: {default: 0.29, min: 0.0}
  mu_particles: {default: 0.5, min: 0.0}
  mu_mantle: {default: 1.5, min: 0.0}
  mu_end_walls: {default: 0.01, min: 0.0}
  revolutions: {default: 40.0, min: 1.0}
  frames_per_rev: {default: 4, min: 1, description: "CHOICE: output every 0.25 rev"}
  fill_spacing: {default: 2.2, min: 2.0, description: "CHOICE: fill lattice spacing / r_max"}
  cell_over_r: {default: 2.5, min: 2.0, description: "CHOICE: slice and cell size Δ = 2.5 r̄ ≥ d_max"}
  settle_ke: {default: 1.0e-4, min: 0.0, description: "CHOICE: E_kin/(N m̄ g r̄) below which the bed counts as settled"}
  settle_speed: {default: 1.0e-2, min: 0.0, description: "CHOICE: max|v|/√(g r̄) (spec 1e-3; 1e-2 so rattlers do not stall the fill)"}
  settle_max_time: {default: 2.0, unit: s, min: 0.0}
  cataract_fall_over_R: {default: 0.5, min: 0.0, description: "CHOICE: a particle is in a cataract after no contact for the time of a free fall over this many R"}
  regime_rolling_below: {default: 0.003, description: "CHOICE: thresholds on the fraction of particles in a cataract"}
  regime_cataracting_above: {default: 0.01}
  regime_centrifuging_above: {default: 0.9}
grid:
  cartesian:
    dim: [3, 2]
    Fr: [0.25, 0.56, 1.0, 1.56, 2.25]
    J: [0.2, 0.3, 0.4]
profiles:
  smoke:
    revolutions: 10
    kappa: 5.0e3
    dt_factor: 5.0
    settle_max_time: 0.5
    grid:
      # two 3D drum speeds so that every report figure (the D* exponent and
      # the two-speed velocity field among them) has data
      zip:
        dim: [3, 3, 2]
        R_over_r: [8.0, 8.0, 20.0]
        Fr: [1.0, 2.25, 1.0]
  quick:
    revolutions: 20
    kappa: 1.0e4
    dt_factor: 10.0
    settle_max_time: 1.0
    grid:
      zip:
        dim: [3, 3, 3, 3, 3, 2, 2, 2, 2, 2]
        R_over_r: [15.0, 15.0, 15.0, 15.0, 15.0, 40.0, 40.0, 40.0, 40.0, 40.0]
        Fr: [0.25, 1.0, 2.25, 1.0, 1.0, 0.25, 1.0, 2.25, 1.0, 1.0]
        J: [0.3, 0.3, 0.3, 0.2, 0.4, 0.3, 0.3, 0.3, 0.2, 0.4]
  paper: {}
stages: [simulate, analyse, aggregate]
