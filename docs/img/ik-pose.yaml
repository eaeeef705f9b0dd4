# A pose with 14 IK solutions on both directions of l3 along L, for docs/img/ik-branches.png:
#   tentacle render docs/img/ik-pose.yaml -o docs/img/ik-branches.png
name: ik-pose
base:
  position: [0.0, 0.0, 0.0]
  rpy: [0.0, 0.0, 0.0]
start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
objects: []
targets:
- name: pose
  position: [0.095, 0.016, 0.081]
  direction: [0.372, 0.924, -0.088]
