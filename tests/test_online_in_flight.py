"""The online controllers' cap bounds the commands still in flight (runtime/online.py).

With the force bound a landing's force depends on the robot's motion when the pair lands,
and for the interface delay and the servo's ramp that motion is the last few commands, not
the one being decided. The single peg at 150 cm/s, seed 13, online-exact with a fixed 3 us
decision: bounding only the current command it lands at 169 N (limit 50 N); bounding the
in-flight commands too, it inserts (28 N). Over seeds 0-23 at the default brake time
(20 ms, following the loop) 3 fail with the current command alone (9 leaves the region,
13 and 22 are damaged) and none with the rule. Seed 0 showed it at the 40 ms of before,
pivoting on corner 2 onto the right wall at 76 N."""
from __future__ import annotations

import numpy as np
import pytest

from runtime.online import OnlineSource
from runtime.robot import RobotConfig
from runtime.run import (LatencyConfig, RunConfig, build_controller, in_flight_commands,
                         run_insertion, setup_of)
from runtime.tableset import TableSet


@pytest.fixture(scope="module")
def single(compiled_table):
    return TableSet.load(compiled_table("single_peg", 24))


def _cfg(**kw):
    # the pose known (no localiser): the in-flight rule alone
    return RunConfig(controller="online-exact", speed=1500.0, seed=13, record=False,
                     latency=LatencyConfig(fixed=3e-6), calibration_box=(0.0, 0.0, 0.0), **kw)


def test_the_window_is_the_interface_delay_plus_the_ramp():
    """2 ms interface + 1500 mm/s / 2e5 mm/s^2 = 9.5 ms: 10 decisions of 1 ms; at 10 cm/s
    2.5 ms: 3."""
    robot = RobotConfig(latency=2e-3, accel=2e5)
    assert in_flight_commands(RunConfig(speed=1500.0, robot=robot)) == 10
    assert in_flight_commands(RunConfig(speed=100.0, robot=robot)) == 3


def test_the_cap_is_the_minimum_over_the_commands_in_flight(single):
    """_cap with a history equals the minimum of the history-free cap over the current and
    every in-flight command (up to the near-duplicates it skips, absent here), and is never
    above the history-free cap."""
    setup = setup_of(single)
    ctl = build_controller("online-exact", setup, _cfg(), lead=0.002)
    src: OnlineSource = ctl.source
    assert src._in_flight is not None and src._in_flight.maxlen == 10
    task = single.task
    rng = np.random.default_rng(3)
    lo = np.array([r[0] for r in task.region])
    hi = np.array([r[1] for r in task.region])
    marking = frozenset({"2-h"})
    for _ in range(30):
        q = rng.uniform(lo, hi)
        cmds = [tuple(rng.normal(size=3) * [1.0, 1.0, 1.0 / task.lever]) for _ in range(4)]
        src._in_flight.clear()
        free = [src._cap(marking, q, u) for u in cmds]
        src._in_flight.extend(cmds[1:])
        got = src._cap(marking, q, cmds[0])
        assert got == pytest.approx(min(free), rel=1e-12)
        assert got <= free[0]


def test_bounding_the_in_flight_commands_saves_a_landing(single, no_regain_brake, monkeypatch):
    """The same seed inserts with the commands in flight bounded, and is damaged with only
    the current command bounded (without the regain brake, which also saves it: measured
    before the brake, the in-flight rule alone)."""
    import runtime.run as run
    r = run_insertion(single, _cfg())
    assert r.success, (r.cause, r.detail)
    assert r.peak_force_n < single.task.damage_force
    monkeypatch.setattr(run, "in_flight_commands", lambda cfg: 0)
    r = run_insertion(single, _cfg())
    assert not r.success and r.cause == "damage", r.cause
    assert r.peak_force_n > single.task.damage_force
    # seed 0 at the 40 ms brake time of before showed it (b-6 landed at 114 N, 128 N peak,
    # after a turn from {2-h} at up to 1800 deg/s); at the default 20 ms it inserts either way


def test_without_the_force_bound_nothing_is_kept(dual_table_8):
    ctl = build_controller("online-exact", setup_of(TableSet.load(dual_table_8)), _cfg(),
                           lead=0.002)
    assert ctl.source._in_flight is None
