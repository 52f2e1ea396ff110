# Issue #2 reference scenario: two steel spheres, head-on, Hertz–Mindlin.
dimension: 3
duration: 1.0e-4          # s
dt: 2.0e-8                # s (or: {fraction_of_critical: 0.05})
gravity: [0.0, 0.0, 0.0]
materials:
  steel: {density: 7850.0, youngs_modulus: 2.1e11, poisson_ratio: 0.3}
contact: {model: hertz_mindlin, restitution: 1.0, friction: 0.0}
particles:
  - {id: 0, position: [-0.0051, 0.0, 0.0], velocity: [1.5, 0.0, 0.0], radius: 0.005, material: steel}
  - {id: 1, position: [0.0051, 0.0, 0.0], velocity: [-1.5, 0.0, 0.0], radius: 0.005, material: steel}
walls: []
output: {frames_every: 1.0e-7}
