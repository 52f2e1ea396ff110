# 3,000 polydisperse spheres settling in a box with friction: large enough
# that the parallel pair pass really splits into blocks (used by the
# thread-count determinism test).
dimension: 3
duration: 0.02
dt: {fraction_of_critical: 0.05}
gravity: [0.0, 0.0, -9.81]
materials:
  glass: {density: 2500.0}
contact: {model: linear, kn: 2.0e3, kt_over_kn: 0.29, restitution: 0.5, friction: 0.5}
packing:
  - count: 3000
    seed: 11
    region: {type: box, lo: [0, 0, 0], hi: [0.05, 0.05, 0.08]}
    size: {distribution: uniform_by_volume, r_min: 0.0008, r_max: 0.0012}
walls:
  - {type: plane, point: [0, 0, 0], normal: [0, 0, 1], friction: 0.5}
  - {type: plane, point: [0, 0, 0], normal: [1, 0, 0]}
  - {type: plane, point: [0, 0, 0], normal: [0, 1, 0]}
  - {type: plane, point: [0.05, 0.05, 0], normal: [-1, 0, 0]}
  - {type: plane, point: [0.05, 0.05, 0], normal: [0, -1, 0]}
output: {frames_every: 0.005, contacts_every: 0.01}
