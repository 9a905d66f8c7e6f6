# The paper's simulation study (section IV): quad1250 under a ceiling whose lower face is at
# z = 2.0 m; the rotor plane is 0.05 m above the centre of mass, so d_c/R in [1.2, 6.3] (R = 0.127 m)
# is the centre-of-mass band z in [1.15, 1.80] m.
vehicle: quad1250
arena: {low: [-3.0, -3.0, 0.0], high: [3.0, 3.0, 2.1]}
start: {position: [0.0, 0.0, 1.55], yaw: 0.0}
goals: []
obstacles:
  - {type: ground, height: 0.0}
  - {type: ceiling, center: [0.0, 0.0], height: 2.0, size: [2.0, 2.0], thickness: 0.01}
