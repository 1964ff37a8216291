# Load 1, 20 Hz configuration (paper, Table 5)
condition:
  name: load1-20hz
  frequency_hz: 20.0
  yaw_mechanism: false
