# The maze of the paper's Fig. 1(a): three walls, alternately attached to either side, to zigzag around.
vehicle: cf134
arena: {low: [-2.0, -1.2, 0.0], high: [2.0, 1.2, 2.1]}
start: {position: [-1.5, 0.0, 0.6], yaw: 0.0, jitter: [0.05, 0.1, 0.05]}   # jitter: reset offsets (m)
# through the middle of each gap, then the exit; each switches at 0.03 m planar error
goals:
  - [-0.8, 0.8, 0.6]
  - [0.0, -0.8, 0.6]
  - [0.8, 0.8, 0.6]
  - [1.5, 0.0, 0.6]
task:
  switch_radius: 0.03
  goal_radius: 0.05
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01}
obstacles:
  - {type: ground, height: 0.0}
  - {type: wall, center: [-0.8, -0.4], size: [0.003, 0.8], height: 1.5, yaw: 0.0, jitter: [0.03, 0.05, 0.0]}
  - {type: wall, center: [0.0, 0.4], size: [0.003, 0.8], height: 1.5, yaw: 0.0, jitter: [0.03, 0.05, 0.0]}
  - {type: wall, center: [0.8, -0.4], size: [0.003, 0.8], height: 1.5, yaw: 0.0, jitter: [0.03, 0.05, 0.0]}
