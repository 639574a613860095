"""The preload rule (runtime/executor.py, _wind_up): in contact, once the wrist wrench
passes PRELOAD x the damage force, a command loses its component along the wrench, so a
long slide does not wind the compliant wrist up. Its law for all inputs, and the insertion
it was made for: the dual peg with the fixture 3.8 mm from where the robot believes it,
whose leg slid 1.5 mm further than estimated before dropping into its hole."""
from __future__ import annotations

from math import radians, sqrt

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.executor import PRELOAD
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


@settings(max_examples=300, deadline=None)
@given(u=st.tuples(unit, unit, unit), w=st.tuples(newton, newton, st.floats(-2e4, 2e4)))
def test_the_rule_never_presses_further_along_a_strong_wrench(dual, u, w):
    """Below the preload the command is untouched; above it, its component along the
    wrench (u-space: N, N, N mm / l) is at most zero, and the rest is untouched
    (tolerance 1e-9)."""
    ctl = _controller(dual, RunConfig(speed=1500.0, record=False))
    lever = ctl.lever
    got = ctl._wind_up(*u, w)
    wu = (w[0], w[1], w[2] / lever)
    f = sqrt(sum(c * c for c in wu))
    if f <= ctl._preload:
        assert got == u
        return
    n = [c / f for c in wu]
    along = lambda v: sum(a * b for a, b in zip(v, n))          # noqa: E731
    assert along(got) <= max(along(u), 0.0) + 1e-9
    assert along(got) <= 1e-9 or along(u) <= 0.0
    rest = lambda v: [a - along(v) * b for a, b in zip(v, n)]   # noqa: E731
    assert rest(got) == pytest.approx(rest(u), abs=1e-9)


# the trial of docs/uncertainty.md's +-5 mm grid at 150 cm/s (seed 23, contact monitor)
ERROR = (-3.8377452159475056, 2.3737686995112286, radians(0.11991944003687238))
BOX = (5.0, 5.0, radians(1.0))


def _trial(dual, preload: bool):
    ts, _ = dual
    cfg = RunConfig(speed=1500.0, seed=23, calibration_error=ERROR, calibration_box=BOX,
                    start_lift=5.0, monitor=MonitorConfig(kind="contact"),
                    latency=LatencyConfig(fixed=3e-6), record=False)
    ctl = _controller(dual, cfg)
    if not preload:
        ctl._preload = None
    return run_insertion(ts, cfg, controller=ctl)


def test_the_dual_peg_slides_onto_its_hole_without_winding_up(dual):
    """With the rule: inserted below the 100 N damage limit (measured 87.7 N, 768 ms).
    Without it: 111.3 N when leg a drops off surface 10, 5 ms after the contact is lost."""
    with_rule = _trial(dual, preload=True)
    assert with_rule.success, (with_rule.cause, with_rule.detail)
    assert with_rule.peak_force_n < dual[0].task.damage_force
    without = _trial(dual, preload=False)
    assert not without.success and without.cause == "damage", without.cause
    assert PRELOAD * dual[0].task.damage_force == pytest.approx(25.0)
