"""OS scheduling helpers: CPU lists, clear refusals, and SCHED_FIFO where this process may use it
(checked in a child process, so the test run itself is not made real-time)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from crl2rt.errors import Crl2rtError
from crl2rt.ops import scheduling


def test_cpu_lists_parse_and_bad_ones_name_the_text():
    assert scheduling.cpu_list("1") == {1}
    assert scheduling.cpu_list("0,2-3") == {0, 2, 3}
    for bad in ("", "a", "1-x", "-1", "3-1"):
        with pytest.raises(argparse.ArgumentTypeError, match="CPU list"):
            scheduling.cpu_list(bad)


def test_priority_out_of_range_is_refused_before_touching_the_os():
    for bad in (0, 100, -5):
        with pytest.raises(Crl2rtError, match="1-99"):
            scheduling.realtime(bad)


def test_pinning_to_a_cpu_this_machine_lacks_names_the_ones_it_has():
    with pytest.raises(Crl2rtError, match="may use CPUs"):
        scheduling.pin({4096})


def test_rt_layout_puts_the_control_loop_together_and_the_edge_above_the_plant():
    layout = scheduling.rt_layout()
    cpus = sorted(os.sched_getaffinity(0))
    assert layout["plant"][:2] == layout["edge"][:2] == ("--cpus", str(cpus[-1]))
    plant_prio, edge_prio = int(layout["plant"][-1]), int(layout["edge"][-1])
    assert edge_prio > plant_prio
    assert scheduling.cpu_list(layout["cloud"][1]) <= set(cpus)


CHILD = """
import os
from crl2rt.ops import scheduling
print(scheduling.realtime(7))
print(os.sched_getscheduler(0) == os.SCHED_FIFO, os.sched_getparam(0).sched_priority)
"""


@pytest.mark.skipif(not scheduling.can_realtime(), reason="SCHED_FIFO needs root or CAP_SYS_NICE")
def test_realtime_gives_sched_fifo_at_the_priority():
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, check=True)
    said, state = out.stdout.strip().splitlines()
    assert said.startswith("SCHED_FIFO priority 7")
    assert state == "True 7"


@pytest.mark.skipif(not Path("/proc/self/timerslack_ns").exists(), reason="Linux only")
def test_fine_timers_sets_the_timer_slack_to_one_nanosecond():
    child = ("from pathlib import Path; from crl2rt.ops import scheduling; "
             "print(scheduling.fine_timers(), Path('/proc/self/timerslack_ns').read_text().strip())")
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "1"]
