# Spheres rolling down a triangulated tray (ASCII STL, 128 triangles, tilted
# 5° about y) that turns slowly about the vertical: contacts with faces,
# edges and vertices of a moving triangle mesh.
dimension: 3
duration: 0.1
dt: {fraction_of_critical: 0.02}
gravity: [0.0, 0.0, -9.81]
materials:
  glass: {density: 2500.0}
contact: {model: linear, kn: 1.0e4, kt_over_kn: 0.29, restitution: 0.5, friction: 0.5}
particles:
  - {id: 0, position: [0.0, 0.0, 0.008], velocity: [0.0, 0.0, 0.0], radius: 0.005, material: glass}
  - {id: 1, position: [0.03, 0.02, 0.01], velocity: [0.0, -0.1, 0.0], radius: 0.006, material: glass}
  - {id: 2, position: [-0.04, -0.03, 0.012], velocity: [0.05, 0.0, 0.0], radius: 0.004, material: glass}
walls:
  - {type: mesh, file: meshes/tray.stl, point: [0, 0, 0], rotation_axis: [0, 0, 1], angular_velocity: 0.5, friction: 0.3}
output: {frames_every: 1.0e-3, contacts_every: 1.0e-2}
