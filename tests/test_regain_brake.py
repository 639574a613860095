"""The regain brake (runtime/regain.py _regain_toward): a guarded move back onto lost
contacts is capped like any approach, but the cap bounds the command and the part follows
through the wrist; where the part moves along the move faster than the capped speed, the
command is lowered by the excess (2 cap - the part's speed, not below zero).

  law       through the real executor: with the part's velocity from its last two poses
            (executor.decide) at or below the capped speed the command is the capped one;
            above it, 2 speed - along, never negative, counted as regain_brake;
  scenario  the chamfered peg with the wrench monitor (0.5 N), 37 cm/s, 20 ms brake time,
            seeds 0-5: it starts resting on the fixture, the monitor reads no contact
            until the wrist presses, the executor keeps the last command for its regain
            delay, then moves back: without the brake the wrist's spring carries the part
            back onto b-23 at 50.7-53.7 N (limit 50) in 4 of 6; with it all 6 insert at
            35-41 N.
"""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from runtime.executor import NetController, Observation
from runtime.run import LatencyConfig, MonitorConfig, RunConfig, build_controller, run_insertion
from runtime.run import setup_of
from runtime.tableset import TableSet


@pytest.fixture(scope="module")
def chamfered(compiled_table):
    return TableSet.load(compiled_table("chamfered_peg", 16))


@pytest.fixture(scope="module")
def controller(chamfered):
    cfg = RunConfig(speed=370.0, latency=LatencyConfig(fixed=2e-5),
                    calibration_box=(0.0, 0.0, 0.0))
    return build_controller("table", setup_of(chamfered), cfg, 0.0035)


@settings(max_examples=100, deadline=None)
@given(vx=st.floats(-2000.0, 2000.0), vy=st.floats(-2000.0, 2000.0),
       va=st.floats(-20.0, 20.0))
def test_the_part_ahead_of_the_move_is_braked_by_its_excess(controller, vx, vy, va):
    ctl = controller
    marking = frozenset({"b-23"})
    q0 = (3.0, 10.2, 0.003)                     # just above b-23, the start's contact
    dt = 1e-3
    q1 = (q0[0] + vx * dt, q0[1] + vy * dt, q0[2] + va * dt)
    ctl.reset()
    ctl.decide(Observation(frozenset(), q0, 0.0))
    ctl._moved = (0.0, 0.0, 0.0)
    free = ctl._regain_toward(marking, q1)      # the capped speed, the part at rest
    ctl.reset()
    ctl.decide(Observation(frozenset(), q0, 0.0))
    ctl._moved = ((q1[0] - q0[0]) / dt, (q1[1] - q0[1]) / dt, (q1[2] - q0[2]) / dt)
    before = ctl.events.get("regain_brake", 0)
    braked = ctl._regain_toward(marking, q1)
    lever = ctl.lever
    speed = math.hypot(free.qdot[0], free.qdot[1], free.qdot[2] * lever)
    if speed == 0.0:
        return
    u = (free.qdot[0] / speed, free.qdot[1] / speed, free.qdot[2] * lever / speed)
    mx, my, ma = ctl._moved
    along = mx * u[0] + my * u[1] + ma * lever * u[2]
    got = math.hypot(braked.qdot[0], braked.qdot[1], braked.qdot[2] * lever)
    if along <= speed:
        assert got == pytest.approx(speed, rel=1e-12)
        assert ctl.events.get("regain_brake", 0) == before
    else:
        assert got == pytest.approx(max(0.0, 2.0 * speed - along), rel=1e-9, abs=1e-9)
        assert ctl.events.get("regain_brake", 0) == before + 1


def _runs(table):
    return [run_insertion(table, RunConfig(speed=370.0, seed=seed, record=False,
                                           monitor=MonitorConfig(kind="wrench", noise=0.5),
                                           latency=LatencyConfig(fixed=2e-5)))
            for seed in range(6)]


def test_a_start_at_rest_regains_its_contact_without_damage(chamfered, monkeypatch):
    assert chamfered.task.brake_time == pytest.approx(0.02)
    now = _runs(chamfered)
    assert all(r.success for r in now), [(r.cause, r.peak_force_n) for r in now]
    assert max(r.peak_force_n for r in now) < chamfered.task.damage_force
    assert all(r.events.get("regain_brake", 0) > 0 for r in now)
    decide = NetController.decide

    def without(self, obs):                      # no previous pose: the part "at rest"
        self._prev_pose = None
        return decide(self, obs)

    monkeypatch.setattr(NetController, "decide", without)
    before = _runs(chamfered)
    damaged = [r for r in before if r.cause == "damage"]
    assert len(damaged) >= 3, [(r.cause, r.peak_force_n) for r in before]   # measured 4
