# Load 2, 20 Hz configuration (paper, Table 5); adds the yaw mechanism
condition:
  name: load2-20hz
  frequency_hz: 20.0
  yaw_mechanism: true
