# Realism presets of cf134: config overrides applied over base.yaml when `realism` names them
# (`ideal` is base.yaml itself). Keys and units as in base.yaml.
physical:
  # Every nuisance effect on. The near-surface turbulence (wake gains) and the room air are the
  # free parameters: calibrated so that the raw-motor DNN (I1) reaches the paper's median accuracy
  # per obstacle (docs/reproduction/physical/report.md, "Calibration"); the rest is not tuned.
  wake:
    order: 2
    ground: {gain: 0.15, bandwidth_gain: 2.0}
    ceiling: {gain: 0.15, bandwidth_gain: 2.0}
    wall: {gain: 0.15, bandwidth_gain: 2.0}
  nuisance:
    battery: {enabled: true}
    motor_variation: {enabled: true}
    payload: {enabled: true}
    air: {enabled: true}
    imu_vibration: {enabled: true}
