# Load 1, 60 Hz configuration (paper, Table 5)
condition:
  name: load1-60hz
  frequency_hz: 60.0
  yaw_mechanism: false
