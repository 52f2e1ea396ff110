# A sphere dropped onto a frictional plane (μ = 0.3 on the plane).
dimension: 3
duration: 0.2
dt: {fraction_of_critical: 0.02}
gravity: [0.0, 0.0, -9.81]
materials:
  glass: {density: 2500.0}
contact: {model: linear, kn: 1.0e4, kt_over_kn: 0.29, restitution: 0.5, friction: 0.5}
particles:
  - {id: 0, position: [0.0, 0.0, 0.02], velocity: [0.1, 0.0, 0.0], radius: 0.005, material: glass}
walls:
  - {type: plane, point: [0, 0, 0], normal: [0, 0, 1], friction: 0.3}
output: {frames_every: 1.0e-3, contacts_every: 1.0e-2}
