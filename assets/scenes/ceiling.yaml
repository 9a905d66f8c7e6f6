# cf134 under a 1.2 m x 1.2 m acrylic ceiling plate whose lower face is 1.5 m above the floor.
vehicle: cf134
arena: {low: [-2.45, -1.85, 0.0], high: [2.45, 1.85, 2.1]}
start: {position: [0.0, 0.0, 1.2], yaw: 0.0}
goals: []
obstacles:
  - {type: ground, height: 0.0}
  - {type: ceiling, center: [0.0, 0.0], height: 1.5, size: [0.6, 0.6], thickness: 0.006}
