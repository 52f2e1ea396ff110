# 2D: 150 disks (areal mass, disk inertia) in a rotating circle.
dimension: 2
mass_model: disk
thickness: 1.0
duration: 0.2
dt: {fraction_of_critical: 0.05}
gravity: [0.0, -9.81]
materials:
  glass: {density: 2500.0}
contact: {model: linear, kn: 1.0e5, kt_over_kn: 0.29, restitution: 0.71, friction: 0.5}
packing:
  count: 150
  seed: 3
  region: {type: cylinder, center: [0, 0], radius: 0.037}
  size: {distribution: uniform_by_volume, r_min: 0.001, r_max: 0.002}
walls:
  - {type: cylinder, point: [0, 0], radius: 0.04, angular_velocity: 15.66, friction: 1.5}
output: {frames_every: 0.01}
