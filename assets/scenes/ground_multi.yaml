# Generalization flights over two raised blocks (paper section VI-D, Fig. 7(a)), cf134.
# Block A's top is 0.15 m up, block B's 0.3 m; a 0.4 m gap of bare floor between them. Zones as in
# ceiling_multi.yaml: 1, 3, 5 training-like; 2, 4 near-constant strong IPE; 6, 7 transitions; 8, 9
# combined motion in front of and beyond the obstacles.
vehicle: cf134
arena: {low: [-2.45, -1.85, 0.0], high: [2.45, 1.85, 2.1]}
start: {position: [-1.3, 0.0, 0.5], yaw: 0.0}
goals: []
obstacles:
  - {type: ground, height: 0.0}
  - {type: block, center: [-0.5, 0.0], size: [0.3, 0.3], height: 0.15}
  - {type: block, center: [0.5, 0.0], size: [0.3, 0.3], height: 0.3}
route:
  - {zone: 8, to: [-0.55, 0.0, 0.22]}
  - {zone: 1, to: [-0.55, 0.0, 0.36]}
  - {zone: 1, to: [-0.55, 0.0, 0.19]}
  - {zone: 1, to: [-0.55, 0.0, 0.36]}
  - {zone: 2, to: [-0.55, 0.0, 0.19]}
  - {zone: 2, to: [-0.35, 0.12, 0.19]}
  - {zone: 3, to: [-0.25, 0.1, 0.36]}
  - {zone: 3, to: [-0.25, 0.1, 0.19]}
  - {zone: 3, to: [-0.25, 0.1, 0.36]}
  - {zone: 6, to: [-0.25, 0.0, 0.22]}
  - {zone: 6, to: [0.0, 0.0, 0.22]}
  - {zone: 7, to: [0.0, 0.0, 0.36]}
  - {zone: 7, to: [0.4, 0.0, 0.36]}
  - {zone: 4, to: [0.4, 0.0, 0.34]}
  - {zone: 4, to: [0.6, 0.1, 0.34]}
  - {zone: 5, to: [0.6, 0.1, 0.51]}
  - {zone: 5, to: [0.6, 0.1, 0.34]}
  - {zone: 5, to: [0.6, 0.1, 0.51]}
  - {zone: 9, to: [1.3, 0.0, 0.6]}
