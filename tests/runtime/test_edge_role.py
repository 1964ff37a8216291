"""The edge role's cloud watchdog on a manual clock: cloud silence and stale weights each put
the edge in classical-only mode, reported and counted; fresh weights bring the actor back."""

from __future__ import annotations

import numpy as np

from crl2rt.config import load_config
from crl2rt.control.actor import encode_blob, xavier_weights
from crl2rt.runtime.edge_role import EdgeRole
from crl2rt.runtime.peers import Peers

from .memlink import MemoryNetwork

PLANT, EDGE, CLOUD = ("10.0.0.1", 9100), ("10.0.0.2", 9101), ("10.0.0.3", 9102)


def _edge(max_age: float) -> EdgeRole:
    cfg = load_config(condition="load1-60hz")
    peers = Peers("edge", cfg.hash(), EDGE, {"plant": PLANT, "cloud": CLOUD},
                  endpoint=MemoryNetwork().endpoint(EDGE))
    return EdgeRole(cfg, peers, cloud_timeout_s=0.04, weights_max_age_s=max_age)


def _install(role: EdgeRole, version: int, step: int) -> int:
    role.node.offer_weights(encode_blob(*xavier_weights(role.node.shape, version)), version)
    phi = np.zeros(4)
    for k in range(step, step + 2):  # the next classical slot installs it
        role.node.step(k, phi, 0.0)
    return step + 2


def test_stale_weights_mean_classical_only_until_fresh_ones_arrive():
    role = _edge(max_age=1.0)
    cloud = role.peers.links["cloud"]
    cloud.ready = True
    role.node.reset(np.zeros(4))
    k = _install(role, 1, 0)
    for now in np.arange(0.0, 1.0, 0.01):  # the cloud heartbeats but publishes nothing new
        cloud.last_heard = now
        role._watch_cloud(now)
    assert role.node.mode == "interleaved" and role.stale_weights_events == 0
    cloud.last_heard = 1.2
    role._watch_cloud(1.2)
    assert role.node.mode == "classical-only" and role.weights_stale and not role.cloud_silent
    assert role.stale_weights_events == 1 and role.cloud_events[-1]["weights_age_s"] > 1.0
    _install(role, 2, k)
    cloud.last_heard = 1.3
    role._watch_cloud(1.3)
    assert role.node.mode == "interleaved" and not role.weights_stale
    assert role.status()["stale_weights_events"] == 1


def test_a_silent_cloud_means_classical_only_and_age_zero_turns_the_age_check_off():
    role = _edge(max_age=0.0)
    cloud = role.peers.links["cloud"]
    cloud.ready, cloud.last_heard = True, 0.0
    role.node.reset(np.zeros(4))
    _install(role, 1, 0)
    role._watch_cloud(100.0)  # an hour-old install is fine with the check off, silence is not
    assert role.cloud_silent and not role.weights_stale and role.node.mode == "classical-only"
    cloud.last_heard = 100.01
    role._watch_cloud(100.02)
    assert role.node.mode == "interleaved" and role.cloud_silent_events == 1


def test_a_repeated_sensor_reading_gets_the_same_action_and_no_second_row():
    import time

    from crl2rt.protocol import messages

    role = _edge(max_age=0.0)
    plant = role.peers.links["plant"]
    for k in (0, 1, 1, 2, 1):  # the plant re-sends SENSOR 1 (its ACTION was lost), then a late copy
        payload = messages.encode_sensor(k, k * 5e-4, (0.0, 0.0, 0.0, 0.0))
        role._on_sensor(plant, memoryview(payload), 0.0, time.perf_counter_ns)
    assert role.rows["made"] == 3 and role.batch.count == 3
    assert list(role.batch.rows["step"][:3]) == [0, 1, 2]


def test_a_held_action_reported_by_the_plant_amends_the_row_and_the_state():
    import time

    from crl2rt.protocol import messages

    role = _edge(max_age=0.0)
    plant = role.peers.links["plant"]
    sent = []
    role.peers.send = lambda to, kind, payload, now: sent.append(messages.decode_action(payload))
    phi = (0.0, 0.0, 0.0, 0.0)
    role._on_sensor(plant, memoryview(messages.encode_sensor(0, 0.0, phi)), 0.0, time.perf_counter_ns)
    role._on_sensor(plant, memoryview(messages.encode_sensor(1, 5e-4, phi, sent[0][5])), 0.0,
                    time.perf_counter_ns)
    chosen = role.batch.rows["action"][1].copy()  # step 1's row: in the residual's terms
    # ACTION 1 missed its deadline: over step 1 the plant held ACTION 0's action
    role._on_sensor(plant, memoryview(messages.encode_sensor(2, 1e-3, phi, sent[0][5])), 0.0,
                    time.perf_counter_ns)
    assert sent[1][5] != sent[0][5]
    assert role.batch.amended == 1 and role.node.counters.unapplied == 1
    amended = role.batch.rows["action"][1]
    assert not np.allclose(amended, chosen)
    np.testing.assert_allclose(amended, role.node.amended_action, atol=1e-7)
    # the residual's terms: applied - base moved by exactly what the plant's action differs by
    np.testing.assert_allclose(amended - chosen, np.subtract(sent[0][5], sent[1][5]), atol=1e-6)
    newest_pair_action = role.node.state[7 * 8 + 4 : 8 * 8]  # Eq. 76: the last pair's a^n
    np.testing.assert_allclose(newest_pair_action, sent[0][5], atol=1e-12)
    assert role.report()["rows"]["amended"] == 1


def test_a_damage_event_is_reported_with_its_step_and_what_ran_before_it():
    import time

    from crl2rt.protocol import messages

    role = _edge(max_age=0.0)
    plant = role.peers.links["plant"]
    for k in range(8):  # wing 1 at 3.5 rad (200°) at step 5: far past 90° off any reference
        phi = (3.5, 0.0, 0.0, 0.0) if k == 5 else (0.0, 0.0, 0.0, 0.0)
        role._on_sensor(plant, memoryview(messages.encode_sensor(k, k * 5e-4, phi)), 0.0,
                        time.perf_counter_ns)
    assert role.node.counters.damage == 1
    [event] = role.report()["damage_events"]
    assert event["step"] == 5 and event["version"] == 0 and not event["cloud_silent"]
    assert event["source"] == 0 and event["actor_steps_of_last_400"] == 0  # no actor installed


def test_until_the_plant_resets_the_edge_asks_again_and_counts_the_damage_once():
    import time

    from crl2rt.protocol import messages

    role = _edge(max_age=0.0)
    plant = role.peers.links["plant"]
    sent = []
    role.peers.send = lambda to, kind, payload, now: sent.append(messages.decode_action(payload))
    dt = 5e-4
    far = (3.5, 0.0, 0.0, 0.0)  # 200°: damage against any reference
    # readings 0-4 of the first life; 5-7 damaged (the plant did not get the request in time);
    # 8 is the new life's first reading (life time 0.0)
    readings = [(k, k * dt, (0.0,) * 4) for k in range(5)] + [(k, k * dt, far) for k in (5, 6, 7)]
    readings.append((8, 0.0, (0.0,) * 4))
    for k, life_time, phi in readings:
        role._on_sensor(plant, memoryview(messages.encode_sensor(k, life_time, phi)), 0.0,
                        time.perf_counter_ns)
    flags = [a[4] for a in sent]
    assert flags == [0] * 5 + [messages.ACTION_RESET] * 3 + [0]
    assert all(a[5] == (0.0,) * 4 for a in sent[6:8])  # the repeated requests carry no torque
    assert role.node.counters.damage == 1 and len(role.damage_events) == 1
    assert role.rows["made"] == 7  # readings 0-5 and 8: none for the two awaiting the reset
    assert role.report()["lives"] == {"started": 2, "reset_asked_again": 2}
