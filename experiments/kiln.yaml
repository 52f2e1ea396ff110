# Rotary kiln mixing, 3D and 2D (Finnie, Kruyt et al. 2005; spec §2).
name: kiln
study: rotary_kiln
description: Longitudinal diffusion D, transverse mixing speed S and flow regimes in a horizontal drum.
# Parameters are declared by the study (crates/studies/src/kiln/params.rs:
# type, unit, range, the paper's value or our CHOICE; `repro schema` lists
# them). Every one is at its default here (the paper's values, spec §2);
# `parameters:` would override a value for every task of this experiment.
parameters:
  # Regime thresholds frozen from the calibration experiment
  # (experiments/kiln_calibration.yaml, quick profile, 2026-12-16: f_r = 0,
  # f_c = 0.0759 % of particles in a cataract; rule f_r + (f_c − f_r)/3 and
  # f_r + 2(f_c − f_r)/3). Caveat in the report: the cataracting reference
  # cell was 85 % co-rotating at that scale.
  regime_rolling_below: 0.000253
  regime_cataracting_above: 0.000506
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
    # a cap, not a criterion (settle_ke and settle_speed decide): raised
    # from 0.5 s with kiln_calibration.yaml's, where 0.5 s proved marginal,
    # to the quick profile's 1 s
    settle_max_time: 1.0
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
      # 3D at R/r̄ = 15: all five Fr at J = 30 % (for β) and J = 20, 40 % at
      # Fr = 1; 2D at R/r̄ = 40: three Fr at J = 30 % and the two J; a 3D slab
      # at R/r̄ = 40 (L/R = 0.5, N ≈ 4,000, 10 revolutions) at the 2D runs'
      # J = 30 % and Fr, so that S_2D > S_3D compares equal R/r̄, J and Fr
      # (issue #10). Two seeds per point, one for the slab: its three runs
      # are 70 % of the profile's CPU time, and one seed keeps the profile
      # within its 12-minute budget on 2 cores (the comparison then pairs the
      # slab with the 2D run of the same seed).
      zip:
        dim: [3, 3, 3, 3, 3, 3, 3, 2, 2, 2, 2, 2, 3, 3, 3]
        R_over_r: [15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 40.0, 40.0, 40.0, 40.0, 40.0, 40.0, 40.0, 40.0]
        L_over_R: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 0.5, 0.5, 0.5]
        revolutions: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 10.0, 10.0, 10.0]
        Fr: [0.25, 0.56, 1.0, 1.56, 2.25, 1.0, 1.0, 0.25, 1.0, 2.25, 1.0, 1.0, 0.25, 1.0, 2.25]
        J: [0.3, 0.3, 0.3, 0.3, 0.3, 0.2, 0.4, 0.3, 0.3, 0.3, 0.2, 0.4, 0.3, 0.3, 0.3]
      replicates: [2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 1, 1, 1]
      seed: 1
  paper: {}
stages: [simulate, analyse, aggregate]
