# Fig. 8(a): fly from the start to the goal past a ground feature. The feature is a ramp up to a
# level platform, so the floor under the straight start-goal line rises gradually (the estimators
# see a closing distance, not a step); flown without avoidance, that line runs into the slope.
vehicle: cf134
arena: {low: [-1.6, -1.0, 0.0], high: [1.6, 1.0, 1.5]}
# jitter: half-widths (m) of the uniform offsets drawn at each reset from the seed
start: {position: [-1.2, 0.0, 0.2], yaw: 0.0, jitter: [0.05, 0.1, 0.02]}
goals:
  - [1.2, 0.0, 0.2]
task:
  switch_radius: 0.03       # m, planar error that moves on to the next goal (paper, section VII)
  goal_radius: 0.05         # m, 3-D distance to the last goal that counts as success
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01, out_of_arena: -10.0}   # per m / once / once / per step
obstacles:
  - {type: ground, height: 0.0}
  # rises 0.2 m over 0.6 m from x = -0.6, then a 0.5 m platform: the top is 0.2 m, the start's height
  - {type: ramp, start: [-0.6, 0.0], length: 0.6, width: 0.8, rise: 0.2, platform_length: 0.5, yaw: 0.0,
     jitter: [0.1, 0.1, 0.03]}
