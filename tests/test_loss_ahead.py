"""The look ahead at a planned loss (runtime/ahead.py): a policy state whose planned
transition only loses contacts follows its target's command where that command, inside the
target's grid, already opens every pair the loss drops.

  law       for every q in the dual peg's {2-e, a-11} grid (planned: t59, lose 2-e to
            {a-11}): the decision is {a-11}'s own decision at q, counted as loss_ahead,
            exactly when {a-11}'s table (Table.lookup, the numpy path) opens 2-e along the
            contact model's numpy segment gradient, and faster than {2-e, a-11}'s table
            does, each at the speed sent (the cell's cap, the goal turn's); else
            {2-e, a-11}'s own command (t59);
  scenario  the dual peg at 150 cm/s, contact monitor, seeds 0-7: every run inserts with
            and without the rule, and the rule saves time in the median (the leg, tilted
            across hole 1, cannot move off corner 2 as t59 commands; {a-11}'s goal turn
            rights it, which is the loss).
"""
from __future__ import annotations

import statistics

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from runtime.ahead import LossAhead
from runtime.corners import CLOSING_EPS
from runtime.executor import Observation
from runtime.run import LatencyConfig, MonitorConfig, RunConfig, build_controller, run_insertion
from runtime.run import setup_of
from runtime.stopping import goal_turn_cap
from runtime.tableset import TableSet

KEPT = frozenset({"2-e", "a-11"})
TARGET = frozenset({"a-11"})


@pytest.fixture(scope="module")
def dual(dual_table_32):
    return TableSet.load(dual_table_32)


@pytest.fixture(scope="module")
def setup(dual):
    return setup_of(dual)


@pytest.fixture(scope="module")
def controller(setup):
    cfg = RunConfig(speed=1500.0, latency=LatencyConfig(fixed=2e-5),
                    calibration_box=(0.0, 0.0, 0.0))
    return build_controller("table", setup, cfg, 0.0035)


def _decide(ctl, marking, q):
    ctl.reset()
    before = ctl.events.get("loss_ahead", 0)
    d = ctl.decide(Observation(marking, q, 0.0))
    return d, ctl.events.get("loss_ahead", 0) - before


def _opens(dual, model, ctl, q) -> bool:
    """The rule's condition, computed on the numpy paths: {a-11}'s table at q, inside its
    grid, opens 2-e along the contact model's segment gradient, faster than {2-e, a-11}'s
    table at the speeds sent."""
    grad = model.segment_gradients(np.asarray([q]), which=[model.index["2-e"]])[1][0, 0]

    def opening(marking, tname):
        look = dual.entries[marking].table.lookup(np.asarray(q))
        if look.mode == "none":
            return None, look
        u = np.asarray(look.u, float)
        speed = min(ctl.speed, look.vmax)
        if dual.targets[tname] == dual.goal:
            speed = min(speed, goal_turn_cap(speed, u[2], dual.lever, dual.goal_tolerance[2],
                                             ctl.lead, abs(q[2] - dual.goal_pose[2]),
                                             ctl._brake_time))
        rate = float(grad[0] * u[0] + grad[1] * u[1] + grad[2] * u[2] / dual.lever)
        return (rate, rate * speed), look

    ahead, look = opening(TARGET, "t33")
    if ahead is None or look.clamped or not ahead[0] > CLOSING_EPS:
        return False
    own, _ = opening(KEPT, "t59")
    return ahead[1] > (0.0 if own is None else own[1])


def test_the_plan_is_the_one_the_rule_acts_on(dual):
    assert dual.policy[KEPT] == "t59" and dual.targets["t59"] == TARGET
    assert dual.policy[TARGET] == "t33"


@settings(max_examples=200, deadline=None)
@given(fx=st.floats(0.0, 1.0), fy=st.floats(0.0, 1.0), fa=st.floats(0.0, 1.0))
def test_the_loss_follows_the_target_exactly_where_its_command_opens_it(dual, setup,
                                                                       controller, fx, fy,
                                                                       fa):
    t = dual.entries[KEPT].table
    q = tuple(float(v) for v in t.lo + np.array([fx, fy, fa]) * (t.hi - t.lo))
    got, counted = _decide(controller, KEPT, q)
    if _opens(dual, setup.analysis.model, controller, q):
        own, _ = _decide(controller, TARGET, q)
        assert counted == 1 and got == own and got.transition == "t33"
    else:
        assert counted == 0 and got.transition == "t59"


def test_without_a_contact_model_the_rule_is_off(dual):
    from runtime.executor import table_controller
    ctl = table_controller(dual, 1500.0)
    t = dual.entries[KEPT].table
    for f in np.linspace(0.05, 0.95, 7):
        q = tuple(float(v) for v in t.lo + f * (t.hi - t.lo))
        assert ctl.decide(Observation(KEPT, q, 0.0)).transition in ("t59", None)
    assert ctl.events.get("loss_ahead", 0) == 0


def _times(dual, seeds):
    out = []
    for seed in seeds:
        cfg = RunConfig(speed=1500.0, seed=seed, latency=LatencyConfig(fixed=2e-5),
                        monitor=MonitorConfig(kind="contact"), record=False)
        r = run_insertion(dual, cfg)
        out.append((r.success, r.time_s, r.events.get("loss_ahead", 0)))
    return out


def test_the_dual_peg_rights_its_leg_instead_of_pushing_it_across_the_hole(dual,
                                                                          monkeypatch):
    seeds = range(8)
    on = _times(dual, seeds)
    monkeypatch.setattr(LossAhead, "_loss_ahead", lambda self, marking, route, q: None)
    off = _times(dual, seeds)
    assert all(s for s, _, _ in on) and all(s for s, _, _ in off)
    assert all(n > 0 for _, _, n in on) and not any(n for _, _, n in off)
    saved = statistics.median(t for _, t, _ in off) - statistics.median(t for _, t, _ in on)
    assert saved > 0.008, saved
