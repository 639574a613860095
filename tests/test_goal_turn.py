"""The goal-turn rule (runtime/stopping.py goal_turn_cap): a command bound for the goal
marking turns the part at most GOAL_TURN of the goal's angular tolerance per loop delay.

  law       for every speed, turn, lever, tolerance and delay the capped command's turn
            over one delay is within GOAL_TURN x the tolerance (to rounding), and the
            speed is never raised;
  braking   with the angle left to the goal pose (gap), the turn per delay may grow by
            gap x delay / brake_time, exactly where it binds, and the gap never lowers
            the speed;
  rocking   the dual peg at 150 cm/s behind the default 2 ms interface (40 ms brake time): with GOAL_TURN
            0.5 and no gap term (the rule before) the part rocks between a-11 and b-11,
            six to sixteen changes of a-11 with b-11 involved (seeds 18, 23 since the loss
            made by the next command, runtime/ahead.py: 14 and 10 changes, 0.59 and
            0.54 s; 15 and 28 before it), with the rule at most two, 0.42 and 0.41 s;
  (both scenarios without the regain brake, which also damps the rocking: measured before
  it, each shows the goal turn alone)
  scenario  the dual peg's end game behind an 8 ms robot interface (40 ms brake time) (wrench monitor,
            0.5 N noise, a fixed 100 us decision, so the run is deterministic): without
            the rule the part rocks between a-11 and b-11 -- each landing's turn carries
            on for the delay, past flush -- and wedges above the damage force; with it,
            it seats. Since the loss made by the next command (runtime/ahead.py) the end
            game turns from {2-e, a-11} already and seats without the goal turn too (seeds
            0-29; seed 10 is damaged with and without it): the counterfactual is the goal
            turn alone, with that rule off, as it was measured.
"""
from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings, strategies as st

import runtime.executor as executor
from runtime.ahead import LossAhead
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


@settings(max_examples=300, deadline=None)
@given(speed=positive, ua=st.floats(-1.0, 1.0).filter(lambda v: abs(v) > 1e-6),
       lever=st.floats(1.0, 500.0), tol=st.floats(1e-4, 0.5), lead=st.floats(1e-4, 0.05),
       gap=st.floats(0.0, 1.0), brake=st.floats(1e-3, 0.2))
def test_the_turn_brakes_toward_the_goal_angle(speed, ua, lever, tol, lead, gap, brake):
    capped = goal_turn_cap(speed, ua, lever, tol, lead, gap, brake)
    assert capped <= speed
    assert capped >= goal_turn_cap(speed, ua, lever, tol, lead) * (1.0 - 1e-12)
    turn = capped * abs(ua) / lever * lead               # rad during one delay
    allowed = GOAL_TURN * tol + gap * lead / brake
    assert turn <= allowed * (1.0 + 1e-12)
    if capped < speed:
        assert math.isclose(turn, allowed, rel_tol=1e-12)


def _rule_before(speed, ua, lever, tol_angle, lead, *_):
    if lead <= 0.0 or ua == 0.0:
        return speed
    return min(0.5 * tol_angle / lead * lever / abs(ua), speed)


def _flips(res) -> int:
    """True changes of contact state that make or break a-11 with b-11 in either state."""
    ms = [frozenset(m) for _, m in res.true_trace]
    return sum(1 for x, y in zip(ms, ms[1:])
               if ("a-11" in x) != ("a-11" in y) and ("b-11" in x or "b-11" in y))


@pytest.fixture(scope="module")
def dual_40(compiled_with_brake_time):
    """The dual peg at its 32^3 grid with the 40 ms brake time both scenarios were measured
    at (the default until the brake time followed the loop: 21.6 ms, where the seeds do
    not rock and the 8 ms end game seats without the rule too). Seeds 0-29 searched again
    with the loss made by the next command (runtime/ahead.py): 2, 17, 18 and 23 rock under
    the rule before and not under the rule."""
    return compiled_with_brake_time("dual_peg", 32, 0.04)


SEEDS = (18, 23)


def test_the_last_turn_lands_without_rocking(dual_40, no_regain_brake, monkeypatch):
    def run(seed):
        return run_insertion(dual_40, RunConfig(speed=1500.0, seed=seed,
                                                      latency=LatencyConfig(fixed=2e-5)))
    now = {seed: run(seed) for seed in SEEDS}
    monkeypatch.setattr(executor, "goal_turn_cap", _rule_before)   # loss_ahead's speed too
    before = {seed: run(seed) for seed in SEEDS}
    for seed in SEEDS:
        assert now[seed].success and before[seed].success
        assert _flips(before[seed]) >= 6, _flips(before[seed])      # measured 14 and 10
        assert _flips(now[seed]) <= 2, _flips(now[seed])            # measured 2 and 0
        assert now[seed].time_s < before[seed].time_s - 0.05        # 0.589 -> 0.415 s and
        #                                                             0.540 -> 0.414 s


def test_no_delay_or_no_turn_leaves_the_speed():
    assert goal_turn_cap(370.0, 0.0, 30.0, 0.0087, 0.009) == 370.0
    assert goal_turn_cap(370.0, 0.5, 30.0, 0.0087, 0.0) == 370.0


def _end_game(table):
    cfg = RunConfig(speed=370.0, seed=6, angle=math.radians(30.0),
                    monitor=MonitorConfig(kind="wrench", noise=0.5),
                    latency=LatencyConfig(fixed=1e-4),
                    robot=dataclasses.replace(RobotConfig(), latency=0.008))
    return run_insertion(table, cfg)


def test_the_end_game_behind_a_long_delay_seats(dual_40, no_regain_brake, monkeypatch):
    res = _end_game(dual_40)
    assert res.success, (res.cause, res.peak_force_n)
    assert res.events.get("goal_turn", 0) > 0
    assert res.peak_force_n < 100.0
    monkeypatch.setattr(LossAhead, "_loss_ahead", lambda self, marking, route, q: None)
    alone = _end_game(dual_40)               # the goal turn alone, as it was measured
    assert alone.success and alone.peak_force_n < 100.0, (alone.cause, alone.peak_force_n)
    monkeypatch.setattr(executor, "goal_turn_cap", lambda speed, *_: speed)
    without = _end_game(dual_40)
    assert not without.success and without.cause == "damage", without.cause
    assert without.peak_force_n > 300.0     # wedged on c-17 and 6-g (923 N when measured)
