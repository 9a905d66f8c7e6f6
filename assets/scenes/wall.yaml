# cf134 beside a 1.6 m wide, 2 m tall acrylic wall whose face is the plane x = 0.5 m.
vehicle: cf134
arena: {low: [-2.45, -1.85, 0.0], high: [2.45, 1.85, 2.1]}
start: {position: [0.0, 0.0, 1.0], yaw: 0.0}
goals: []
obstacles:
  - {type: ground, height: 0.0}
  - {type: wall, center: [0.503, 0.0], size: [0.003, 0.8], height: 2.0, yaw: 0.0}
