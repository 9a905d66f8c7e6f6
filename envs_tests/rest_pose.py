"""How far a reset's rest pose may sit from the requested one (``ipe_gym.sim_trim``).

With the IMU's per-episode biases the vehicle rests where its position estimate reads the requested
position, so its true position is off by the translation observer's steady error: about 0.033 mm
per standard deviation of the accelerometer's bias on cf134 (0.05 m/s^2). And it rests short of
the requested yaw by the gyro's z bias over the yaw loop's kp: 2.2 mrad per standard deviation.
The bounds below are about six and 4.5 standard deviations.
"""

REST_POSITION_ATOL = 2e-4  # m
REST_YAW_ATOL = 1e-2  # rad
