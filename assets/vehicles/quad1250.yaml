# quad1250, the paper's simulated 1.25 kg quadrotor (assets/vehicles/quad1250.xml, quad1250.md).
# What differs from base.yaml (cf134's values, where the other keys have their units and sources).
motor:
  max_thrust: 6.5           # N per rotor: thrust-to-weight 2.1 (assumption); hover u = 0.69
  time_constant: 0.04       # s, 10-inch propeller motors (assumption)
  yaw_torque_ratio: 0.016   # m, reaction torque per newton of thrust (assumption, scales with R)

proximity:
  d_max: 1.0                # m; misses and hits beyond count as this far; also caps the info distances
  # the ground keeps cf134's d/R calibration of eq. (2) (dimensionless, no data for this vehicle)
  ceiling:
    # the simulation study models the in-ceiling effect by eq. (1) (paper, section IV); eq. (3)
    # keeps cf134's d/R calibration (dimensionless, no data for this vehicle)
    model: cheeseman_bennett

sensors:
  imu: {}                   # same IMU class as cf134 (the paper's simulation gives none)

control:
  position:
    # z stiffer than x, y: eq. (1) pulls the vehicle toward the ceiling with ~6 1/s^2 at d/R = 1.2
    kp: [5.0, 5.0, 12.0]    # 1/s^2
    kd: [3.5, 3.5, 5.5]     # 1/s
    ki: [1.5, 1.5, 3.0]     # 1/s^3
  attitude:
    kp: [6.0, 6.0, 3.0]     # 1/s
    max_rate: [2.0, 2.0, 1.5]   # rad/s
  rate:
    kp: [20.0, 20.0, 8.0]   # 1/s
    ki: [60.0, 60.0, 6.0]   # 1/s^2: integrator zero at 3 rad/s
