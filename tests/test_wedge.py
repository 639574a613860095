"""The wedging law (compiler/synthesis/wedge.py), checked four independent ways.

- Its frictionless limit is impact.force_rate's split, to 1e-9.
- Its static wedge test (a null vector of the contact wrenches) agrees with a linear
  program over the friction cones (scipy's HiGHS), and on the friction fit's two-point
  contacts with the cone geometry of the contact points and normals in plain trigonometry,
  whose boundary depth is Whitney's mu D to within the tilt's few per cent.
- Its sliding split matches pymunk's normal forces within 5 % where the frictionless split
  is 7-60 % off, and the cap built on it keeps a simulated landing below the damage force,
  where a landing the law calls a wedge damages the part at a fraction of the touch speed.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from compiler.model.contact import ContactModel
from compiler.synthesis import approach, impact, wedge, wedge_scalar
from compiler.task.load import load_task
from runtime.world import World

from _two_point import HOLE, KEPT, LANDING, LENGTH, PIN, TOP, rows, two_point

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def fit():
    """The friction fit (mu = 0.5), its model and its geometry in mm."""
    task = load_task(TASKS / "friction_fit_in.yaml")
    model = ContactModel(task)
    return task, model


def test_contact_rows_are_the_segment_gradients(fit):
    """A from the closing geometry is minus the segment-distance gradient, exactly."""
    task, model = fit
    q, _ = two_point(model, 8.0)
    A, _ = rows(model, q)
    g = model.segment_gradients(q[None], which=[model.index[KEPT], model.index[LANDING]])[1]
    assert np.array_equal(A, -g[0])


def _random_instances(name, seed, n):
    """(imp, Q, A, T, U): one random pair of the task's contact pairs, its closing and slip
    rows at n random configurations of the region, and n random commands."""
    task = load_task(TASKS / f"{name}.yaml")
    model = ContactModel(task)
    rng = np.random.default_rng(seed)
    lo = np.array([r[0] for r in task.region])
    hi = np.array([r[1] for r in task.region])
    Q = rng.uniform(lo, hi, (n, 3))
    pairs = rng.choice(len(model.labels), 2, replace=False)
    A, T = (np.swapaxes(r, 0, 1) for r in
            wedge.contact_rows(model.closing_geometry(Q, which=list(pairs))))
    U = rng.normal(size=(n, 3)) * [1.0, 1.0, 0.03]
    return impact.impedance(task), Q, A, T, U


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_frictionless_limit_is_impact_force_rate(seed):
    """mu -> 0: the two-point law is impact.force_rate's split, to 1e-9 relative, on the
    single peg's real contact rows at random configurations and commands, wherever that
    split is well posed."""
    imp, Q, A, T, U = _random_instances("single_peg", seed, 200)
    Minv = impact.inverse_mass(imp, Q[:, 2])
    got, _ = wedge.two_point_force_rate(imp, A, T, U, Minv, 1e-13)
    want = impact.force_rate(imp, A, U, Minv)
    # where the rows are near dependence force_rate drops the smaller eigenvalue (its
    # PINV_RCOND), which friction needs no more: compared where the split is well posed
    posed = wedge._well_posed(A @ Minv @ np.swapaxes(A, -1, -2))
    assume(posed.sum() > 20)
    assert np.allclose(got[posed], want[posed], rtol=1e-9, atol=1e-12)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.integers(0, 10_000), st.sampled_from(["friction_fit_in", "single_peg"]),
       st.floats(0.05, 0.8))
def test_the_scalar_law_is_the_batch_law(seed, name, mu):
    """two_point_force_rate_one (plain floats, the online cap) against two_point_force_rate
    (numpy, the tables) on real contact rows at random configurations and commands, every
    regime: 1e-7 relative, and inf exactly where the batch says wedge.

    1e-7, not 1e-9: an ill-conditioned instance lost digits (single_peg, seed 444, mu 0.5:
    2.9e-9 in a random CI run). Derandomized. Over 320,000 instances (both tasks, seeds
    0-399, mu 0.05, 0.3, 0.5, 0.8) all agree within 1e-9 but friction_fit_in seed 141
    instance 99, at 1.4e-8 (test_nearly_opposite_walls)."""
    imp, Q, A, T, U = _random_instances(name, seed, 100)
    batch, regime = wedge.two_point_force_rate(imp, A, T, U, impact.inverse_mass(imp, Q[:, 2]), mu)
    for e in range(100):
        one = wedge_scalar.two_point_force_rate_one(
            imp, [tuple(a) for a in A[e]], [tuple(t) for t in T[e]], tuple(U[e]), Q[e, 2], mu)
        assert math.isinf(one) == (regime[e] == wedge.WEDGE)
        if not math.isinf(one):
            assert one == pytest.approx(batch[e], rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("mu", [0.05, 0.3, 0.5, 0.8])
def test_nearly_opposite_walls(mu):
    """The friction fit's two side walls, kept and landing (normals antiparallel to 4e-4,
    S = A M^-1 A^T near singular): the squeeze between them is the slide law's, about 170
    N per mm/s, online as in the tables. Before the slip's threshold was taken relative to
    the terms that cancel in it, rounding put the scalar's slip (1e-5) above it and the
    batch's (1e-6) below, and the online cap read a frictionless 0.0025 N per mm/s."""
    imp, Q, A, T, U = _random_instances("friction_fit_in", 141, 100)
    e = 99
    assert abs(A[e, 0] @ A[e, 1]) / np.linalg.norm(A[e, 0]) / np.linalg.norm(A[e, 1]) > 0.9999
    batch, regime = wedge.two_point_force_rate(imp, A, T, U, impact.inverse_mass(imp, Q[:, 2]), mu)
    one = wedge_scalar.two_point_force_rate_one(
        imp, [tuple(a) for a in A[e]], [tuple(t) for t in T[e]], tuple(U[e]), Q[e, 2], mu)
    assert regime[e] == wedge.SLIDE
    assert batch[e] > 100.0
    assert one == pytest.approx(batch[e], rel=1e-7)


def _lp_wedge(A, T, mu):
    """A nonzero lam >= 0 (sum 1) and |f_i| <= mu lam_i with A^T lam + T^T f = 0?"""
    B = np.column_stack([A[0], A[1], T[0], T[1]])             # x = (lam0, lam1, f0, f1)
    A_eq = np.vstack([B, [1.0, 1.0, 0.0, 0.0]])
    b_eq = np.array([0.0, 0.0, 0.0, 1.0])
    A_ub = np.array([[-mu, 0, 1, 0], [-mu, 0, -1, 0], [0, -mu, 0, 1], [0, -mu, 0, -1]], float)
    res = linprog(np.zeros(4), A_ub=A_ub, b_ub=np.zeros(4), A_eq=A_eq, b_eq=b_eq,
                  bounds=[(0, None), (0, None), (None, None), (None, None)], method="highs")
    return res.status == 0


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 100_000), st.floats(0.05, 1.0))
def test_static_wedge_agrees_with_a_linear_program(seed, mu):
    """Two contacts at random points with random normals: the closed-form test and the LP
    over the friction cones agree wherever the answer does not change within 1e-4 of mu."""
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(2, 2)) * 20.0
    ang = rng.uniform(0, 2 * np.pi, 2)
    m = np.column_stack([np.cos(ang), np.sin(ang)])
    A = np.column_stack([m, r[:, 0] * m[:, 1] - r[:, 1] * m[:, 0]])
    T = np.column_stack([-m[:, 1], m[:, 0], r[:, 0] * m[:, 0] + r[:, 1] * m[:, 1]])
    near = [bool(wedge.static_wedge(A[None], T[None], mu * f)[0]) for f in (1 - 1e-4, 1 + 1e-4)]
    assume(near[0] == near[1])
    assert bool(wedge.static_wedge(A[None], T[None], mu)[0]) == _lp_wedge(A, T, mu)


def _cone_geometry_wedge(q, mu):
    """Whitney's two-point wedge from the contact points and normals in trigonometry: the
    line from c (on the left wall) to corner 1 lies in both friction cones."""
    x, y, a = q
    c, s = math.cos(a), math.sin(a)
    p_c = np.array([x + c * (-PIN / 2) - s * LENGTH, y + s * (-PIN / 2) + c * LENGTH])
    p_1 = np.array([HOLE / 2, TOP])
    d = (p_1 - p_c) / np.linalg.norm(p_1 - p_c)
    n_wall = np.array([1.0, 0.0])                    # the left wall pushes the pin right
    n_side = -np.array([c, s])                       # corner 1 pushes the pin's side e in
    half = math.atan(mu)
    return (math.acos(np.clip(d @ n_wall, -1, 1)) <= half
            and math.acos(np.clip(-d @ n_side, -1, 1)) <= half)


@settings(max_examples=60, deadline=None)
@given(st.floats(4.5, 20.0), st.floats(0.1, 0.8))
def test_the_friction_fit_wedges_as_its_cone_geometry_says(fit, depth, mu):
    task, model = fit
    q, _ = two_point(model, depth)
    A, T = rows(model, q)
    near = [_cone_geometry_wedge(q, mu * f) for f in (1 - 1e-3, 1 + 1e-3)]
    assume(near[0] == near[1])
    assert bool(wedge.static_wedge(A[None], T[None], mu)[0]) == near[0]


def test_the_wedge_boundary_is_whitneys_mu_times_width(fit):
    """The deepest wedged two-point contact at mu = 0.5 is mu D = 6.35 mm to within the
    small-angle terms Whitney's condition leaves out (the pin is tilted 4-5 deg there)."""
    task, model = fit
    lo, hi = 4.5, 12.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        A, T = rows(model, two_point(model, mid)[0])
        lo, hi = (mid, hi) if wedge.static_wedge(A[None], T[None], 0.5)[0] else (lo, mid)
    assert abs(lo - 0.5 * PIN) < 0.1 * 0.5 * PIN, lo


@pytest.mark.parametrize("depth", [6.5, 8.0, 12.0, 16.0])
def test_the_sliding_split_is_pymunks(fit, depth):
    """The pin pushed down in two-point contact (50 mm/s, 40 ms): at every step from 10 ms
    on, the law's split of the wrist's wrench between the two contacts is within 5 % of
    pymunk's normal forces (median over the steps); the frictionless split is not."""
    task, model = fit
    imp = impact.impedance(task)
    q, _ = two_point(model, depth)
    w = World(task, seed=0)
    w.reset(tuple(q))
    w.command((0.0, 50.0, 0.0))
    w.body.velocity = (0.0, 50.0)
    law, plain = [], []
    while w.t < 0.04:
        w.step(1e-3)
        forces = w.sense().contact_forces
        if w.t < 0.01 or set(forces) != {KEPT, LANDING}:
            continue
        F = np.array(w._wrist_wrench())
        A, T = rows(model, w.q)
        Minv = impact.inverse_mass(imp, np.array([w.q[2]]))
        lam, slides = wedge.hold_forces(A[None], T[None], Minv, F[None], task.friction)
        assert slides[0]
        S = A @ Minv[0] @ A.T
        measured = np.array([forces[KEPT], forces[LANDING]])
        law.append(measured / (lam[0] * 1e-3))
        plain.append(measured / (np.linalg.solve(S, A @ Minv[0] @ F) * 1e-3))
    assert len(law) >= 20
    assert np.all(np.abs(np.median(law, 0) - 1.0) < 0.05), np.median(law, 0)
    if depth <= 8.0:
        assert np.all(np.abs(np.median(plain, 0) - 1.0) > 0.2), np.median(plain, 0)


def _land(task, model, q_contact, speed):
    """Drive the pin down at `speed` from 0.3 mm before c reaches the wall, keeping 1-e,
    the robot stopping a reaction time after the landing: (peak force N, moved mm)."""
    imp = impact.impedance(task)
    A, _ = rows(model, q_contact)
    Minv = impact.inverse_mass(imp, np.array([q_contact[2]]))[0]
    u = np.array([0.0, 1.0, 0.0])
    qb = u - Minv @ A[0] * (A[0] @ u) / (A[0] @ Minv @ A[0])
    q0 = model.project(frozenset({KEPT}), (q_contact - qb / (A[1] @ qb) * 0.3)[None])[0]
    w = World(task, seed=0)
    w.reset(tuple(q0))
    w.command((0.0, speed, 0.0))
    w.body.velocity = (0.0, speed)
    t_hit = y_hit = None
    while w.t < 0.2:
        w.step(2e-5)
        if t_hit is None and LANDING in w.truth():
            t_hit, y_hit = w.t, w.q[1]
        if t_hit is not None and w.t >= t_hit + task.reaction_time:
            w.command((0.0, 0.0, 0.0))
        if t_hit is not None and w.t > t_hit + 0.03:
            break
    assert t_hit is not None
    return w.peak_force, w.q[1] - y_hit


def _law(task, model, q):
    imp = impact.impedance(task)
    A, T = rows(model, q)
    Minv = impact.inverse_mass(imp, np.array([q[2]]))
    k, regime = wedge.two_point_force_rate(imp, A[None], T[None],
                                           np.array([[0.0, 1.0, 0.0]]), Minv, task.friction)
    return float(k[0]), int(regime[0])


def test_a_landing_into_the_wedge_is_capped_to_zero_and_damages_at_speed(fit):
    """4.5 mm deep (Whitney: wedged below 6.35): the law says wedge, so the force bound
    caps the approach to zero at contact. In pymunk, landing there at 100 mm/s (a fifth of
    the touch speed the closing-speed cap allows) stops the pin dead above the damage
    force; the frictionless split predicted under 1 N."""
    task, model = fit
    q, _ = two_point(model, 4.5)
    kappa, regime = _law(task, model, q)
    assert regime == wedge.WEDGE and kappa == math.inf
    imp = impact.impedance(task)
    bound = impact.force_bound(imp, np.array([kappa]), np.array([0.0]), np.array([1.0]),
                               task.brake_time)
    assert bound[0] == 0.0
    assert task.touch_speed > 400.0
    peak, moved = _land(task, model, q, 100.0)
    assert peak > task.damage_force and moved < 0.1, (peak, moved)


@pytest.mark.parametrize("depth", [6.5, 8.0, 12.0])
def test_at_the_capped_speed_a_two_point_landing_stays_below_the_damage_force(fit, depth):
    """Beyond the wedge (stick at 6.5 mm, slide deeper): landing at the speed the force
    bound allows at contact, limit / kappa (capped at 1 m/s), the simulated peak stays below
    the damage force, and below twice the law's prediction of it."""
    task, model = fit
    q, _ = two_point(model, depth)
    kappa, regime = _law(task, model, q)
    assert regime in (wedge.STICK, wedge.SLIDE)
    imp = impact.impedance(task)
    speed = min(imp.limit / kappa, 1000.0)
    peak, _ = _land(task, model, q, speed)
    assert peak < task.damage_force, (speed, peak)
    assert peak < 2.0 * kappa * speed, (speed, peak, kappa * speed)


def test_the_cap_is_zero_at_contact_exactly_where_the_landing_wedges(fit):
    """speed_cap with the force bound, from {1-e} onto c-7 on the friction fit's
    two-point contacts: zero at the wedged depths, positive beyond."""
    task, model = fit
    task = dataclasses.replace(task, force_bound=True)
    model = ContactModel(task)
    imp = impact.impedance(task)
    for depth, wedged in ((4.5, True), (5.5, True), (7.5, False), (12.0, False)):
        q, _ = two_point(model, depth)
        A, _ = rows(model, q)
        Minv = impact.inverse_mass(imp, np.array([q[2]]))[0]
        u = np.array([0.0, 1.0, 0.0])       # down, less what the kept contact blocks
        u = u - Minv @ A[0] * (A[0] @ u) / (A[0] @ Minv @ A[0])
        cap = approach.speed_cap(model, frozenset({KEPT}), q[None], u[None], task.touch_speed,
                                 task.brake_time, pairs=[KEPT, LANDING])
        assert (cap[0] < 1e-3) == wedged, (depth, cap)
