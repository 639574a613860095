"""The goal-turn rule (runtime/stopping.py goal_turn_cap): a command bound for the goal
marking turns the part at most GOAL_TURN of the goal's angular tolerance per loop delay.

  law       for every speed, turn, lever, tolerance and delay the capped command's turn
            over one delay is within GOAL_TURN x the tolerance (to rounding), and the
            speed is never raised;
  scenario  the dual peg's end game behind an 8 ms robot interface (wrench monitor,
            0.5 N noise, a fixed 100 us decision, so the run is deterministic): without
            the rule the part rocks between a-11 and b-11 -- each landing's turn carries
            on for the delay, past flush -- and wedges above the damage force; with it,
            it seats.
"""
from __future__ import annotations

import dataclasses
import math

from hypothesis import given, settings, strategies as st

import runtime.executor as executor
from runtime.robot import RobotConfig
from runtime.run import LatencyConfig, MonitorConfig, RunConfig, run_insertion
from runtime.stopping import GOAL_TURN, goal_turn_cap

positive = st.floats(1e-3, 1e4, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(speed=positive, ua=st.floats(-1.0, 1.0).filter(lambda v: abs(v) > 1e-6),
       lever=st.floats(1.0, 500.0), tol=st.floats(1e-4, 0.5), lead=st.floats(1e-4, 0.05))
def test_the_turn_per_delay_is_bounded(speed, ua, lever, tol, lead):
    capped = goal_turn_cap(speed, ua, lever, tol, lead)
    assert capped <= speed
    turn = capped * abs(ua) / lever * lead               # rad during one delay
    assert turn <= GOAL_TURN * tol * (1.0 + 1e-12)
    if capped < speed:                                   # where it binds, exactly at it
        assert math.isclose(turn, GOAL_TURN * tol, rel_tol=1e-12)


def test_no_delay_or_no_turn_leaves_the_speed():
    assert goal_turn_cap(370.0, 0.0, 30.0, 0.0087, 0.009) == 370.0
    assert goal_turn_cap(370.0, 0.5, 30.0, 0.0087, 0.0) == 370.0


def _end_game(table):
    cfg = RunConfig(speed=370.0, seed=6, angle=math.radians(30.0),
                    monitor=MonitorConfig(kind="wrench", noise=0.5),
                    latency=LatencyConfig(fixed=1e-4),
                    robot=dataclasses.replace(RobotConfig(), latency=0.008))
    return run_insertion(table, cfg)


def test_the_end_game_behind_a_long_delay_seats(dual_table_32, monkeypatch):
    res = _end_game(dual_table_32)
    assert res.success, (res.cause, res.peak_force_n)
    assert res.events.get("goal_turn", 0) > 0
    assert res.peak_force_n < 100.0
    monkeypatch.setattr(executor, "goal_turn_cap", lambda speed, *_: speed)
    without = _end_game(dual_table_32)
    assert not without.success and without.cause == "damage", without.cause
    assert without.peak_force_n > 300.0     # wedged on c-17 and 6-g (923 N when measured)
