"""The aligned entry (compiler/plan/entry.py, runtime/entry.py): where the planner takes it,
that its first contacts are the guarded moves' own, and that the tight fit and the
friction-0.5 fit insert with it at every gallery speed without a contact force."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.model.contact import ContactModel
from compiler.plan.entry import ENTRY, entry_outcome, entry_spec, first_contacts_along
from compiler.plan.guarded import first_contacts
from compiler.task.load import load_task
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def tight():
    task = load_task(TASKS / "tight_peg.yaml")
    return task, ContactModel(task)


def test_the_tight_peg_entry_meets_the_goal_contacts_from_every_entry_pose(tight):
    """Centred over the 20.04 mm hole at the goal's orientation, within the align move's
    tolerance (half the 0.02 mm clearance), the straight insertion touches nothing before
    the bottom: every one of the 48 entry poses meets goal contacts first."""
    task, model = tight
    spec = entry_spec(task)
    assert spec.axis == 1 and spec.clearance == pytest.approx(0.02, abs=1e-9)
    assert spec.tol == pytest.approx(0.01, abs=1e-12)
    first, p, where = entry_outcome(model, spec)
    assert first <= task.goal_marking and p == 1.0
    assert np.all(np.abs(where[:, 1] - task.goal_pose[1]) < 0.05)      # at the bottom


def test_a_calibration_box_wider_than_the_clearance_keeps_the_contact_route():
    """The single peg's fixture is known to +-2 mm against a 1 mm clearance per side: most
    entry poses land on the mouth, and the plan is the paper's contact route."""
    task = load_task(TASKS / "single_peg.yaml")
    spec = entry_spec(task)
    first, p, _ = entry_outcome(ContactModel(task), spec)
    assert not first <= task.goal_marking or p < 0.5


@settings(max_examples=25, deadline=None)
@given(st.floats(3.0, 7.0), st.sampled_from([-1.0, 1.0]), st.floats(-0.05, 0.05),
       st.floats(-0.3, 0.3))
def test_the_marched_straight_move_meets_what_the_guarded_move_meets(off, side, da, tilt):
    """first_contacts_along (a march in 0.05 mm steps and a bisection) against the guarded
    moves' conservative advance (guarded.first_contacts) on the chamfered peg, for moves
    that land on the chamfer or the top beside the hole (inside a channel the advance
    crawls at the clearance and gives up, which is why the march exists): the same first
    marking, and the same configuration to 1e-4 mm."""
    dx = side * off
    task = load_task(TASKS / "chamfered_peg.yaml")
    model = ContactModel(task)
    start = np.array(task.goal_pose, float)
    start[1] = task.initial_pose[1] - 5.0        # 5 mm above the start's contact (y down)
    start += (dx, 0.0, da)
    d = np.array([tilt, 1.0, 0.0])
    d /= np.linalg.norm(d)
    delta = d * 1.2 * (task.goal_pose[1] - start[1])
    qa, ma = first_contacts_along(model, start[None], delta)
    qg, mg, _ = first_contacts(model, start[None], d[None], task.lever)
    assert len(ma) == len(mg) == 1
    assert ma[0] == mg[0]
    assert np.max(np.abs(qa[0] - qg[0])) < 1e-4


@pytest.mark.parametrize("name", ["tight_peg", "friction_fit_in"])
def test_the_entry_inserts_the_tight_and_the_friction_fit_at_every_speed(compiled_table, name):
    """The tight peg (0.02 mm per side, chamferless) wedged at 37 and 150 cm/s along its
    contact route (0 of 30, 86-177 N); the friction-0.5 fit in inches failed 13 of 30 at
    150 cm/s. With the entry both insert at 10, 37 and 150 cm/s from drawn starts, and
    nothing touches before the bottom (peak force below 1 N, limit 50 N and 11.2 lbf)."""
    ts = TableSet.load(compiled_table(name, 8))
    assert ts.policy[frozenset()] == ENTRY and frozenset() in ts.trajectory
    for speed in (100.0, 370.0, 1500.0):
        for seed in (0, 1):
            r = run_insertion(ts, RunConfig(speed=speed, seed=seed,
                                            latency=LatencyConfig(fixed=2e-5)))
            assert r.success, (name, speed, seed, r.cause, r.detail)
            assert r.peak_force_n < 1.0, (name, speed, seed, r.peak_force_n)
            assert r.events.get("entry", 0) > 0


def test_the_planned_lift_off_retreats_and_a_bounce_is_a_lost_contact(compiled_table):
    """After the plan's own loss into no contact ({b-5} -> null, the tight peg lifting off
    the top surface) the move backs off along the axis before it turns, so the turn does not
    drag the part across the surface. A contact lost otherwise (a bounce off {b-9} at the
    bottom) is the executor's lost_contact, as on a plan without the entry."""
    from runtime.executor import Observation, table_controller
    ts = TableSet.load(compiled_table("tight_peg", 8))
    start = frozenset({"b-5"})
    assert ts.targets[ts.policy[start]] == frozenset()
    c = table_controller(ts, speed=370.0)
    q = ts.task.initial_pose
    c.decide(Observation(start, q, 0.0))
    d = c.decide(Observation(frozenset(), q, 0.001))
    assert d.mode == "entry" and c._entry_phase == "retreat"
    assert d.qdot[1] < 0.0 and abs(d.qdot[0]) < 1e-12      # straight up (y is down)
    c = table_controller(ts, speed=370.0)
    bottom = (ts.task.goal_pose[0], ts.task.goal_pose[1] - 0.2, 0.0)
    c.decide(Observation(frozenset({"b-9"}), bottom, 0.0))
    d = c.decide(Observation(frozenset(), bottom, 0.001))
    assert d.mode != "entry" and c.events.get("lost_contact") == 1


def _first_contacts_one_by_one(model, starts, delta, tol=1e-6):
    """first_contacts_along as it was: each move's bisection on its own."""
    from compiler.plan.entry import STEP
    travel = float(np.linalg.norm(delta * [1.0, 1.0, model.task.lever]))
    n = max(int(np.ceil(1.2 * travel / STEP)), 1)
    s = np.linspace(0.0, 1.2, n + 1)
    Q = starts[:, None, :] + s[None, :, None] * delta
    sep = model.separation(Q.reshape(-1, 3)).reshape(len(starts), n + 1)
    out_q, out_m = [], []
    for k in range(len(starts)):
        over = np.flatnonzero(sep[k] <= tol)
        if not len(over) or over[0] == 0:
            continue
        lo, hi = s[over[0] - 1], s[over[0]]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if model.separation((starts[k] + mid * delta)[None])[0] < 0:
                hi = mid
            else:
                lo = mid
        qc = starts[k] + lo * delta
        act = model.active(qc[None], tol_h=10 * tol)[0]
        out_q.append(qc)
        out_m.append(frozenset(model.labels[i] for i in np.flatnonzero(act)))
    return np.array(out_q).reshape(-1, 3), out_m


@pytest.mark.parametrize("name", ["counterbore_peg", "tight_peg"])
def test_the_batched_bisection_is_each_move_alone(name):
    model = ContactModel(load_task(TASKS / f"{name}.yaml"))
    rng = np.random.default_rng(4)
    starts = np.asarray(model.task.initial_pose, float) + rng.normal(
        scale=[0.3, 0.3, 0.01], size=(16, 3))
    delta = np.asarray(model.task.goal_pose, float) - starts[0]
    q, marks = first_contacts_along(model, starts, delta)
    want_q, want_m = _first_contacts_one_by_one(model, starts, delta)
    assert np.array_equal(q, want_q) and marks == want_m
