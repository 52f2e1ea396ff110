# Screw-conveyor stirrer: 2,060 Hertz–Mindlin spheres in a vertical
# cylinder lifted by a rotating helicoid screw (seed 002, spec §3).
name: stirrer
study: stirrer
description: Mixing index Γ(t), τ_mix, mobilization, MSD power law and VACF of a vertical screw stirrer, over the gap λ and the screw speed ω.
# Parameters are declared by the study (crates/studies/src/stirrer/params.rs:
# type, unit, range, the paper's value or our CHOICE; `repro schema` lists
# them). Defaults are the paper's: Y = 5×10⁸ Pa, Δt = 1 µs, 10 s of
# rotation, and the spec's CHOICE screw (shaft 25 mm, full pitch, 2 mm
# flight, 4 turns from 5 mm, right-handed, turned clockwise seen from above).
# The paper grid: d = 12, 15, 9 mm with four vessels each (λ from 1.3 to
# 5.1), at 36, 180 and 360 rpm (36 runs).
grid:
  zip:
    d: [0.012, 0.012, 0.012, 0.012, 0.015, 0.015, 0.015, 0.015, 0.009, 0.009, 0.009, 0.009]
    D: [0.20, 0.18, 0.17, 0.16, 0.28, 0.24, 0.20, 0.18, 0.22, 0.20, 0.18, 0.16]
  cartesian:
    omega_rpm: [36.0, 180.0, 360.0]
  seed: 1
profiles:
  # spec §6.3 "Stirrer": a 10× softer Y (the seed found the flow insensitive
  # to Y at the stiff end; the overlap check verifies it) and Δt = 20 µs
  # (≈ 7 % of the Rayleigh time at that Y). The scaled profiles settle for
  # a fixed time (1 s with the rain, spec §6.3) and start the screw on the
  # bed as it is: E_kin < 10⁻⁷ N_p m g d takes many seconds (spheres roll
  # down the flight at the bed's surface); the report gives the E_kin reached.
  smoke:
    n_particles: 300
    youngs_modulus: 5.0e7
    dt: 2.0e-5
    settle_max_time: 0.5
    settle_required: false
    rotation_time: 1.0
    plateau_from: 0.7
    ke_from: 0.5
    vacf_stationary_from: 0.3
    vacf_stationary_to: 0.6
    vacf_max_lag: 0.4
    grid:
      zip:
        d: [0.012]
        D: [0.16]
        omega_rpm: [360.0]
      seed: 1
  quick:
    youngs_modulus: 5.0e7
    dt: 2.0e-5
    settle_max_time: 0.6
    settle_required: false
    rotation_time: 3.0
    plateau_from: 2.0
    ke_from: 1.5
    vacf_stationary_from: 1.0
    vacf_stationary_to: 2.0
    vacf_max_lag: 1.0
    grid:
      zip:
        d: [0.012, 0.012]
        D: [0.16, 0.20]
      cartesian:
        omega_rpm: [36.0, 360.0]
      seed: 1
  paper: {}
stages: [simulate, analyse, aggregate]
