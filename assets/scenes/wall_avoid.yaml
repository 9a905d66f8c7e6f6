# Fig. 8(c): a 1.8 m wall slanted 26.6 degrees across the straight start-goal line. The side rays
# first see it about 0.35 m away and the perpendicular distance then closes gradually (0.45 m per m
# flown), so an estimator has time to feel it; flown without avoidance the vehicle hits it near x = 0.
# The vehicle starts turned by -90 degrees, so it flies along +x sideways and the wall, on its
# right in the world, faces its front rotor pair, as in the wall training flights.
vehicle: cf134
arena: {low: [-1.6, -1.2, 0.0], high: [1.6, 1.2, 2.0]}
start: {position: [-1.3, 0.0, 0.8], yaw: -1.5708, jitter: [0.05, 0.05, 0.05]}
goals:
  - [1.3, 0.0, 0.8]
task:
  switch_radius: 0.03
  goal_radius: 0.05
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01, out_of_arena: -10.0}
obstacles:
  - {type: ground, height: 0.0}
  # long axis along (cos 26.6 deg, sin 26.6 deg): from (-0.80, -0.40) to (0.80, 0.40); yaw = 26.6 - 90 deg
  - {type: wall, center: [0.0, 0.0], size: [0.003, 0.9], height: 1.6, yaw: -1.1071, jitter: [0.05, 0.05, 0.0]}
