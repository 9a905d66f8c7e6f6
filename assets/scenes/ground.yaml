# cf134 above the floor of the paper's 4.9 m x 3.7 m x 2.1 m flight volume (section V).
vehicle: cf134
arena: {low: [-2.45, -1.85, 0.0], high: [2.45, 1.85, 2.1]}   # m; leaving it ends the episode
start: {position: [0.0, 0.0, 0.3], yaw: 0.0}                  # m, rad (centre of mass)
goals: []
obstacles:
  - {type: ground, height: 0.0}
