# Calibration of the flow-regime classifier (spec A.5; issue #10): the two
# reference cells of the paper's Fig. 4, 3D at J = 40 %: Fr = 0.25 (rolling)
# and Fr = 2.25 (cataracting), at the same scale as the kiln experiment's
# profile. Rule, fixed before this experiment was run: with f_r and f_c the
# fractions of particles in a cataract of the rolling and of the cataracting
# cell, regime_rolling_below = f_r + (f_c − f_r)/3 and
# regime_cataracting_above = f_r + 2(f_c − f_r)/3. The thresholds it gave are
# frozen in experiments/kiln.yaml; the report's section of this experiment
# shows the calibration.
name: kiln_calibration
study: rotary_kiln
description: The two reference cells of Fig. 4 (3D, J = 40 %, Fr = 0.25 and 2.25) for the regime thresholds.
grid:
  zip:
    dim: [3, 3]
    Fr: [0.25, 2.25]
    J: [0.4, 0.4]
profiles:
  smoke:
    revolutions: 10
    kappa: 5.0e3
    dt_factor: 5.0
    # a cap, not a criterion (settle_ke and settle_speed decide): 0.5 s was
    # marginal. After the re-sort change of 7e9b1da, which moved only the
    # round-off, one sphere of the R/r̄ = 12 calibration bed still moved at
    # 0.056 √(g r̄) at 0.5 s; it was at rest by 0.75 s. The quick profile's 1 s.
    settle_max_time: 1.0
    grid:
      # R/r̄ = 12: the fill lattice of an R/r̄ = 8 or 10 drum holds fewer
      # spheres than J = 40 % asks for (144 of 171, 328 of 333)
      zip:
        dim: [3, 3]
        R_over_r: [12.0, 12.0]
        Fr: [0.25, 2.25]
        J: [0.4, 0.4]
  quick:
    revolutions: 20
    kappa: 1.0e4
    dt_factor: 10.0
    settle_max_time: 1.0
    grid:
      zip:
        dim: [3, 3]
        R_over_r: [15.0, 15.0]
        Fr: [0.25, 2.25]
        J: [0.4, 0.4]
  paper: {}
stages: [simulate, analyse, aggregate]
