"""The predicted force of a landing (compiler/synthesis/impact.py) and the cap built on it.

Three independent checks: the closed-form pseudo-inverses against numpy's SVD, the scalar
(online) force rate against the batched one, and the prediction against a pymunk landing.
"""
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.model.contact import ContactModel
from compiler.synthesis import approach, impact, scalar
from compiler.task.load import load_task
from runtime.world import World

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def single():
    task = load_task(TASKS / "single_peg.yaml")
    return task, ContactModel(task)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([1, 2]), st.booleans())
def test_closed_form_pseudo_inverse_is_numpys(seed, n, dependent):
    """_pinv_psd (sizes 1, 2) equals np.linalg.pinv with the same rcond, full rank or
    nearly rank one, to 1e-12 of the largest entry."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(200, n, 3)) * [1.0, 1.0, 30.0]
    if dependent and n == 2:
        X[:, 1] = X[:, 0] * (1.0 + 1e-6 * rng.normal(size=(200, 1)))
    S = X @ np.swapaxes(X, -1, -2)
    want = np.linalg.pinv(S, rcond=impact.PINV_RCOND)
    got = impact._pinv_psd(S)
    scale = np.abs(want).max((1, 2), keepdims=True) + 1e-300
    assert np.max(np.abs(got - want) / scale) < 1e-12


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 2))
def test_scalar_force_rate_equals_the_batch(seed, kept):
    """force_rate_one (plain floats, the online path) against force_rate (numpy), with
    0-2 kept contacts: 1e-9 relative."""
    task = load_task(TASKS / "single_peg.yaml")
    imp = impact.impedance(task)
    rng = np.random.default_rng(seed)
    rows = [tuple(rng.normal(size=3) * [1.0, 1.0, 30.0]) for _ in range(kept + 1)]
    u = tuple(rng.normal(size=3) * [1.0, 1.0, 0.03])
    alpha = float(rng.uniform(-1.0, 1.0))
    one = impact.force_rate_one(imp, rows, u, alpha)
    batch = impact._force_rate_numpy(imp, rows, u, alpha)
    assert one == pytest.approx(batch, rel=1e-9, abs=1e-12)


def test_a_point_landing_is_momentum_plus_wrist():
    """One row through the centre of gravity, the command along it: kappa = m / tau + c +
    k T per mm/s (the part's momentum, the wrist's damping and its spring over T)."""
    task = load_task(TASKS / "single_peg.yaml")
    imp = impact.impedance(task)._replace(cog=(0.0, 0.0))
    row = [(0.0, 1.0, 0.0)]                     # closing along y, no moment about the cog
    got = impact.force_rate_one(imp, row, (0.0, 1.0, 0.0), 0.0)
    want = (imp.m / impact.IMPACT_WINDOW + imp.c + imp.k * imp.reaction) * 1e-3
    assert got == pytest.approx(want, rel=1e-12)


def test_a_landing_whose_motion_a_kept_contact_already_blocks_meets_no_force():
    """The landing row equal to the kept one: nothing new stops, kappa 0."""
    task = load_task(TASKS / "single_peg.yaml")
    imp = impact.impedance(task)
    a = (0.3, 0.9, 12.0)
    assert impact.force_rate_one(imp, [a, a], (0.2, 0.5, 0.01), 0.2) == 0.0


@pytest.mark.parametrize("tilt_deg", [10.0, 15.0])
def test_the_predicted_landing_force_matches_pymunk(single, tilt_deg):
    """The single peg falls corner-first onto its top surface at 100-400 mm/s and the robot
    keeps its command for the reaction time: the simulated peak (1 ms mean) is within 25 %
    of kappa V and above 0.9 kappa V (the model leaves out friction and the rotation that
    follows the landing)."""
    task, model = single
    imp = impact.impedance(task)
    top = 51.2807144
    a = math.radians(tilt_deg)
    q0 = (45.0, top - (30.0 * math.cos(a) + 10.0 * math.sin(a)) - 4.0, a)
    for V in (100.0, 400.0):
        w = World(task, seed=0)
        w.reset(q0)
        w.command((0.0, V, 0.0))
        w.body.velocity = (0.0, V)             # already moving with the robot: no lag
        t_hit = q_hit = None
        while w.t < 0.5:
            w.step(2e-5)
            if t_hit is None and "b-5" in w.truth():
                t_hit, q_hit = w.t, w.q
            if t_hit is not None and w.t >= t_hit + task.reaction_time:
                w.command((0.0, 0.0, 0.0))
            if t_hit is not None and w.t >= t_hit + 0.03:
                break
        assert t_hit is not None
        _, g = model.segment_gradients(np.array([q_hit]), which=[model.index["b-5"]])
        kappa = impact.force_rate_one(imp, [tuple(-g[0, 0])], (0.0, 1.0, 0.0), q_hit[2])
        ratio = w.peak_force / (kappa * V)
        assert 0.9 < ratio < 1.25, (V, w.peak_force, kappa * V)


def test_the_force_bound_only_lowers_the_cap_and_scalar_equals_batch(single):
    """With the bound on (the single peg's task file), the cap is at most the closing-speed
    cap, lower somewhere, and cap_one (online) equals speed_cap (tables) to 1e-9."""
    task, model = single
    assert task.force_bound
    rng = np.random.default_rng(12)
    lo = np.array([r[0] for r in task.region])
    hi = np.array([r[1] for r in task.region])
    Q = rng.uniform(lo, hi, (3000, 3))
    U = rng.normal(size=(3000, 3)) * [1.0, 1.0, 1.0 / task.lever]
    U /= np.linalg.norm(U * [1.0, 1.0, task.lever], axis=1, keepdims=True)
    for marking in (frozenset(), frozenset({"2-h"}), frozenset({"1-e", "b-5"})):
        plain = approach.speed_cap(model, marking, Q, U, task.touch_speed, task.brake_time,
                                   force=False)
        capped = approach.speed_cap(model, marking, Q, U, task.touch_speed, task.brake_time)
        assert np.all(capped <= plain)
        assert np.mean(capped < 0.99 * plain) > 0.01
        geom = scalar.geometry(model)
        for k in range(0, 3000, 37):
            one = scalar.cap_one(geom, marking, tuple(Q[k]), tuple(U[k]), task.touch_speed,
                                 task.brake_time)
            assert one == pytest.approx(capped[k], rel=1e-9)


def test_a_speed_ceiling_gives_the_same_speed(single):
    """cap_one(..., ceiling=c) is min(cap_one(...), c) exactly: the online controllers
    pass their commanded speed to skip the pairs too far to matter, and must lose nothing."""
    task, model = single
    geom = scalar.geometry(model)
    rng = np.random.default_rng(5)
    lo = np.array([r[0] for r in task.region])
    hi = np.array([r[1] for r in task.region])
    for marking in (frozenset(), frozenset({"2-h"}), frozenset({"1-e", "b-5"})):
        for _ in range(200):
            q = tuple(rng.uniform(lo, hi))
            u = rng.normal(size=3) * [1.0, 1.0, 1.0 / task.lever]
            u = tuple(u / np.linalg.norm(u * [1.0, 1.0, task.lever]))
            ceiling = float(rng.choice([100.0, 370.0, 1500.0, 4000.0]))
            free = scalar.cap_one(geom, marking, q, u, task.touch_speed, task.brake_time)
            got = scalar.cap_one(geom, marking, q, u, task.touch_speed, task.brake_time,
                                 ceiling=ceiling)
            assert got == min(free, ceiling)


def test_the_force_bound_is_off_unless_the_task_asks():
    task = load_task(TASKS / "dual_peg.yaml")
    assert not task.force_bound and task.reaction_time == pytest.approx(0.003)
    assert task.wrist.stiffness == pytest.approx(5.0) and task.wrist.damping_ratio == 0.7
