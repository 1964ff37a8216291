"""Lives: a damage makes a reset owed until a reading of a new life (life time 0.0) arrives."""

from __future__ import annotations

from crl2rt.edge.lives import AWAIT, RUN, START, Lives

DT = 5e-4


def test_a_damage_is_owed_a_reset_until_the_plant_shows_a_new_life():
    lives = Lives(DT)
    assert [lives.reading(k, k * DT) for k in range(3)] == [START, RUN, RUN]
    lives.damaged()  # reading 2 showed damage
    # the plant missed the request twice (its readings are still of the old life)
    assert [lives.reading(k, k * DT) for k in (3, 4)] == [AWAIT, AWAIT]
    assert lives.reading(5, 0.0) == START  # it reset: the new life starts here
    assert lives.reading(6, DT) == RUN
    assert (lives.lives, lives.awaited) == (2, 2)


def test_a_re_sent_first_reading_is_not_another_life_and_a_late_joiner_starts_at_once():
    lives = Lives(DT)
    assert lives.reading(0, 0.0) == START
    assert lives.reading(0, 0.0) == RUN  # the same reading again (lockstep re-send)
    joiner = Lives(DT)
    assert joiner.reading(1234, 0.617) == START  # an edge restarted beside a running plant
    assert joiner.reading(1235, 0.6175) == RUN
    # a reset the edge did not ask for (the plant restarted) still starts a new life
    assert joiner.reading(1236, 0.0) == START and joiner.lives == 2


def test_a_new_life_is_seen_even_when_its_first_readings_were_lost():
    lives = Lives(DT)
    assert lives.reading(0, 0.0) == START
    lives.damaged()  # at step 9, say; the plant reset on step 10, and readings 11 and 12 were lost
    assert lives.reading(13, 2 * DT) == START  # this life began at step 11
    assert lives.reading(14, 3 * DT) == RUN
    assert lives.reading(9, 9 * DT) == RUN  # a reading of the old life arriving late: stale
    for corrupt in (float("nan"), float("inf"), 1e308, -DT):  # 1e308 / dt overflows
        assert lives.reading(15, corrupt) == RUN
    assert lives.lives == 2
