# Procedural layouts (ipe_gym/layouts.py): at every reset the generator places this scene's pool
# of obstacles so that the straight line from the drawn start to the drawn goal runs into one of
# them, then places up to three more anywhere. `layout.split` picks the train or test stream of
# layouts, `layout.difficulty` a row of `layout.levels`.
vehicle: cf134
arena: {low: [-1.8, -1.3, 0.0], high: [1.8, 1.3, 1.6]}
start: {position: [-1.5, 0.0, 0.5], yaw: 0.0}   # replaced by each layout's start
goals:
  - [1.5, 0.0, 0.5]                              # replaced by each layout's goal
task:
  switch_radius: 0.03
  goal_radius: 0.05
  weights: {progress: 10.0, collision: -10.0, success: 10.0, time: -0.01, out_of_arena: -10.0}
layout:
  split: test
  difficulty: 1
  motifs: [ramp, ceiling, ceiling_feature, wall, corner]
  margin: 0.3          # m, start and goal from the arena's ends along x
  lateral: 0.6         # m, start and goal within |y| <= 0.6
  spacing: 0.3         # m, between different obstacles
  attempts: 500
  # obstacles: [least, most] in a layout; clearance (m): start and goal from any obstacle;
  # max_slope: steepest ramp of the pool allowed (rise over run); wall_angle (deg): wall to line
  levels:
    - {obstacles: [1, 1], clearance: 0.35, max_slope: 0.35, wall_angle: [20, 30]}
    - {obstacles: [1, 2], clearance: 0.30, max_slope: 0.45, wall_angle: [20, 35]}
    - {obstacles: [1, 3], clearance: 0.25, max_slope: 0.55, wall_angle: [20, 40]}
    - {obstacles: [2, 4], clearance: 0.20, max_slope: 0.60, wall_angle: [20, 40]}
# The pool, each at the origin (the layout places it): ramps of three slopes (rise over run 0.33,
# 0.5 and 0.57) with platforms, two ceiling plates and two small ceiling features (1 m up before
# the layout moves them), and four 1.2 m walls taller than the arena.
obstacles:
  - {type: ground, height: 0.0}
  - {type: ramp, start: [0.0, 0.0], length: 0.6, width: 0.8, rise: 0.2, platform_length: 0.4}
  - {type: ramp, start: [0.0, 0.0], length: 0.6, width: 0.8, rise: 0.3, platform_length: 0.4}
  - {type: ramp, start: [0.0, 0.0], length: 0.7, width: 0.8, rise: 0.4, platform_length: 0.3}
  - {type: ceiling, center: [0.0, 0.0], height: 1.0, size: [0.5, 0.5]}
  - {type: ceiling, center: [0.0, 0.0], height: 1.0, size: [0.4, 0.6]}
  - {type: ceiling_feature, center: [0.0, 0.0], height: 1.0, size: [0.15, 0.15]}
  - {type: ceiling_feature, center: [0.0, 0.0], height: 1.0, size: [0.2, 0.12]}
  - {type: wall, center: [0.0, 0.0], size: [0.003, 0.6], height: 1.8}
  - {type: wall, center: [0.0, 0.0], size: [0.003, 0.6], height: 1.8}
  - {type: wall, center: [0.0, 0.0], size: [0.003, 0.6], height: 1.8}
  - {type: wall, center: [0.0, 0.0], size: [0.003, 0.6], height: 1.8}
