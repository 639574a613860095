"""Physical scenarios on the dual peg (the paper's §5 task): insertions that must succeed
with the compiled tables, and ones that must fail when the controller is too slow.

Fixed latencies keep the runs reproducible; `deca compare` measures them instead."""
from __future__ import annotations

import numpy as np
import pytest

from runtime.run import RunConfig, run_insertion
from runtime.tableset import TableSet

TABLE_LATENCY = 2e-5        # s: one simulation step, about what a table decision takes
SLOW_LATENCY = 0.01         # s: an online solve on hardware 5-10x slower than this one


@pytest.fixture(scope="module")
def tables(dual_table_32):
    return TableSet.load(dual_table_32)


@pytest.mark.parametrize("speed", [370.0, 1500.0], ids=["37cm/s", "150cm/s"])
@pytest.mark.parametrize("angle", [20.0, 30.0, 45.0], ids=["20deg", "30deg", "45deg"])
def test_table_driven_insertion_succeeds(tables, speed, angle):
    r = run_insertion(tables, RunConfig(speed=speed, angle=np.radians(angle), seed=0,
                                        latency=TABLE_LATENCY, record=False))
    assert r.success, (r.cause, r.detail, [sorted(m) for _, m in r.trace])
    assert r.peak_force_n < 100.0                        # the task's damage limit, N
    assert r.true_trace[-1][1] >= {"a-11", "b-11"}        # seated on hole 1's bottom
    assert r.time_s < 1.0                                 # s of simulated time


@pytest.mark.parametrize("angle", [20.0, 30.0, 45.0], ids=["20deg", "30deg", "45deg"])
def test_a_controller_ten_ms_late_does_not_insert_at_150cm_s(tables, angle):
    r = run_insertion(tables, RunConfig(speed=1500.0, angle=np.radians(angle), seed=0,
                                        latency=SLOW_LATENCY, record=False))
    assert not r.success and r.cause in ("dead_end", "damage", "jam", "left_workspace")


def test_the_approach_speed_cap_slows_only_near_contact(tables):
    """Far from the fixture (the null table's centre) the cap is above 37 cm/s; a run at
    150 cm/s is slowed by it near contact (the cap's law itself: tests/test_approach.py)."""
    null = tables.entries[frozenset()].table
    far = null.lookup(np.array(null.lo) + 0.5 * (np.array(null.hi) - np.array(null.lo)))
    assert far.vmax > 370.0                               # mm/s: not slowed at 37 cm/s
    r = run_insertion(tables, RunConfig(speed=1500.0, angle=np.radians(30.0), seed=0,
                                        latency=TABLE_LATENCY, record=False))
    assert r.events.get("slowed", 0) > 0
