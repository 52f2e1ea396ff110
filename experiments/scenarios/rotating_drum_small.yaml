# A small rotating drum (R = 40 mm, L = 40 mm, μ = 1.5 mantle, 0.01 end walls):
# 300 random spheres, rotating at Ω = 15.66 rad/s (Fr = 1).
dimension: 3
duration: 0.2
dt: {fraction_of_critical: 0.05}
gravity: [0.0, 0.0, -9.81]
materials:
  glass: {density: 2500.0}
contact: {model: linear, kn: 1.0e3, kt_over_kn: 0.29, restitution: 0.71, friction: 0.5}
packing:
  - count: 300
    seed: 7
    region: {type: cylinder, center: [0, 0, 0], axis: x, radius: 0.037, lo: 0.002, hi: 0.038}
    size: {distribution: truncated_lognormal, mean: 0.002, std_over_mean: 0.04}
walls:
  - {type: cylinder, point: [0, 0, 0], axis: [1, 0, 0], radius: 0.04, angular_velocity: 15.66, friction: 1.5}
  - {type: plane, point: [0, 0, 0], normal: [1, 0, 0], friction: 0.01, angular_velocity: 15.66, rotation_axis: [1, 0, 0]}
  - {type: plane, point: [0.04, 0, 0], normal: [-1, 0, 0], friction: 0.01, angular_velocity: 15.66, rotation_axis: [1, 0, 0]}
output: {frames_every: 0.01}
