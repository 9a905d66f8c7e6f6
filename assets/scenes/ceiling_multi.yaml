# Generalization flights under two ceiling plates (paper section VI-D, Fig. 7(c)), cf134.
# Plate A's lower face is 1.5 m up, plate B's 1.4 m; a 0.4 m gap between them. The route's zones:
#   1, 3, 5  toward-and-away motion like the training flights (A's centre, A's edge, B)
#   2, 4     near-constant, strongly felt IPE (moving sideways close under A, under B)
#   6, 7     transitions: strong to weak IPE (out from under A), weak to strong (in under B)
#   8, 9     perpendicular and horizontal motion together, in front of and beyond the obstacles
# Heights are of the centre of mass; the rotor plane is 2 cm above it (R = 0.0381 m).
vehicle: cf134
arena: {low: [-2.45, -1.85, 0.0], high: [2.45, 1.85, 2.1]}
start: {position: [-1.3, 0.0, 1.3], yaw: 0.0}
goals: []
obstacles:
  - {type: ground, height: 0.0}
  - {type: ceiling, center: [-0.5, 0.0], height: 1.5, size: [0.3, 0.3], thickness: 0.006}
  - {type: ceiling, center: [0.5, 0.0], height: 1.4, size: [0.3, 0.3], thickness: 0.006}
route:
  - {zone: 8, to: [-0.55, 0.0, 1.40]}
  - {zone: 1, to: [-0.55, 0.0, 1.26]}
  - {zone: 1, to: [-0.55, 0.0, 1.42]}
  - {zone: 1, to: [-0.55, 0.0, 1.26]}
  - {zone: 2, to: [-0.55, 0.0, 1.42]}
  - {zone: 2, to: [-0.35, 0.12, 1.42]}
  - {zone: 3, to: [-0.25, 0.1, 1.26]}
  - {zone: 3, to: [-0.25, 0.1, 1.42]}
  - {zone: 3, to: [-0.25, 0.1, 1.26]}
  - {zone: 6, to: [-0.25, 0.0, 1.40]}
  - {zone: 6, to: [0.0, 0.0, 1.40]}
  - {zone: 7, to: [0.0, 0.0, 1.30]}
  - {zone: 7, to: [0.4, 0.0, 1.30]}
  - {zone: 4, to: [0.4, 0.0, 1.32]}
  - {zone: 4, to: [0.6, 0.1, 1.32]}
  - {zone: 5, to: [0.6, 0.1, 1.15]}
  - {zone: 5, to: [0.6, 0.1, 1.32]}
  - {zone: 5, to: [0.6, 0.1, 1.15]}
  - {zone: 9, to: [1.3, 0.0, 1.0]}
