"""Physical scenarios on the dual peg (the paper's §5 task): insertions that must succeed
with the compiled tables, and ones that must fail when the loop is too slow.

Fixed latencies keep the runs reproducible; `deca compare` measures them instead."""
from __future__ import annotations

import numpy as np
import pytest

from runtime.robot import RobotConfig
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

TABLE_LATENCY = 2e-5        # s: one simulation step, about what a table decision takes
SLOW_LATENCY = 0.03         # s: a 30 Hz controller


@pytest.fixture(scope="module")
def tables(dual_table_32):
    return TableSet.load(dual_table_32)


@pytest.mark.parametrize("speed", [370.0, 1500.0], ids=["37cm/s", "150cm/s"])
@pytest.mark.parametrize("angle", [20.0, 30.0, 45.0], ids=["20deg", "30deg", "45deg"])
def test_table_driven_insertion_succeeds(tables, speed, angle):
    r = run_insertion(tables, RunConfig(speed=speed, angle=np.radians(angle), seed=0,
                                        latency=LatencyConfig(fixed=TABLE_LATENCY), record=False))
    assert r.success, (r.cause, r.detail, [sorted(m) for _, m in r.trace])
    assert r.peak_force_n < 100.0                        # the task's damage limit, N
    assert r.true_trace[-1][1] >= {"a-11", "b-11"}        # seated on hole 1's bottom
    # s of simulated time: 0.4-0.9 s, except 20 deg at 37 cm/s (1.38 s: 8 unwanted
    # transitions, 4 recovered, each unplanned loss longer than 20 ms regained by a guarded
    # move at the approach-speed cap, runtime/executor.py regain_move)
    assert r.time_s < 1.5


def test_the_tables_tolerate_a_real_interface_delay_at_150cm_s(tables):
    """3.3 ms of compute (one sample at the paper's 300 Hz) plus a 4 ms robot interface
    (a 250 Hz streaming interface), on tables compiled for the task's 3 ms reaction: the
    delay-aware speed cap keeps the impacts in check on most: seeds 0-9 at 20, 30 and 45
    deg, 24 of 30 (28 before the first approach's brake, efcad88: its path then meets b's
    landing on wall 12 at 103-117 N, five of the six from 20 deg; docs/results.md, the
    delay ladder). Each success is below the damage limit. A robot this slow is warned of
    and gets tables compiled for its delay (29-30 of 30 up to 20 ms)."""
    wins = 0
    for seed in range(10):
        for angle in (20.0, 30.0, 45.0):
            r = run_insertion(tables, RunConfig(speed=1500.0, angle=np.radians(angle),
                                                seed=seed, latency=LatencyConfig(fixed=0.0033),
                                                robot=RobotConfig(latency=0.004), record=False))
            if r.success:
                wins += 1
                assert r.peak_force_n < 100.0
            else:
                assert r.cause == "damage", (seed, angle, r.cause)
    assert wins >= 24, wins


def _slow(tables, angle):
    return run_insertion(tables, RunConfig(speed=1500.0, angle=np.radians(angle), seed=0,
                                           latency=LatencyConfig(fixed=SLOW_LATENCY),
                                           robot=RobotConfig(latency=0.004), record=False))


@pytest.fixture
def no_region(monkeypatch):
    """The region rule off (runtime/executor.py in_region): with 34 ms of delay it brakes
    within 0.1 s of travel of every face of the region, and at 45 deg the 30 Hz loop then
    inserts (51.8 N); these tests are the loop rate's own limit at the fixture."""
    from runtime.executor import NetController
    monkeypatch.setattr(NetController, "_in_region", lambda self, qdot: qdot)


@pytest.mark.parametrize("angle", [30.0, 45.0], ids=["30deg", "45deg"])
def test_a_30_hz_controller_does_not_insert_at_150cm_s(tables, angle, no_region):
    """30 ms per decision and a 4 ms interface: 34 ms in which the part closes on the
    fixture at up to the commanded speed before a command can change -- it hits too hard."""
    r = _slow(tables, angle)
    assert not r.success and r.cause == "damage"


def test_a_30_hz_controller_lands_near_the_limit_where_it_inserts(tables, no_region):
    """At 20 deg the 30 Hz loop inserts since the preload rule (runtime/loading.py), but at
    92.2 N of the 100 N limit; the table-rate loop at 20 deg peaks at 48.4 N."""
    r = _slow(tables, 20.0)
    assert r.peak_force_n > 0.85 * tables.task.damage_force or not r.success


def test_the_approach_speed_cap_slows_only_near_contact(tables):
    """Far from the fixture (the null table's centre) the cap is above 37 cm/s; a run at
    150 cm/s is slowed by it near contact (the cap's law itself: tests/test_approach.py)."""
    null = tables.entries[frozenset()].table
    far = null.lookup(np.array(null.lo) + 0.5 * (np.array(null.hi) - np.array(null.lo)))
    assert far.vmax > 370.0                               # mm/s: not slowed at 37 cm/s
    r = run_insertion(tables, RunConfig(speed=1500.0, angle=np.radians(30.0), seed=0,
                                        latency=LatencyConfig(fixed=TABLE_LATENCY), record=False))
    assert r.events.get("slowed", 0) > 0
