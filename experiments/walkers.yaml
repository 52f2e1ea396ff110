# Synthetic study that exercises the pipeline end to end without the engine:
# 1D random walkers with a known diffusion coefficient, D recovered from the
# mean squared displacement (linear regression and an argmin fit).
name: walkers
study: random_walkers
description: Random walkers with known D; the fit must recover it.
# Parameters (declared in crates/studies/src/walkers/params.rs; `repro
# schema` lists them) are at their defaults: 4,000 walkers, 200 steps of 0.01 s.
grid:
  cartesian:
    D: [1.0e-3, 2.0e-3, 4.0e-3]
  replicates: 2
  seed: 1
profiles:
  smoke: {walkers: 500, steps: 50, frame_every: 5}
  quick: {}
  paper: {walkers: 100000, steps: 1000}
stages: [simulate, analyse, aggregate]
