"""The edge node: time-interleaved classical + NumPy actor control, telemetry."""
