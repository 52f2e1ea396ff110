# 2D binary mixtures of disks and rounded-cap rectangles (rcr) at rcr
# fraction α and homogeneity M*, compacted isotropically and sheared in a
# biaxial test between walls (Azéma, Preechawuttipong & Radjai 2016; spec §4,
# seed 003). The paper used contact dynamics; this is the spec's soft-DEM
# substitute (C.2).
name: azema
study: azema
description: Strength, packing fraction, fabric and force anisotropies and the stress partition of disk/rcr mixtures under biaxial compression.
# Parameters are declared by the study (crates/studies/src/azema/params.rs:
# type, unit, range, the paper's value or our CHOICE; `repro schema` lists
# them). Defaults are the paper's 13,000 particles, κ = 10⁴ and I = 5×10⁻⁴;
# the profiles reduce them as spec §6.3 says.
profiles:
  smoke:
    n_particles: 300
    kappa: 1.0e3
    inertial_number: 5.0e-3
    eps_q_end: 0.15
    grid:
      zip:
        alpha: [0.5]
        m_star: [0.0]
      seed: 1
  quick:
    n_particles: 1500
    kappa: 1.0e3
    inertial_number: 1.0e-3
    eps_q_end: 0.5
    grid:
      # α = 0 and 1 (the strength ratio) and α = 0.5 homogeneous and
      # segregated (M* independence, k_dr, the partials)
      zip:
        alpha: [0.0, 1.0, 0.5, 0.5]
        m_star: [0.0, 0.0, 0.0, 1.0]
      seed: 1
  paper:
    grid:
      # α = 0.1 … 0.9 × M* ∈ {0, 0.1, …, 0.9, 0.97} (99 packings), plus
      # α = 0 and α = 1: 101 tests (spec C.1 counts "110 packings", which
      # its own lists do not give)
      zip:
        alpha: [0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 1.0]
        m_star: [0.0, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97, 0.0]
      seed: 1
stages: [simulate, analyse, aggregate]
