# The course of the paper's Fig. 1(b) and 8(d): a ramp up to a level platform, a wall on the
# platform to fly around, then a small ceiling feature on the way to the second goal.
vehicle: cf134
arena: {low: [-2.0, -1.5, 0.0], high: [2.0, 1.5, 2.1]}
start: {position: [-1.3, 0.0, 0.15], yaw: 0.0, jitter: [0.05, 0.05, 0.0]}   # jitter: reset offsets (m)
goals:
  - [0.35, -0.55, 0.45]      # beside the wall's end, above the platform
  - [1.3, -0.2, 0.5]         # past the ceiling feature
# goal 1 switches to goal 2 at 0.03 m planar error (paper, section VII); success within 0.05 m of goal 2
task:
  switch_radius: 0.03
  goal_radius: 0.05
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01}
obstacles:
  - {type: ground, height: 0.0}
  # rises 0.3 m over 0.8 m along +x from x = -1.0, then a 0.8 m level platform
  - {type: ramp, start: [-1.0, 0.0], length: 0.8, width: 0.8, rise: 0.3, platform_length: 0.8, yaw: 0.0,
     jitter: [0.03, 0.03, 0.0]}
  - {type: wall, center: [0.35, 0.15], size: [0.003, 0.45], height: 1.2, yaw: 0.0, jitter: [0.03, 0.05, 0.0]}
  - {type: ceiling_feature, center: [0.9, -0.35], height: 0.65, size: [0.15, 0.15], thickness: 0.006, jitter: [0.05, 0.05, 0.03]}
