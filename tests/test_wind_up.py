"""The preload rule (runtime/loading.py, wind_up): in contact, a command loses its
component into each contact whose normal carries more than PRELOAD x the damage force of
the wrist wrench, so a long slide does not wind the compliant wrist up. Its law for all
inputs, and an insertion it was made for: the dual peg with the fixture 4.9 mm from where
the robot believes it, whose leg slides further than estimated before dropping into its
hole."""
from __future__ import annotations

from math import radians, sqrt

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.loading import PRELOAD
from runtime.run import (LatencyConfig, MonitorConfig, RunConfig, build_controller,
                         loop_delay, run_insertion, setup_of)
from runtime.latency import DecisionClock
from runtime.tableset import TableSet


@pytest.fixture(scope="module")
def dual(dual_table_32):
    ts = TableSet.load(dual_table_32)
    return ts, setup_of(ts)


def _controller(dual, cfg):
    ts, setup = dual
    clock = DecisionClock(3e-6, None, 1.0, 0, "table")
    return build_controller("table", setup, cfg, loop_delay(cfg, clock))


unit = st.floats(-1.0, 1.0, allow_nan=False)
newton = st.floats(-200.0, 200.0, allow_nan=False)
STATES = (("a-10",), ("2-e",), ("b-12",))          # one-pair states of the dual peg's plan


def _normal(ctl, pair, q):
    from math import cos, sin
    geom = ctl._geometry()
    a = geom.evaluate(geom.index[pair], cos(q[2]), sin(q[2]), q[0], q[1])[1]
    n = (a[0], a[1], a[2] / ctl.lever)
    norm = sqrt(sum(c * c for c in n))
    return tuple(c / norm for c in n)


@settings(max_examples=300, deadline=None)
@given(u=st.tuples(unit, unit, unit), w=st.tuples(newton, newton, st.floats(-2e4, 2e4)),
       state=st.sampled_from(STATES), dx=st.floats(-5.0, 5.0), da=st.floats(-0.3, 0.3))
def test_the_rule_stops_pressing_into_a_loaded_contact_and_nothing_else(dual, u, w, state,
                                                                          dx, da):
    """Below the preload, or where the contact's normal does not carry it, the command is
    untouched; where it does, the command's component into the contact is removed and the
    rest kept (u-space, tolerance 1e-9)."""
    ctl = _controller(dual, RunConfig(speed=1500.0, record=False))
    ts = dual[0]
    q0 = ts.task.initial_pose
    q = (q0[0] + dx, q0[1], q0[2] + da)
    got = ctl._wind_up(frozenset(state), q, *u, w)
    n = _normal(ctl, state[0], q)
    wu = (w[0], w[1], w[2] / ctl.lever)
    along = lambda v: sum(a * b for a, b in zip(v, n))          # noqa: E731
    loaded = (sqrt(sum(c * c for c in wu)) > ctl._preload and -along(wu) > ctl._preload)
    if not loaded or along(u) >= 0.0:
        assert got == u
        return
    assert along(got) == pytest.approx(0.0, abs=1e-9)
    rest = lambda v: [a - along(v) * b for a, b in zip(v, n)]   # noqa: E731
    assert rest(got) == pytest.approx(rest(u), abs=1e-9)


# a trial of docs/uncertainty.md's +-5 mm grid at 150 cm/s (seed 33, contact monitor)
ERROR = (-4.901080236163068, 2.1889761241305483, radians(0.5350414069639826))
BOX = (5.0, 5.0, radians(1.0))


def _trial(dual, preload: bool):
    ts, _ = dual
    cfg = RunConfig(speed=1500.0, seed=33, calibration_error=ERROR, calibration_box=BOX,
                    start_lift=5.0, monitor=MonitorConfig(kind="contact"),
                    latency=LatencyConfig(fixed=3e-6), record=False)
    ctl = _controller(dual, cfg)
    if not preload:
        ctl._preload = None
    return run_insertion(ts, cfg, controller=ctl)


def test_the_dual_peg_slides_onto_its_hole_without_winding_up(dual):
    """With the rule: inserted below the 100 N damage limit (measured 46.4 N, 646 ms).
    Without it the slide winds the wrist up further (29.9 against 23.1 N in {a-10}) and the
    landings after it are harder: 62.2 N. (Until the approach cap's behind rule, b844120,
    the slide was slower and longer, and without the rule this trial ended at 125.8 N after
    leg a dropped off surface 10 into its hole; now it inserts without the rule too, and
    none of 30 trials at 150 cm/s with errors drawn in the +-5 mm, +-1 deg box (seeds
    0-29) differs in outcome with it off.)"""
    with_rule = _trial(dual, preload=True)
    assert with_rule.success, (with_rule.cause, with_rule.detail)
    assert with_rule.peak_force_n < dual[0].task.damage_force
    without = _trial(dual, preload=False)
    assert with_rule.peak_force_n < without.peak_force_n, (with_rule.peak_force_n,
                                                           without.peak_force_n)
    assert PRELOAD * dual[0].task.damage_force == pytest.approx(15.0)
