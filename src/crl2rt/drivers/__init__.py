"""The ways of driving the role cores: a UDP process each (udp.py), all three in one process
(inprocess.py), and the classical-only fast path (classical.py)."""
