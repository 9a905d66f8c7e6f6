# Parameters of the quad1250 vehicle (assets/vehicles/quad1250.xml). Units: SI unless a key says otherwise.
# Rigid-body values (mass, inertia, rotor positions, rotor radius) live in the MJCF; everything a
# user may want to change per experiment lives here and can be overridden with gym.make(config=...).
vehicle: quad1250

motor:
  # Thrust curve: T = max_thrust * u**2 for the normalised command u in [0, 1]. Assumption: thrust
  # grows with the square of rotor speed and speed with command (momentum theory, fixed pitch).
  thrust_curve: quadratic
  max_thrust: 6.5           # N per rotor: thrust-to-weight 2.1 (assumption); hover u = 0.69
  time_constant: 0.04       # s, 10-inch propeller motors (assumption)
  yaw_torque_ratio: 0.016   # m, reaction torque per newton of thrust (assumption, scales with R)

proximity:
  ray_rate_hz: 100          # ray casts per second; at <= 0.25 m/s the rotor moves < 2.5 mm between casts
  d_max: 1.0                # m; misses and hits beyond count as this far; also caps the info distances
  disk_rays: 4              # rays on a ring across each rotor disk, plus one at the hub
  ring_fraction: 0.7        # ring radius as a fraction of R (the blade's thrust centroid)
  min_distance_ratio: 0.5   # d/R below which every model is evaluated at this value (keeps ratios bounded)
  ground:
    model: exponential      # exponential (eq. 2) | cheeseman_bennett (eq. 1) | none
    exponential: {a: 0.379, b: 0.4}     # cf134's d/R calibration (dimensionless, no data for this vehicle)
    cheeseman_bennett: {}
  ceiling:
    # the simulation study models the in-ceiling effect by eq. (1) (paper, section IV)
    model: cheeseman_bennett # momentum_ceiling (eq. 3) | cheeseman_bennett (eq. 1) | exponential | none
    momentum_ceiling: {f_t: 5.5}        # cf134's d/R calibration (dimensionless, no data for this vehicle)
    cheeseman_bennett: {}
    exponential: {a: 0.155, b: 0.3}
  wall:
    model: exponential_wall # exponential_wall | none
    # per rotor: horizontal force toward the wall = force_ratio * exp(-decay * d_w/R) * T_rotor;
    # torque tilting the thrust toward the wall = torque_ratio * exp(-decay * d_w/R) * T_rotor * R.
    exponential_wall: {force_ratio: 0.03, torque_ratio: 0.287, decay: 0.5}

wake:
  # Time-correlated (Ornstein-Uhlenbeck) fluctuation of each rotor's thrust and wall force, with
  # relative intensity base_intensity + proximity_gain * |T/T_inf - 1 + wall term|.
  enabled: true
  base_intensity: 0.01      # relative thrust std far from any surface
  proximity_gain: 0.15      # extra relative std per unit of IPE intensity
  correlation_time: 0.05    # s

noise_scale: 1.0            # multiplies every sensor and wake standard deviation; 0 = noiseless

sensors:
  imu:                      # same IMU class as cf134 (the paper's simulation gives none)
    gyro_noise: 0.004       # rad/s per sample
    gyro_bias: 0.0087       # rad/s, std of the per-episode constant bias (0.5 deg/s)
    acc_noise: 0.027        # m/s^2 per sample
    acc_bias: 0.05          # m/s^2, std of the per-episode constant bias
  mocap:                    # OptiTrack Flex 13 (paper, section V)
    rate_hz: 120
    latency: 0.01           # s, camera-to-controller delay (radio link, assumption)
    position_noise: 0.0002  # m
    attitude_noise: 0.002   # rad

estimator:
  rate_hz: 100              # EKF prediction rate (the Crazyflie's Kalman filter predicts at 100 Hz)
  gyro_noise: 0.004         # rad/s, process noise of the attitude error state
  bias_random_walk: 0.0005  # rad/s/sqrt(s)
  attitude_measurement_noise: 0.002   # rad, mocap attitude noise assumed by the filter
  initial_attitude_std: 0.01          # rad
  initial_bias_std: 0.01              # rad/s
  translation_bandwidth: 30.0         # rad/s, fixed-gain position/velocity observer driven by the IMU

control:
  position:                 # Crazyflie-style outer loop, output [phi_d, theta_d, psi_d, T_d]
    rate_hz: 20
    # z stiffer than x, y: eq. (1) pulls the vehicle toward the ceiling with ~6 1/s^2 at d/R = 1.2
    kp: [5.0, 5.0, 12.0]    # 1/s^2
    kd: [3.5, 3.5, 5.5]     # 1/s
    ki: [1.5, 1.5, 3.0]     # 1/s^3
    integral_limit: 3.0     # m/s^2, bound on the integral term's acceleration
    max_tilt: 0.35          # rad
  attitude:                 # 500 Hz, angle error -> body-rate setpoint
    kp: [6.0, 6.0, 3.0]     # 1/s
    max_rate: [2.0, 2.0, 1.5]   # rad/s
  rate:                     # 500 Hz, rate error -> torque = J * (kp e + ki int e)
    kp: [20.0, 20.0, 8.0]   # 1/s
    ki: [60.0, 60.0, 6.0]   # 1/s^2: integrator zero at 3 rad/s
    integral_limit: 2.0     # rad/s

env:
  max_speed: 0.25           # m/s, velocity action of magnitude 1
  terminate_on_collision: true
