# The parameters every vehicle starts from: the paper's robot, cf134 (assets/vehicles/cf134.xml).
# Units: SI unless a key says otherwise. A vehicle's own YAML (<name>.yaml beside its MJCF) states
# only what differs; it may not add keys. Rigid-body values (mass, inertia, rotor positions, rotor
# radius) live in each vehicle's MJCF; everything a user may want to change per experiment lives
# here and can be overridden with gym.make(config=...). A user's IPE model brings its own parameter
# block (proximity.<surface>.<model>), so it needs no entry here.

motor:
  # Thrust curve: T = max_thrust * u**2 for the normalised command u in [0, 1]. Assumption: thrust
  # grows with the square of rotor speed and speed with command (momentum theory, fixed pitch).
  thrust_curve: quadratic
  max_thrust: 0.85          # N per rotor: thrust-to-weight 2.6, typical of 3-inch 2S quadrotors; hover u = 0.62
  time_constant: 0.02       # s, first-order lag of thrust to command; small brushless motors (assumption)
  yaw_torque_ratio: 0.006   # m, reaction torque per newton of thrust (Crazyflie 2.0 identification order of magnitude)

proximity:
  ray_rate_hz: 100          # ray casts per second; at <= 0.25 m/s the rotor moves < 2.5 mm between casts
  d_max: 0.5                # m; misses and hits beyond count as this far; also caps the info distances
  disk_rays: 4              # rays on a ring across each rotor disk, plus one at the hub
  ring_fraction: 0.7        # ring radius as a fraction of R (the blade's thrust centroid)
  min_distance_ratio: 0.5   # d/R below which every model is evaluated at this value (keeps ratios bounded)
  ground:
    model: exponential      # exponential (eq. 2) | cheeseman_bennett (eq. 1) | none
    exponential: {a: 0.379, b: 0.4}     # calibrated: 10 % less hover command at d/R = 1.2 (paper Fig. 2(d))
    cheeseman_bennett: {}
  ceiling:
    # Default: the exponential form, calibrated to half the ground effect at d/R = 1.2 (5 % less
    # command). Eq. (3) calibrated to the same 5 % grows as (R/d)^2 and pulls the vehicle up with a
    # thrust gradient of ~42 1/s^2 at d/R = 1.2, more than a 20 Hz position loop can hold, yet the
    # paper's robot hovered there: the real curve must be flatter near the plate.
    model: exponential      # exponential (eq. 2 form) | momentum_ceiling (eq. 3) | cheeseman_bennett (eq. 1) | none
    exponential: {a: 0.155, b: 0.3}
    momentum_ceiling: {f_t: 5.5}        # also 5 % less command at d/R = 1.2
    cheeseman_bennett: {}
  wall:
    model: exponential_wall # exponential_wall | none
    # per rotor: horizontal force toward the wall = force_ratio * exp(-decay * d_w/R) * T_rotor;
    # torque tilting the thrust toward the wall = torque_ratio * exp(-decay * d_w/R) * T_rotor * R.
    exponential_wall: {force_ratio: 0.03, torque_ratio: 0.287, decay: 0.5}

wake:
  # Time-correlated fluctuation of each rotor's thrust and wall force (ipe_gym/physics/wake.py):
  # relative std base_intensity + sum over surfaces of gain * I_s, bandwidth (1 + sum of
  # bandwidth_gain * I_s) / correlation_time, where I_s is how strongly the rotor feels surface s
  # (|T/T_inf - 1| for ground and ceiling, the torque coefficient for the wall). These values are
  # the `ideal` preset; the `physical` preset of a vehicle (<name>.realism.yaml) calibrates them.
  enabled: true
  base_intensity: 0.01      # relative thrust std far from any surface (assumption)
  correlation_time: 0.05    # s, far from any surface (assumption: a few rotor-wake transit times)
  order: 1                  # 1: Ornstein-Uhlenbeck (-20 dB/decade); 2: two stages (-40 dB/decade, Dryden-like)
  ground: {gain: 0.15, bandwidth_gain: 0.0}   # extra relative std and bandwidth per unit of intensity
  ceiling: {gain: 0.15, bandwidth_gain: 0.0}
  wall: {gain: 0.15, bandwidth_gain: 0.0}

nuisance:
  # The other effects of a real small quadrotor (ipe_gym/physics/<name>.py), each off here (the
  # `ideal` preset) and switched on by a vehicle's `physical` preset. Values are the paper's robot's
  # (134 g, 3-inch propellers, 2S 1100 mAh, 14 min hover, section VI) where it states them.
  battery:
    enabled: false
    cells: 2                  # paper: 2S pack
    capacity: 1.1             # Ah, paper: 1100 mAh
    hover_endurance: 840.0    # s, paper: hovers for 14 min; hover current = capacity / endurance = 4.7 A
    internal_resistance: 0.06 # ohm, pack and leads (assumption: about 25 mOhm per cell of a 1100 mAh LiPo)
    reference_voltage: 7.6    # V under hover load at which motor.max_thrust holds (assumption: mid-discharge)
    initial_charge: [0.4, 1.0]  # state of charge at a reset, drawn uniformly (assumption: a pack is flown from full to 40 %)
    compensation: false       # Crazyflie-style (V_ref / V_measured) duty scaling; off: the 2S motor pack is not
                              # the flight controller's 1S supply the firmware measures (assumption)
    measurement_time_constant: 0.1   # s, low-pass of the firmware's voltage reading (assumption)
    open_circuit_voltage: [3.27, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.98, 4.06, 4.20]
                              # V per cell at state of charge 0, 0.1, ..., 1 (typical LiPo curve at low rate)
  motor_variation:
    enabled: false
    thrust_spread: 0.06       # relative std of each rotor's thrust coefficient per episode: calibrated, the one
                              # free parameter fitted to the paper (ground I1 81.04 %; candidates 0.05-0.07,
                              # docs/reproduction/physical/report.md); unit-to-unit spread of small motors and
                              # moulded propellers
    time_constant_spread: 0.1 # relative std of each motor's time constant (assumption)
  payload:
    enabled: false
    mass_std: 0.003           # kg per episode (assumption: packs and markers differ by a few grams)
    offset_std: 0.004         # m, each horizontal coordinate of the centre of mass (assumption: a re-strapped pack)
    offset_z: 0.0             # m
  air:
    enabled: false
    draft_std: 0.1            # m/s per horizontal axis (assumption: indoor ventilation drafts of 0.05-0.2 m/s)
    draft_vertical_std: 0.05  # m/s (assumption)
    draft_time: 10.0          # s, correlation time of a draft
    gust_std: 0.05            # m/s per axis
    gust_time: 0.5            # s
    drag: 0.035               # N per m/s horizontally (assumption: the Crazyflie's identified rotor drag
                              # order of magnitude, scaled by mass)
    vertical_drag: 0.12       # N per m/s of updraft: a rotor at fixed speed gains about half of T V / v_h
                              # (blade-element momentum theory, order of magnitude), with T = 1.31 N and
                              # hover induced velocity v_h = sqrt(T / (2 rho A)) = 5.4 m/s for cf134
  imu_vibration:
    enabled: false
    max_rotor_speed: 500.0    # rev/s at full thrust (assumption: 30 000 rpm, a 3-inch propeller on 2S)
    blades: 2                 # blade-pass line at 2/rev
    acc_imbalance: 0.3        # m/s^2 at hover, 1/rev in the rotor plane, as sampled (assumption: what is left
                              # of a small airframe's vibration after the sensor's internal filter; larger
                              # values alias into the position observer and break the 2 cm hover bound)
    acc_blade_pass: 0.15      # m/s^2 at hover, blades/rev along the thrust axis (assumption, as above)
    gyro_imbalance: 0.02      # rad/s at hover, 1/rev about body x and y (assumption, as above)
    amplitude_spread: 0.3     # relative std of each rotor's amplitude per episode (propeller balance)

realism: ideal              # ideal: the wake above and nothing else; physical: the vehicle's preset
                            # (<name>.realism.yaml; cf134 ships one and makes it its default)

noise_scale: 1.0            # multiplies every sensor and nuisance-effect spread; 0 = noiseless

sensors:
  imu:                      # Crazyflie 2.0 BMI088-class IMU sampled at 500 Hz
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
    # The in-ceiling effect pulls the vehicle up with a gradient of up to ~8 1/s^2 (d/R = 1.2) and
    # the in-wall force pulls it sideways; both loops must overpower them (the rotor tip is only
    # 7.6 mm from a wall at d_w/R = 1.2). Source of the horizontal gains: the Crazyflie 2 firmware's
    # PID position controller (platform_defaults_cf2.h), position kp 2 1/s into a velocity loop of
    # 25 deg of tilt per m/s, i.e. 4.3 m/s^2 per m/s: kp 8.6 1/s^2 and kd 4.3 1/s as an acceleration
    # law. Ours are about 16 % stiffer, with a larger integral (the firmware's velocity ki of 1 deg
    # per m is 0.34 1/s^3 here) that trims each episode's drafts and payload offset in a few seconds.
    kp: [10.0, 10.0, 20.0]  # 1/s^2
    kd: [5.0, 5.0, 7.0]     # 1/s
    ki: [5.0, 5.0, 15.0]    # 1/s^3: z rejects IPE thrust changes within ~1.5 s
    integral_limit: 3.0     # m/s^2, bound on the integral term's acceleration
    max_tilt: 0.35          # rad
  attitude:                 # 500 Hz, angle error -> body-rate setpoint
    kp: [8.0, 8.0, 4.0]     # 1/s
    max_rate: [3.0, 3.0, 2.0]   # rad/s
  rate:                     # 500 Hz, rate error -> torque = J * (kp e + ki int e)
    kp: [40.0, 40.0, 15.0]  # 1/s
    ki: [200.0, 200.0, 20.0]  # 1/s^2: integrator zero at 5 rad/s, so wall torques are trimmed within ~0.3 s
    integral_limit: 2.0     # rad/s

observations:
  # the sensing channels every env observes, in this order (ipe_gym/envs/channels.py); a goal task
  # adds goal_delta, velocity and attitude, oracle=True adds true_distance and wall_direction
  channels: [motor, motor_pairs, acc, gyro, att_err]

env:
  max_speed: 0.25           # m/s, velocity action of magnitude 1
  terminate_on_collision: true
