# Numbers reported in the IPE paper, for side-by-side reports (ipe-gym reproduce). Accuracies in %.
sim-study:
  # section IV, Fig. 4(d): [a] median 51.32 % with IQR 10.06 %; with information inputs the median
  # is 45.67 points higher on average and the IQR 15.6 % of [a]'s; best pseudo-entropy window 40.
  configs: [sim_a, sim_a_I, sim_a_H, sim_a_I_H]
  median: {sim_a: 51.32}
  iqr: {sim_a: 10.06}
  information_gain_points: 45.67
  information_iqr_fraction: 0.156
  best_window: 40
  # Table II, simulated values: row compared with column
  aso:
    - [null, 0.99, 0.99, 0.99]
    - [0.01, null, 1.00, 0.99]
    - [0.01, 0.01, null, 1.00]
    - [0.01, 0.02, 0.52, null]
ground:
  configs: [I1, I2, I3, I4, I5, I6]
  median: {I1: 81.04, I4: 93.35}
  best: I4
  power_model_trials: 94.5   # section VI-C: DNN 94.0 % vs power model 94.5 % on average
  power_model_dnn_trials: 94.0
  iqr_reduction_information: 6.96  # section VI-B: I4-I6 IQR below I1's, on average (points)
  generalization_drop: 1.41  # section VI-D: average decrease of the median accuracy
  aso:  # Table III, ground values
    - [null, 1.00, 1.00, 1.00, 1.00, 0.98]
    - [0.30, null, 0.48, 1.00, 1.00, 1.00]
    - [0.47, 1.00, null, 1.00, 1.00, 1.00]
    - [0.06, 0.16, 0.09, null, 0.00, 1.00]
    - [0.07, 0.17, 0.10, 1.00, null, 1.00]
    - [0.04, 0.11, 0.09, 0.66, 0.60, null]
ceiling:
  configs: [I1, I2, I3, I4, I5, I6]
  median: {I1: 74.35, I6: 89.22}
  best: I6
  power_model_trials: 82.4   # DNN 91.2 % vs power model 82.4 % on average
  power_model_dnn_trials: 91.2
  iqr_reduction_information: 9.84
  generalization_drop: 9.68
  aso:
    - [null, 0.98, 0.99, 0.98, 1.00, 0.98]
    - [0.05, null, 0.99, 0.99, 1.00, 0.99]
    - [0.04, 0.02, null, 0.86, 0.06, 0.99]
    - [0.03, 0.03, 0.30, null, 0.00, 1.00]
    - [0.01, 0.31, 1.00, 1.00, null, 0.98]
    - [0.02, 0.01, 0.01, 0.01, 0.07, null]
wall:
  configs: [I1, I2, I3, I4, I5, I6]
  median: {I1: 75.51, I5: 90.67}
  best: I5
  iqr_reduction_information: 0.0   # "approximately 0.00 %"
  generalization_drop: 11.2
  aso:
    - [null, 0.99, 0.99, 1.00, 0.99, 0.99]
    - [0.01, null, 0.99, 1.00, 1.00, 0.68]
    - [0.01, 0.01, null, 1.00, 1.00, 0.55]
    - [0.01, 0.01, 0.00, null, 1.00, 0.77]
    - [0.01, 0.01, 0.00, 0.01, null, 0.00]
    - [0.26, 1.00, 1.00, 1.00, 1.00, null]
