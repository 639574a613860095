"""The scalar single-instance geometry (compiler/synthesis/scalar.py) against the vectorised
path it replaces for N = 1, on both tasks' nets and regions.

Tolerances (stated here, used below):
  geometry (rows A and G, segment distances and gradients, the tangent projector and press
  direction, the posture target, the projection onto a state's manifold): within
  GEOM = 1e-12 relative to the quantity's scale (max(1, its largest magnitude)); keep_rows'
  projected, renormalised rows within KEPT = 1e-11, or ROUND = 1e-14 (some 50 ulps of a
  unit row) over the projected row's length where that is larger (the renormalisation
  divides its rounding by it);
  guard decisions: the same rows set aside (equal booleans);
  approach-speed cap: within CAP = 1e-9 relative (both infinite, or both finite);
  synthesize(solver="exact") through the scalar path against synthesize_batch: the same
  dropped set and feasibility, u within 1e-9, t within 1e-9.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from compiler.synthesis import scalar
from compiler.synthesis.approach import speed_cap
from compiler.synthesis.controls import rows_and_segments
from compiler.synthesis.guard import not_first
from compiler.synthesis.keep import keep_rows, keeping_contacts, tangent
from compiler.synthesis.posture import posture_target

GEOM = 1e-12
KEPT = 1e-11
ROUND = 1e-14
CAP = 1e-9
TASKS = ("dual_peg", "single_peg")


@functools.lru_cache(maxsize=None)
def _task(name):
    from compiler.model.analysis import analyse
    from compiler.synthesis.controls import discrete_control
    from compiler.task.load import load_task
    task = load_task(Path(__file__).resolve().parents[1] / "tasks" / f"{name}.yaml")
    an = analyse(task)
    jobs = [(discrete_control(an.net, mk, tr), an.space.samples[mk]) for mk in an.net.markings
            if len(an.space.samples.get(mk, ())) for tr in an.net.place_enabled(mk)]
    pairs = sorted(set().union(*an.space.markings))
    return task, an, jobs, frozenset(an.graph.nodes), pairs


def _close(a, b, tol=GEOM):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    fin = ~np.isnan(b)
    scale = max(1.0, float(np.abs(b[fin]).max(initial=0.0)))
    np.testing.assert_allclose(a[fin], b[fin], rtol=0, atol=tol * scale)


def _jittered(Q, k, jitter):
    return Q[k % len(Q)] + np.array(jitter) * [2.0, 2.0, np.radians(2.0)]


def _check_geometry(task, an, control, q, u, qd, pairs):
    model, lever = an.model, task.lever
    geom = scalar.geometry(model)
    plan, _ = geom.plan(control, frozenset())
    kc = keeping_contacts(control)
    Q = q[None]
    qt = tuple(q.tolist())
    # rows of the kept-contact control (17)-(19), with the segment distances
    A, G, seg = rows_and_segments(model, kc, Q, lever)
    A1, G1, seg1 = scalar.rows_one(geom, plan, qt, lever)
    _close(A1, A[0])
    _close(G1, G[0])
    if seg is not None:
        _close(seg1[0], seg[0][0])
        _close(seg1[1], seg[1][0])
    # the kept contacts' tangent projector and press direction
    P, inward = tangent(model, control, Q, lever)
    P1, in1 = scalar.tangent_one(geom, plan, qt, lever)
    assert (P is None) == (P1 is None)
    if P is not None:
        _close(P1, P[0])
        _close(in1, inward[0])
    # keep_rows: the projected, renormalised rows
    _, _, Gk, _, _, _ = keep_rows(model, control, Q, lever, "segment")
    _, Gk1, _, _, _ = scalar.keep_rows_one(geom, plan, qt, lever)
    # renormalised after projection: a row nearly along the kept normals keeps a short
    # tangent part, whose rounding the renormalisation divides by its length (1.0e-10
    # measured at single_peg job 178 after tests/test_cap_time.py, a row 2.1e-6 long; the
    # sample differs in the last bits with the test order, ContactModel.project's batch):
    # KEPT, or ROUND over the projected row's length where that is larger
    if P is not None and len(Gk1):
        length = np.linalg.norm(np.einsum("ij,mj->mi", P[0], G[0]), axis=-1)
        for row, (got, want) in enumerate(zip(np.atleast_2d(Gk1), Gk[0])):
            _close(got, want, tol=max(KEPT, ROUND / max(float(length[row]), 1e-300)))
    else:
        _close(Gk1, Gk[0], tol=KEPT)
    # the guard on a command u
    late = not_first(model, kc, Q, lever, u[None], seg)
    assert scalar.not_first_one(geom, plan, qt, lever, tuple(u.tolist()), seg1) == \
        late[0].tolist()
    # the posture target
    c = posture_target(u[None], Q, task.goal_pose[2], P)
    _close(scalar.posture_target_one(tuple(u.tolist()), q[2], float(task.goal_pose[2]),
                                     P1), c[0])
    # the approach-speed cap, for the compiler's pair set and for every pair
    for prs in (pairs, None):
        ref = speed_cap(model, control.marking, Q, qd[None], task.touch_speed,
                        task.brake_time, prs)[0]
        got = scalar.speed_cap(model, control.marking, Q, qd[None], task.touch_speed,
                               task.brake_time, prs)[0]
        if np.isinf(ref):
            assert np.isinf(got)
        else:
            assert got == pytest.approx(ref, rel=CAP)
    # the projection onto the state's contact manifold
    if control.marking:
        _close(scalar.project(model, control.marking, q),
               model.project(control.marking, Q)[0])


@pytest.mark.parametrize("name", TASKS)
def test_every_control_of_the_net(name):
    """Every (marking, transition) control of the task's net at three jittered samples."""
    task, an, jobs, _, pairs = _task(name)
    rng = np.random.default_rng(3)
    for control, Q in jobs:
        for _ in range(3):
            q = _jittered(Q, int(rng.integers(len(Q))), rng.uniform(-1, 1, 3))
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            qd = np.array([u[0], u[1], u[2] / task.lever])
            _check_geometry(task, an, control, q, u, qd, pairs)


cases = dict(name=st.sampled_from(TASKS), job=st.integers(0, 10_000),
             sample=st.integers(0, 10_000), jitter=st.tuples(*[st.floats(-1, 1)] * 3),
             u=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(**cases)
def test_geometry_at_random_configurations(name, job, sample, jitter, u):
    task, an, jobs, _, pairs = _task(name)
    control, Q = jobs[job % len(jobs)]
    u = np.array(u) / np.linalg.norm(u)
    _check_geometry(task, an, control, _jittered(Q, sample, jitter), u,
                    np.array([u[0], u[1], u[2] / task.lever]), pairs)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(name=st.sampled_from(TASKS), job=st.integers(0, 10_000), sample=st.integers(0, 10_000),
       jitter=st.tuples(*[st.floats(-1, 1)] * 3),
       objective=st.sampled_from(["posture", "maxmin"]))
# two equal rows (2-f and c-8, corner on corner) made four rows in a plane pass the batch
# relaxation's tetrahedron test: a false conflict, and t3 dropped besides t10
@example(name="single_peg", job=1, sample=434, jitter=(0.0, 0.0, -0.25), objective="maxmin")
def test_scalar_pipeline_makes_the_batch_decision(name, job, sample, jitter, objective):
    """synthesize(solver="exact") and online(solver="exact") -- the scalar path -- against
    synthesize_batch: same dropped set and feasibility, u and t within 1e-9; and the cap of
    the command within CAP."""
    from compiler.synthesis.pipeline import online, synthesize, synthesize_batch
    task, an, jobs, rec, pairs = _task(name)
    control, Q = jobs[job % len(jobs)]
    q = _jittered(Q, sample, jitter)
    kw = dict(objective=objective, guard=objective == "posture")
    b = synthesize_batch(an.model, control, q[None], task.lever, recoverable=rec, **kw)
    names = tuple(r.transition for r, d in zip(b.rows, b.dropped[0]) if d)
    ex = synthesize(an.model, control, q, task.lever, solver="exact", recoverable=rec, **kw)
    on = online(an.model, task.lever, "exact", recoverable=rec, **kw)(control, q)
    for r in (ex, on):
        assert r.dropped == names and r.feasible == bool(b.feasible[0])
        np.testing.assert_allclose(r.u, b.u[0], atol=1e-9)
        np.testing.assert_allclose(r.qdot, b.qdot[0], atol=1e-9)
        assert r.t == pytest.approx(float(b.t[0]), abs=1e-9)
        assert r.control.rows == b.rows
    ref = speed_cap(an.model, control.marking, q[None], b.qdot, task.touch_speed,
                    task.brake_time, pairs)[0]
    got = scalar.speed_cap(an.model, control.marking, q[None], ex.qdot[None],
                           task.touch_speed, task.brake_time, pairs)[0]
    assert (np.isinf(ref) and np.isinf(got)) or got == pytest.approx(ref, rel=CAP)


def test_two_normals_projector_ranks():
    """_proj_two against keep.tangent's SVD rank rule: parallel, antiparallel, nearly
    parallel and zero normals."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        n1 = rng.normal(size=3)
        n1 /= np.linalg.norm(n1)
        kind = rng.integers(4)
        if kind == 0:
            n2 = n1 * rng.choice([-1.0, 1.0])
        elif kind == 1:
            n2 = n1 + rng.normal(size=3) * 10.0 ** rng.uniform(-14, -3)
            n2 /= np.linalg.norm(n2)
        elif kind == 2:
            n2 = np.zeros(3)
        else:
            n2 = rng.normal(size=3)
            n2 /= np.linalg.norm(n2)
        N = np.stack([n1, n2])
        _, sv, vt = np.linalg.svd(N, full_matrices=True)
        r = int((sv > 1e-9).sum())
        ref = np.eye(3) - vt[:r].T @ vt[:r]
        got = np.array(scalar._proj_two(tuple(n1), tuple(n2)))
        cond = 1.0 / max(sv[-1], 1e-16) if r == 2 else 1.0
        np.testing.assert_allclose(got, ref, atol=1e-12 * cond)
