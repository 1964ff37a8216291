# Load 2, 40 Hz configuration (paper, Table 5); adds the yaw mechanism
condition:
  name: load2-40hz
  frequency_hz: 40.0
  yaw_mechanism: true
