# Load 1, 40 Hz configuration (paper, Table 5)
condition:
  name: load1-40hz
  frequency_hz: 40.0
  yaw_mechanism: false
