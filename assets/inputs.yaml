# Named DNN input configurations. Each is a list of terms over the dataset's signal groups
# (motor, motor_pairs, acc, gyro, att_err; see ipe_gym.features.channels) and the paper's alpha,
# eq. (5): the motor commands for ground and ceiling, the motor pairs for the wall.
# A term is a group or a function of a term:
#   information(x)  Shannon information of each channel of x against the baseline, eq. (6)-(7)
#   entropy(x)      pseudo-entropy of each channel over the window, eq. (10)
#   mean(x)         the mean over x's channels (one column)
# Add your own in a YAML file of the same form and pass it as registry=...; its names override these.
alpha:
  ground: motor
  ceiling: motor
  wall: motor_pairs
configurations:
  # paper section VI-A. We read the bold I and H~ of I4-I6 as the information and pseudo-entropy of
  # alpha (section III-B defines them for the DNN inputs alpha); the paper does not say more.
  I1: [alpha]
  I2: [alpha, acc, gyro]
  I3: [alpha, acc, gyro, att_err]
  I4: [alpha, acc, gyro, information(alpha)]
  I5: [alpha, acc, gyro, entropy(alpha)]
  I6: [alpha, acc, gyro, information(alpha), att_err]
  # paper section IV, the simulation study: inputs averaged over the motors
  sim_a: [mean(motor)]
  sim_a_I: [mean(motor), mean(information(motor))]
  sim_a_H: [mean(motor), mean(entropy(motor))]
  sim_a_I_H: [mean(motor), mean(information(motor)), mean(entropy(motor))]
