# The maze of the paper's Fig. 1(a): three walls, alternately attached to either side, to zigzag around.
# Each goal lies diagonally beyond the next wall, so every straight segment between consecutive goals
# crosses a wall (0.2 to 0.5 m short of its free end): flown blind, the vehicle strikes it; sliding
# along it, the field's attraction leads round the free end.
vehicle: cf134
arena: {low: [-2.0, -1.2, 0.0], high: [2.0, 1.2, 2.1]}
start: {position: [-1.6, -0.6, 0.6], yaw: -0.7854, jitter: [0.05, 0.05, 0.05]}   # jitter: reset offsets (m)
# one goal in each bay between walls, 0.4 m from them; each switches at 0.03 m planar error
goals:
  - [-0.4, 0.8, 0.6]
  - [0.4, -0.8, 0.6]
  - [1.3, 0.85, 0.6]
task:
  switch_radius: 0.03
  goal_radius: 0.05
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01, out_of_arena: -10.0}
obstacles:
  - {type: ground, height: 0.0}
  # free ends at y = 0.5, -0.5, 0.5; gaps of 0.7 m to the arena's side
  - {type: wall, center: [-0.8, -0.35], size: [0.003, 0.85], height: 1.5, yaw: 0.0, jitter: [0.03, 0.05, 0.0]}
  - {type: wall, center: [0.0, 0.35], size: [0.003, 0.85], height: 1.5, yaw: 0.0, jitter: [0.03, 0.05, 0.0]}
  - {type: wall, center: [0.8, -0.35], size: [0.003, 0.85], height: 1.5, yaw: 0.0, jitter: [0.03, 0.05, 0.0]}
