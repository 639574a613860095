"""The seat at the bottom as guarded moves (runtime/executor.py, NetController._seat_guarded):
a lost goal pair is closed at the approach-speed cap with the made ones kept, and with every
goal contact made the part moves only along the directions they leave free, slowing down
over seat_time(lead), not a fixed 50 ms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from compiler.synthesis.approach import speed_cap
from runtime.executor import SEAT_FLOOR, Observation
from runtime.run import LatencyConfig, RunConfig, build_controller, run_insertion, setup_of
from runtime.stopping import seat_time
from runtime.tableset import TableSet

LEAD = 0.003          # s: the loop delay the controller is told


@pytest.fixture(scope="module")
def dual(dual_table_8):
    """The dual peg's controller with its contact model and no localiser (pose known)."""
    setup = setup_of(TableSet.load(dual_table_8))
    cfg = RunConfig(speed=1500.0, calibration_box=(0.0, 0.0, 0.0))
    return setup, lambda: build_controller("table", setup, cfg, LEAD)


def _rate(ctl, pair, q, qdot):
    """mm/s: d/dt of `pair`'s segment distance at q under qdot."""
    geom = ctl._geometry()
    _, g = geom.segment(geom.index[pair], math.cos(q[2]), math.sin(q[2]), q[0], q[1])
    return g[0] * qdot[0] + g[1] * qdot[1] + g[2] * qdot[2]


def _standing_on(ctl, goal, pair, tilt):
    """The goal pose turned by `tilt` rad and moved along y until `pair` is at distance 0
    (the other goal pair lifted off the bottom, or pressed into it)."""
    geom = ctl._geometry()
    q = [goal[0], goal[1], goal[2] + tilt]
    for _ in range(20):                      # y moves the vertex along the bottom's normal
        d, g = geom.segment(geom.index[pair], math.cos(q[2]), math.sin(q[2]), q[0], q[1])
        q[1] -= d / g[1]
    return tuple(q)


def _gap(ctl, pair, q):
    geom = ctl._geometry()
    return geom.segment(geom.index[pair], math.cos(q[2]), math.sin(q[2]), q[0], q[1])[0]


def test_a_lost_goal_pair_is_closed_at_the_cap_keeping_the_made_one(dual):
    setup, make = dual
    ctl = make()
    goal = setup.tables.goal_pose
    tol = setup.tables.goal_tolerance
    assert ctl.goal == {"a-11", "b-11"}
    outside = (goal[0] + 2.0 * tol[0], goal[1], goal[2])          # made, outside in x: seat
    assert ctl.decide(Observation(ctl.goal, outside, 0.0)).mode == "seat"
    task, model = setup.task, setup.analysis.model
    pairs = sorted(set().union(*setup.analysis.space.markings))
    for made, lost, tilt_deg in (("b-11", "a-11", -0.9), ("a-11", "b-11", 0.9)):
        q = _standing_on(ctl, goal, made, math.radians(tilt_deg))
        assert _gap(ctl, lost, q) > 0.3                              # mm: lifted
        last = ctl._last
        d = ctl.decide(Observation(frozenset({made}), q, 0.001))
        assert d.mode == "seat"
        speed = math.sqrt(d.qdot[0] ** 2 + d.qdot[1] ** 2 + (ctl.lever * d.qdot[2]) ** 2)
        # at the approach-speed cap at q and where the delay leaves the part, computed
        # here by the vectorised numpy cap (the executor uses the scalar one)
        unit = np.array(d.qdot) / speed
        where = np.array([q, [q[k] + last[k] * LEAD for k in range(3)]])
        cap = speed_cap(model, frozenset(), where, np.array([unit, unit]),
                        task.touch_speed, task.brake_time, pairs=pairs)
        assert speed == pytest.approx(min(1500.0, cap.min()), rel=1e-9), (tilt_deg, d, cap)
        assert speed > SEAT_FLOOR
        closing = _rate(ctl, lost, q, d.qdot)
        assert closing < -0.3 * speed, (tilt_deg, closing, speed)
        # the made pair kept: no component along its normal (to 1e-9 of the speed)
        assert abs(_rate(ctl, made, q, d.qdot)) <= 1e-9 * speed


def test_with_the_goal_made_the_seat_moves_along_the_free_directions_only(dual):
    setup, make = dual
    ctl = make()
    goal, tol = setup.tables.goal_pose, setup.tables.goal_tolerance
    # x is free on the hole's bottom: 2 tol out in x, the inner half-box 1.5 tol away
    q = (goal[0] + 2.0 * tol[0], goal[1], goal[2])
    d = ctl.decide(Observation(ctl.goal, q, 0.0))
    assert d.mode == "seat"
    expect = min(1500.0, 1.5 * tol[0] / seat_time(LEAD))            # mm/s
    assert d.qdot[0] == pytest.approx(-expect, rel=1e-9)
    assert abs(d.qdot[1]) <= 1e-9 * expect and abs(d.qdot[2]) <= 1e-9 * expect
    assert seat_time(LEAD) == pytest.approx(0.009) and seat_time(0.0) == 0.005
    # an error along the bottom's normal (y) with both contacts made is not followed:
    # the contacts fix y better than the pose does
    ctl = make()
    d = ctl.decide(Observation(ctl.goal, (goal[0], goal[1] + 3.0 * tol[1], goal[2]), 0.0))
    assert d.mode == "seat" and max(abs(v) for v in d.qdot) <= 1e-9


def test_the_dual_peg_seats_without_a_slow_tail_at_150_cm_s(dual_table_32):
    """Seeds 3-5 seated for 400-425 decisions (0.42 s of 0.88-0.91 s) with the 50 ms pose
    rule: standing on b-11 alone, rotated, lifting toward the box at 1-3 mm/s."""
    for seed in (3, 4, 5):
        r = run_insertion(dual_table_32, RunConfig(speed=1500.0, seed=seed, record=False,
                                                   latency=LatencyConfig(fixed=2e-5)))
        assert r.success, (seed, r.cause, r.detail)
        assert r.events.get("seat", 0) <= 150, (seed, r.events)
        assert r.time_s < 0.65, (seed, r.time_s)


def test_the_close_in_the_box_keeps_off_the_goal_pair_still_made(compiled_table):
    """The single peg (force bound, so the pose rule's closing), 1-e made and its wall pair
    b-6 open by 0.016 mm 2.8 mm below the corner (0.36 deg of tilt), seed 3 at 150 cm/s:
    the closing went along b-6's own direction, pressing the side into the corner (1-e's
    distance rate -26 mm/s of 20) and winding the wrist up from 5 to 20 N; off 1-e's normal
    (the two normals 2.7 deg apart) it turns about the corner."""
    setup = setup_of(TableSet.load(compiled_table("single_peg", 8)))
    assert setup.task.force_bound and any(setup.task.calibration)    # the pose rule's close
    ctl = build_controller("table", setup, RunConfig(speed=1500.0), LEAD)
    q = (10.171, 24.016, math.radians(0.356))
    assert ctl.decide(Observation(ctl.goal, (q[0] + 0.5, q[1], q[2]), 0.0)).mode == "seat"
    d = ctl.decide(Observation(frozenset({"1-e"}), q, 0.001))
    assert d.mode == "seat"
    speed = math.sqrt(d.qdot[0] ** 2 + d.qdot[1] ** 2 + (ctl.lever * d.qdot[2]) ** 2)
    assert speed == pytest.approx(2.0 * SEAT_FLOOR, rel=1e-9)         # the close's speed
    assert 0.0 < _gap(ctl, "b-6", q) < 0.02
    assert abs(_rate(ctl, "1-e", q, d.qdot)) <= 1e-9 * speed          # kept
    assert _rate(ctl, "b-6", q, d.qdot) < -0.05 * speed               # closing
