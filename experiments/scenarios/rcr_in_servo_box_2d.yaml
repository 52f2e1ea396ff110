# 2D: rounded-cap rectangles (rcr: a segment of length 14 mm swept by a
# 3 mm disk) and disks in a box whose right and top walls are lines held at
# 50 N/m by stress servos, the left and bottom walls fixed (issue #13).
dimension: 2
mass_model: disk
thickness: 1.0
duration: 0.2
dt: {fraction_of_critical: 0.05}
gravity: [0.0, 0.0]
materials:
  glass: {density: 1000.0}
contact: {model: linear, kn: 1.0e5, kt_over_kn: 0.5, restitution: 0.3, friction: 0.3}
particles:
  - {id: 0, position: [0.010, 0.010], radius: 0.008}
  - {id: 1, position: [0.030, 0.010], shape: {type: rcr, length: 0.014, cap_radius: 0.003}, angle: 0.3}
  - {id: 2, position: [0.050, 0.010], radius: 0.007}
  - {id: 3, position: [0.010, 0.030], shape: {type: rcr, length: 0.014, cap_radius: 0.003}, angle: 1.6}
  - {id: 4, position: [0.030, 0.030], radius: 0.009}
  - {id: 5, position: [0.050, 0.030], shape: {type: rcr, length: 0.014, cap_radius: 0.003}, angle: 2.5}
  - {id: 6, position: [0.010, 0.050], radius: 0.006}
  - {id: 7, position: [0.030, 0.050], shape: {type: rcr, length: 0.014, cap_radius: 0.003}}
  - {id: 8, position: [0.050, 0.050], radius: 0.008}
walls:
  - {type: plane, point: [0, 0], normal: [1, 0], friction: 0.0}
  - {type: plane, point: [0, 0], normal: [0, 1], friction: 0.0}
  - {type: line, point: [0.06, 0], normal: [-1, 0], friction: 0.0, control: {stress: 50.0, response: 2.0e-3, max_speed: 0.05}}
  - {type: line, point: [0, 0.06], normal: [0, -1], friction: 0.0, control: {stress: 50.0, response: 2.0e-3, max_speed: 0.05}}
output: {frames_every: 0.01, contacts_every: 0.05}
