# The course of the paper's Fig. 1(b) and 8(d): a ramp up to a level platform, a wall on the
# platform to fly around, then a small ceiling feature on the way to the second goal.
# The start is at the foot of the ramp, 0.1 m up, so the straight line to goal 1 meets the ramp
# just below its top edge (about 10 mm under it at x = -0.2): flown blind, the vehicle strikes the
# slope. The straight line from goal 1 to goal 2 climbs into the ceiling feature's underside.
vehicle: cf134
arena: {low: [-2.0, -1.5, 0.0], high: [2.0, 1.5, 2.1]}
start: {position: [-1.25, 0.0, 0.1], yaw: 0.0, jitter: [0.05, 0.05, 0.0]}   # jitter: reset offsets (m)
goals:
  - [0.2, -0.3, 0.38]        # on the platform (0.08 m above it), beside the wall's end
  - [1.4, -0.2, 0.7]         # past the wall and the ceiling feature, above the feature's height
# goal 1 switches to goal 2 at 0.03 m planar error (paper, section VII); success within 0.05 m of goal 2
task:
  switch_radius: 0.03
  goal_radius: 0.05
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01, out_of_arena: -10.0}
obstacles:
  - {type: ground, height: 0.0}
  # rises 0.3 m over 0.8 m along +x from x = -1.0, then a 0.8 m level platform
  - {type: ramp, start: [-1.0, 0.0], length: 0.8, width: 0.8, rise: 0.3, platform_length: 0.8, yaw: 0.0,
     jitter: [0.03, 0.03, 0.0]}
  # on the platform, from y = -0.1 to 0.8 at x = 0.45
  - {type: wall, center: [0.45, 0.35], size: [0.003, 0.45], height: 1.2, yaw: 0.0, jitter: [0.03, 0.03, 0.0]}
  - {type: ceiling_feature, center: [0.95, -0.25], height: 0.62, size: [0.2, 0.2], thickness: 0.006, jitter: [0.03, 0.03, 0.02]}
