# The maze of the paper's Fig. 1(a): three walls, alternately attached to either side, to zigzag around.
vehicle: cf134
arena: {low: [-2.0, -1.2, 0.0], high: [2.0, 1.2, 2.1]}
start: {position: [-1.5, 0.0, 0.6], yaw: 0.0}
goals:
  - [1.5, 0.0, 0.6]
obstacles:
  - {type: ground, height: 0.0}
  - {type: wall, center: [-0.8, -0.4], size: [0.003, 0.8], height: 1.5, yaw: 0.0}
  - {type: wall, center: [0.0, 0.4], size: [0.003, 0.8], height: 1.5, yaw: 0.0}
  - {type: wall, center: [0.8, -0.4], size: [0.003, 0.8], height: 1.5, yaw: 0.0}
