# Generalization flights beside two staggered walls (paper section VI-D, Fig. 7(e)), cf134.
# Wall A's face is the plane x = 0.5 m for y in [-0.9, -0.1]; wall B's is x = 0.35 m for y in
# [0.1, 0.9]. The nearest rotor hubs are 0.0575 m ahead of the centre of mass. Zones as in
# ceiling_multi.yaml. The near points keep d_w/R = 2: closer, the wall's pull makes a 5 cm/s
# approach overshoot into it.
vehicle: cf134
arena: {low: [-2.45, -1.85, 0.0], high: [2.45, 1.85, 2.1]}
start: {position: [-0.6, 0.0, 1.0], yaw: 0.0}
goals: []
obstacles:
  - {type: ground, height: 0.0}
  - {type: wall, center: [0.503, -0.5], size: [0.003, 0.4], height: 2.0, yaw: 0.0}
  - {type: wall, center: [0.353, 0.5], size: [0.003, 0.4], height: 2.0, yaw: 0.0}
route:
  - {zone: 8, to: [0.30, -0.5, 1.0]}
  - {zone: 1, to: [0.214, -0.5, 1.0]}
  - {zone: 1, to: [0.366, -0.5, 1.0]}
  - {zone: 1, to: [0.214, -0.5, 1.0]}
  - {zone: 2, to: [0.366, -0.5, 1.0]}
  - {zone: 2, to: [0.366, -0.3, 1.0]}
  - {zone: 3, to: [0.214, -0.15, 1.0]}
  - {zone: 3, to: [0.366, -0.15, 1.0]}
  - {zone: 3, to: [0.214, -0.15, 1.0]}
  - {zone: 6, to: [0.35, -0.15, 1.0]}
  - {zone: 6, to: [0.35, -0.03, 1.0]}   # 3 cm short of y = 0: a room draft must not carry a rotor onto wall B's end
  - {zone: 7, to: [0.18, -0.03, 1.0]}
  - {zone: 7, to: [0.18, 0.4, 1.0]}
  - {zone: 4, to: [0.216, 0.4, 1.0]}
  - {zone: 4, to: [0.216, 0.6, 1.0]}
  - {zone: 5, to: [0.064, 0.6, 1.0]}
  - {zone: 5, to: [0.216, 0.6, 1.0]}
  - {zone: 5, to: [0.064, 0.6, 1.0]}
  - {zone: 9, to: [0.2, 1.2, 1.0]}
  - {zone: 9, to: [0.6, 1.2, 1.0]}
