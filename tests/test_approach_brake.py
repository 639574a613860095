"""The first approach's brake (runtime/executor.py, approach_brake): before any contact a
capped command is lowered by the part's excess over it along the command, as the regain
move's is (runtime/regain.py _braked).

  law       through the real executor, in free space at a configuration where the cap
            binds: with the part's velocity (its last two poses) at or below the capped
            speed along u the command is the capped one; above it 2 speed - along, never
            negative, counted as approach_brake; in contact the brake does not act;
  scenario  the dual peg at 150 cm/s, the fixture really 1.6 mm and 0.8 deg off where the
            robot believes it (inside the task's +-2 mm, +-1 deg box, which the localiser
            is told): the part, started at rest, lags the command by the wrist's lag (14 ms
            against a 21.6 ms brake time) and was still moving at about twice the command
            when it met the top surface, at 101 N (limit 100). With the brake it lands at
            63 N and inserts. Seed 16 of the uncertainty benchmark's +-2 mm draw.
"""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from runtime.executor import Observation
from runtime.regain import RegainMoves
from runtime.run import LatencyConfig, RunConfig, build_controller, run_insertion, setup_of
from runtime.tableset import TableSet

START = (-22.37, -64.14, math.radians(28.38))   # mm, mm, rad: above the top, descending
DT = 1e-3


@pytest.fixture(scope="module")
def dual(dual_table_32):
    return TableSet.load(dual_table_32)


@pytest.fixture(scope="module")
def controller(dual):
    cfg = RunConfig(speed=1500.0, latency=LatencyConfig(fixed=2e-5),
                    calibration_box=(0.0, 0.0, 0.0))
    return build_controller("table", setup_of(dual), cfg, 0.0035)


def _decide_moving(ctl, marking, velocity):
    """The decision at START + velocity * DT, after a first one at START, with the part's
    velocity (executor.decide's, from the last two poses) set to `velocity` or, for the
    reference, to rest, from a fresh episode: (decision, approach_brake counted)."""
    q1 = tuple(START[i] + velocity[i] * DT for i in range(3))
    ctl.reset()
    ctl.decide(Observation(marking, START, 0.0))
    ctl._moved = tuple(float(v) for v in velocity)
    before = ctl.events.get("approach_brake", 0)
    d = ctl._decide(Observation(marking, q1, DT))
    return d, ctl.events.get("approach_brake", 0) - before


def _speed(qdot, lever):
    return math.hypot(qdot[0], qdot[1], qdot[2] * lever)


@settings(max_examples=60, deadline=None)
@given(vx=st.floats(-1500.0, 1500.0), vy=st.floats(-1500.0, 1500.0),
       va=st.floats(-15.0, 15.0))
def test_a_part_ahead_of_the_capped_approach_is_braked_by_its_excess(controller, vx, vy, va):
    ctl, lever = controller, controller.lever
    q1 = tuple(START[i] + (vx, vy, va)[i] * DT for i in range(3))
    ctl.reset()
    ctl.decide(Observation(frozenset(), START, 0.0))
    ctl._moved = (0.0, 0.0, 0.0)
    still = ctl._decide(Observation(frozenset(), q1, DT))     # the same q, the part at rest
    capped = _speed(still.qdot, lever)
    assert 0.0 < capped < ctl.speed                        # the cap binds here
    u = (still.qdot[0] / capped, still.qdot[1] / capped, still.qdot[2] * lever / capped)
    d, braked = _decide_moving(ctl, frozenset(), (vx, vy, va))
    along = vx * u[0] + vy * u[1] + va * lever * u[2]
    speed = _speed(d.qdot, lever)
    if along > capped:
        assert braked == 1
        assert speed == pytest.approx(max(2.0 * capped - along, 0.0), abs=1e-6)
    else:
        assert braked == 0
        assert speed == pytest.approx(capped, rel=1e-12)


def test_in_contact_the_approach_brake_does_not_act(controller):
    """In {a-10} the cap binds too (about 640 mm/s here); a part moving along the command
    at three times that is not braked: the command keeps its capped speed at that q."""
    ctl, lever = controller, controller.lever
    marking = frozenset({"a-10"})
    first, _ = _decide_moving(ctl, marking, (0.0, 0.0, 0.0))
    ahead = tuple(3.0 * v for v in first.qdot)             # along the command, 3x its speed
    q1 = tuple(START[i] + ahead[i] * DT for i in range(3))
    ctl.reset()
    ctl.decide(Observation(marking, START, 0.0))
    ctl._moved = (0.0, 0.0, 0.0)
    still = ctl._decide(Observation(marking, q1, DT))       # the same q, the part at rest
    capped = _speed(still.qdot, lever)
    assert 0.0 < capped < ctl.speed                        # the cap binds there as well
    d, braked = _decide_moving(ctl, marking, ahead)
    assert braked == 0
    assert _speed(d.qdot, lever) == pytest.approx(capped, rel=1e-12)
    u = tuple(v / capped for v in (still.qdot[0], still.qdot[1], still.qdot[2] * lever))
    along = sum(a * b for a, b in zip((ahead[0], ahead[1], ahead[2] * lever), u))
    assert along > 2.0 * capped                            # in free space: braked to zero


def _run(dual, brake: bool, monkeypatch):
    if not brake:
        keep = RegainMoves._braked
        monkeypatch.setattr(RegainMoves, "_braked", lambda self, speed, ux, uy, ua, event:
                            speed if event == "approach_brake"
                            else keep(self, speed, ux, uy, ua, event))
    cfg = RunConfig(speed=1500.0, seed=16, latency=LatencyConfig(fixed=2e-5),
                    calibration_error=(-1.6109, -1.5702, math.radians(-0.8244)),
                    calibration_box=(2.0, 2.0, math.radians(1.0)), start_lift=2.0)
    return run_insertion(dual, cfg)


def test_a_fixture_at_the_box_edge_is_met_below_the_damage_force(dual, monkeypatch):
    braked = _run(dual, True, monkeypatch)
    assert braked.success, braked.cause
    assert braked.peak_force_n < 80.0                      # measured 63 N
    assert braked.events.get("approach_brake", 0) > 0
    with monkeypatch.context() as m:
        unbraked = _run(dual, False, m)
    # without the brake the first landing, 30 ms in, is the damage (measured 101 N)
    assert not unbraked.success and unbraked.cause == "damage"
    assert unbraked.time_s < 0.05
