"""The table executor's contract: numpy only, defined behaviour off the map, real latency."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from runtime.executor import Observation, table_controller as TableController
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def table_path(compiled_table):
    return compiled_table("single_peg", 8)


def test_table_path_imports_neither_cvxpy_nor_networkx(table_path):
    code = textwrap.dedent(f"""
        import sys
        from runtime.tableset import TableSet
        from runtime.executor import Observation, table_controller as TableController
        ts = TableSet.load({str(table_path)!r})
        c = TableController(ts, speed=100.0)
        d = c.decide(Observation(frozenset({{"b-5"}}), (20.0, 20.0, 0.1745), 0.0))
        assert d.mode in ("interp", "nearest"), d
        c = TableController(ts, speed=100.0, lead=0.002)    # and the cap at the prediction
        for k in range(3):
            c.decide(Observation(frozenset({{"b-5"}}), (20.0 + k, 20.0, 0.1745), 0.001 * k))
        bad = [m for m in ("cvxpy", "clarabel", "networkx", "pymunk") if m in sys.modules]
        assert not bad, bad
    """)
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_command_has_the_commanded_speed(table_path):
    ts = TableSet.load(table_path)
    c = TableController(ts, speed=250.0)
    d = c.decide(Observation(frozenset({"b-5"}), ts.entries[frozenset({"b-5"})].table.lo + 1e-3, 0.0))
    qdot = np.array(d.qdot)
    # ||(x', y', l alpha')|| = speed (mm/s), to float32 storage precision
    assert np.hypot(np.hypot(qdot[0], qdot[1]), ts.lever * qdot[2]) == pytest.approx(250.0, rel=1e-5)


def test_unknown_state_backs_off_then_holds(table_path):
    ts = TableSet.load(table_path)
    c = TableController(ts, speed=100.0, backoff=0.02)
    q = ts.entries[frozenset({"b-5"})].table.lo + 1e-3
    first = np.array(c.decide(Observation(frozenset({"b-5"}), q, 0.0)).qdot)
    # every single contact of the single peg is in its policy, so any real marking has a
    # planned sub-state (next test); a label outside the task stands for "nothing known"
    unknown = frozenset({"zz-1"})
    d1 = c.decide(Observation(unknown, q, 0.001))
    assert d1.mode == "backoff"
    np.testing.assert_allclose(d1.qdot, -first)
    d2 = c.decide(Observation(unknown, q, 0.05))
    assert d2.mode == "hold" and not any(d2.qdot)
    assert c.events["unknown_state"] == 2


def test_extra_contacts_act_as_the_cheapest_planned_sub_state(table_path):
    from runtime.tableset import stand_in
    ts = TableSet.load(table_path)
    extra = frozenset({"c-9", "b-6", "d-6", "b-9"})      # not in the policy
    assert extra not in ts.entries
    sub = stand_in(extra, ts.cost_to_go)
    assert sub is not None and sub < extra and sub in ts.entries
    assert all(ts.cost_to_go[sub] <= ts.cost_to_go[m] for m in ts.entries if m and m < extra)
    c = TableController(ts, speed=100.0)
    q = ts.entries[sub].table.lo + 1e-3
    d = c.decide(Observation(extra, q, 0.0))
    assert d.mode == "subset" and c.events["subset_state"] == 1
    ref = TableController(ts, speed=100.0).decide(Observation(sub, q, 0.0))
    np.testing.assert_allclose(d.qdot, ref.qdot)
    assert stand_in(frozenset({"zz-1"}), ts.cost_to_go) is None


def test_fixed_latency_sets_the_control_period(table_path):
    # a 5 ms decision on a 1 ms tick: one decision every 5 ms of simulated time
    r = run_insertion(table_path, RunConfig(speed=100.0, latency=LatencyConfig(fixed=0.005), t_max=0.05, seed=0))
    assert len(r.latency_s) in (10, 11)
    assert all(v == 0.005 for v in r.latency_s)
    fast = run_insertion(table_path, RunConfig(speed=100.0, latency=LatencyConfig(fixed=0.0), t_max=0.05, seed=0))
    assert len(fast.latency_s) in (50, 51)


def test_start_outside_the_null_grid_uses_its_edge_then_loss_regains(dual_table_8):
    ts = TableSet.load(dual_table_8)
    null = ts.entries[frozenset()].table
    far = null.hi + np.array([5.0, 0.0, 0.0])          # 5 mm beyond the grid in x
    c = TableController(ts, speed=100.0)
    d = c.decide(Observation(frozenset(), far, 0.0))
    assert d.mode in ("interp", "nearest") and any(d.qdot)   # the approach: edge value
    assert c.events["outside_grid"] == 1
    c.decide(Observation(frozenset({"a-10"}), ts.entries[frozenset({"a-10"})].table.lo, 0.001))
    d = c.decide(Observation(frozenset(), far, 0.002))                    # contact lost: regain
    assert d.mode == "regain" and c.events["lost_contact"] == 1


def test_in_the_goal_contacts_the_executor_seats_into_the_tolerance_box_then_stops(table_path):
    """Single peg: flush against the wall ({1-e, b-6}) is the goal's contacts at any depth;
    the executor moves into the goal pose's tolerance box (its inner half), then stops."""
    ts = TableSet.load(table_path)
    goal, tol = np.array(ts.goal_pose), np.array(ts.goal_tolerance)
    c = TableController(ts, speed=100.0)
    shallow = goal - np.array([0.0, 0.9 * tol[1], 0.0])      # inside the box: stop
    d = c.decide(Observation(ts.goal, shallow, 0.0))
    assert d.mode == "goal" and not any(d.qdot)
    too_high = goal - np.array([0.0, 1.5 * tol[1], 0.0])     # 0.5 tol above the box
    d = c.decide(Observation(ts.goal | {"c-9"}, too_high, 0.001))          # extra contacts allowed
    assert d.mode == "seat" and c.events["seat"] == 1
    qdot = np.array(d.qdot)
    assert qdot[1] > 0 and abs(qdot[0]) < 1e-12 and abs(qdot[2]) < 1e-12   # straight down (y)
    # to the inner half of the box: 1.0 tol to go, at min(speed, distance / SEAT_TIME)
    from runtime.executor import SEAT_TIME
    assert qdot[1] == pytest.approx(min(100.0, tol[1] / SEAT_TIME), rel=1e-9)
    d = c.decide(Observation(frozenset(), too_high, 0.002))                # contact lost: keeps seating
    assert d.mode == "seat"
