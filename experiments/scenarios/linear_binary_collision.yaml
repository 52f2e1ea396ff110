# The same collision with the linear spring–dashpot and a density-only material.
dimension: 3
duration: 1.0e-2          # s
dt: {fraction_of_critical: 0.02}
gravity: [0.0, 0.0, 0.0]
materials:
  steel: {density: 7850.0}
contact: {model: linear, kn: 1.0e4, kt_over_kn: 0.29, restitution: 0.5, friction: 0.5}
particles:
  - {id: 0, position: [-0.0051, 0.0, 0.0], velocity: [1.5, 0.0, 0.0], radius: 0.005, material: steel}
  - {id: 1, position: [0.0051, 0.0, 0.0], velocity: [-1.5, 0.0, 0.0], radius: 0.005, material: steel}
walls: []
output: {frames_every: 1.0e-4, contacts_every: 1.0e-4}
