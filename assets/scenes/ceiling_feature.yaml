# cf134 under a small ceiling feature: a 0.3 m x 0.3 m plate (the procedural pool's smaller
# ceiling_feature, a light or a beam) whose lower face is 1.5 m above the floor, 6 mm thick like
# the acrylic plates. The temporal estimator's feature manoeuvres fly here (docs/temporal/report.md,
# "What the procedural collisions hit"): under a plate this small the rotors pass its edges often.
vehicle: cf134
arena: {low: [-2.45, -1.85, 0.0], high: [2.45, 1.85, 2.1]}
start: {position: [0.0, 0.0, 1.2], yaw: 0.0}
goals: []
obstacles:
  - {type: ground, height: 0.0}
  - {type: ceiling_feature, center: [0.0, 0.0], height: 1.5, size: [0.15, 0.15], thickness: 0.006}
