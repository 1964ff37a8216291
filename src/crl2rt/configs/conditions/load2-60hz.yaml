# Load 2, 60 Hz configuration (paper, Table 5); adds the yaw mechanism
condition:
  name: load2-60hz
  frequency_hz: 60.0
  yaw_mechanism: true
