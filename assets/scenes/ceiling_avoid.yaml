# Fig. 8(b): the straight start-goal line climbs under a ceiling plate; flown without avoidance the
# rotors strike its underside (the line crosses the plate's height about 0.15 m before its end).
vehicle: cf134
arena: {low: [-1.6, -1.0, 0.0], high: [1.6, 1.0, 1.6]}
start: {position: [-1.2, 0.0, 0.7], yaw: 0.0, jitter: [0.05, 0.1, 0.02]}
goals:
  - [1.2, 0.0, 1.2]
task:
  switch_radius: 0.03
  goal_radius: 0.05
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01, out_of_arena: -10.0}
obstacles:
  - {type: ground, height: 0.0}
  - {type: ceiling, center: [0.0, 0.0], height: 1.0, size: [0.5, 0.5], thickness: 0.006, jitter: [0.1, 0.1, 0.03]}
