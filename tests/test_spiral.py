"""The spiral-search peer: guarded approach, an Archimedean spiral in (s, l alpha) pressing on
the contact surface, compliant insertion (runtime/spiral.py)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.spiral import search_rule, spiral_point
from runtime.tableset import TableSet

TASKS = Path(__file__).resolve().parents[1] / "tasks"
LOOP = 1e-3 + 3e-6 + 0.002 + 0.0005     # s: tick + fixed 3 us + interface + half a servo cycle


@settings(max_examples=200, deadline=None)
@given(pitch=st.floats(0.01, 5.0), theta=st.floats(0.0, 20 * math.pi),
       rate=st.floats(0.1, 200.0))
def test_the_radius_grows_by_one_pitch_per_turn(pitch, theta, rate):
    """r(theta + 2 pi) - r(theta) = pitch, r = pitch theta / 2 pi, and the velocity is the
    path's derivative times theta'."""
    (x0, y0), (vx, vy) = spiral_point(pitch, theta, rate)
    (x1, y1), _ = spiral_point(pitch, theta + 2 * math.pi)
    assert math.hypot(x1, y1) - math.hypot(x0, y0) == pytest.approx(pitch, rel=1e-9, abs=1e-9)
    assert math.hypot(x0, y0) == pytest.approx(pitch * theta / (2 * math.pi), rel=1e-9,
                                               abs=1e-12)
    h = 1e-5                                     # central differences: error ~ h^2
    (xh, yh), _ = spiral_point(pitch, theta + h)
    (xl, yl), _ = spiral_point(pitch, max(theta - h, 0.0))
    dt = theta + h - max(theta - h, 0.0)
    assert vx == pytest.approx((xh - xl) / dt * rate, rel=1e-4, abs=1e-3 * rate * pitch)
    assert vy == pytest.approx((yh - yl) / dt * rate, rel=1e-4, abs=1e-3 * rate * pitch)


@pytest.mark.parametrize("name, clearance", [("single_peg", 1.0), ("dual_peg", 0.4)])
def test_the_rule_stays_below_the_clearance_and_covers_the_box(name, clearance):
    """The single peg's clearance is its opening's (22 mm hole, 20 mm peg); the dual peg has
    no opening (its legs straddle a post) and takes its goal tolerance across the axis. The
    pitch is below it, the radius budget reaches the calibration box's corner plus it, and a
    rotation within the angle search cannot fake a drop."""
    from compiler.task.load import load_task
    task = load_task(TASKS / f"{name}.yaml")
    for speed in (370.0, 1500.0):
        rule = search_rule(task, 1, task.initial_pose[1], speed, task.wrist.stiffness, LOOP)
        assert rule.clearance == pytest.approx(clearance, abs=1e-9)
        assert 0.0 < rule.pitch < rule.clearance
        cal = task.calibration
        box = math.hypot(cal[0], task.lever * cal[2]) + rule.clearance
        assert rule.radius >= box
        assert rule.depth >= rule.half[1]                 # the angle search's sweep of b
        assert rule.v_search * math.sqrt(2) <= rule.v_approach <= speed
        assert rule.f_contact < rule.f_press < task.damage_force


@pytest.fixture(scope="module")
def single(compiled_table):
    return TableSet.load(compiled_table("single_peg", 8))


def _run(tables, controller, error, **kw):
    kw.setdefault("record", False)
    return run_insertion(tables, RunConfig(controller=controller, speed=370.0,
                                           calibration_error=error, seed=0,
                                           latency=LatencyConfig(fixed=3e-6), **kw))


def test_a_2mm_error_is_found_by_the_spiral_where_compliance_jams(single):
    """The single peg's fixture 2 mm off in x: twice its 1 mm clearance per side, so the
    entry aimed at the believed hole's middle puts the peg 1 mm onto the top left of the
    hole. The compliance peer presses there until the Judge calls a jam; the spiral peer
    lands, searches and inserts well below the damage limit."""
    r = _run(single, "spiral", (2.0, 0.0, 0.0))
    assert r.success, (r.cause, r.detail)
    assert r.events.get("spiral", 0) > 0 and r.events.get("insert", 0) > 0
    assert r.peak_force_n < 0.5 * single.task.damage_force
    c = _run(single, "compliance", (2.0, 0.0, 0.0))
    assert not c.success and c.cause == "jam", (c.cause, c.detail)


def test_zero_error_inserts_without_a_search(single):
    """No calibration error: the guarded approach passes into the hole, no spiral."""
    r = _run(single, "spiral", (0.0, 0.0, 0.0))
    assert r.success, (r.cause, r.detail)
    assert r.events.get("approach", 0) > 0 and r.events.get("spiral", 0) == 0


def test_an_error_beyond_the_budget_ends_in_holding_still(single):
    """8 mm: past the radius budget (3.7 mm) the search gives up and holds, pressing: the
    Judge's timeout, not damage."""
    r = _run(single, "spiral", (8.0, 0.0, 0.0), t_max=1.2)
    assert r.cause == "timeout", (r.cause, r.detail)
    assert r.events.get("exhausted", 0) > 0
    assert r.peak_force_n < single.task.damage_force        # measured 26.7 N of 50


def test_the_dual_peg_slides_out_of_a_flat_landing(dual_table_8):
    """Zero error inserts the dual peg; a 2 mm error lands both legs flat on the top at once
    ({3-n, 6-p, b-14, d-18}), a four-pair marking the net cannot leave -- a dead end for a
    controller on the net, not for this peer, which the Judge does not end there: it slides
    on with its search and inserts, slowly (measured 2.43 s of the 2.6 s budget at 37 cm/s,
    41 N)."""
    dual = TableSet.load(dual_table_8)
    r = _run(dual, "spiral", (0.0, 0.0, 0.0))
    assert r.success, (r.cause, r.detail)
    r = _run(dual, "spiral", (2.0, 0.0, 0.0), record=True)
    assert any(m == frozenset({"3-n", "6-p", "b-14", "d-18"}) for _, m in r.true_trace)
    assert r.success and r.time_s > 1.5, (r.cause, r.detail, r.time_s)
    assert r.peak_force_n < dual.task.damage_force
