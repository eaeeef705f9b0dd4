name: inspect-box-holes
base:
  position: [0.0, 0.0, 1.0]
  rpy: [0.0, 0.0, 0.0]
start: [2.05, 0.0, -2.05, 0.3, 1.85, -2.15]
objects:
- name: part
  type: mesh
  file: box-holes.ply
  scale: 1.0
  position: [0.16, 0.0, 0.92]
  rpy: [0.0, 0.0, 0.0]
- name: table
  type: box
  size: [0.16, 0.16, 0.01]
  position: [0.2, 0.0, 0.899]
  rpy: [0.0, 0.0, 0.0]
targets: []
