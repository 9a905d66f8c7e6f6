# Realism presets of cf134: config overrides applied over base.yaml when `realism` names them
# (`ideal` is base.yaml itself). Keys and units as in base.yaml.
physical:
  # Every nuisance effect on, with base.yaml's values, and a second-order wake that quickens near
  # surfaces. One parameter is fitted to the paper: nuisance.motor_variation.thrust_spread (base.yaml)
  # to the ground's I1 median accuracy; ceiling, wall and everything else are validation
  # (docs/reproduction/physical/report.md).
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
