# Synthetic study that exercises the pipeline end to end without the engine:
# 1D random walkers with a known diffusion coefficient, D recovered from the
# mean squared displacement (linear regression and an argmin fit).
name: walkers
study: random_walkers
description: Random walkers with known D; the fit must recover it.
parameters:
  walkers: {default: 4000, min: 1}
  D: {default: 1.0e-3, unit: m^2/s, min: 0.0}
  dt: {default: 0.01, unit: s, min: 0.0}
  steps: {default: 200, min: 1}
  frame_every: {default: 10, min: 1}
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
