# Load 1, 60 Hz configuration (paper, Table 5)
condition:
  name: load1-60hz
  frequency_hz: 60.0
  yaw_mechanism: false
learner:
  # CRL2RT(APID) at 40 and 60 Hz: the actor at twice learner.actor_lr (docs/learning.md,
  # "A faster actor for APID at 40 and 60 Hz")                                   [calibrated]
  actor_lr_scale: [1.0, 2.0, 1.0]
