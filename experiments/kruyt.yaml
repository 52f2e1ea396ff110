# 2D biaxial tests of polydisperse disks in a periodic cell at various
# interparticle friction μ, dense and loose (Kruyt; spec §5, seed 000).
name: kruyt
study: kruyt
description: Strength, dilatancy, stress–force–fabric, energy and dissipation of 2D periodic biaxial tests at constant p.
# Parameters are declared by the study (crates/studies/src/kruyt/params.rs:
# type, unit, range, the paper's value or our CHOICE; `repro schema` lists
# them). Defaults are the spec's D.1 choices and the paper's 50,000 disks
# at I = 10⁻⁴; the profiles reduce them as spec §6.3 says.
grid:
  cartesian:
    mu: [0.0, 0.1, 0.25, 0.5, 1.0, 10.0]
    state: [dense, loose]
  seed: 1
profiles:
  smoke:
    n_particles: 1000
    inertial_number: 5.0e-3
    eps1_end: 0.08
    grid:
      zip:
        mu: [0.0, 0.5]
        state: [dense, dense]
      seed: 1
  quick:
    n_particles: 3000
    inertial_number: 1.0e-3
    eps1_end: 0.15
    grid:
      zip:
        mu: [0.0, 0.1, 0.5, 10.0, 0.5]
        state: [dense, dense, dense, dense, loose]
      seed: 1
  paper: {}
stages: [simulate, analyse, aggregate]
