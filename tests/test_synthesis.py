"""The max-min solver: exact min-norm enumeration against cvxpy + Clarabel, properties,
relaxation.

Tolerances (all stated here, used below):
  |t_exact - t_clarabel| <= 1e-8 everywhere;
  |u_exact - u_clarabel|_inf <= 1e-5 where t >= 1e-3 (the direction is ill-conditioned as
  t -> 0); where t < 1e-3 the exact margin is never below Clarabel's minus 1e-9;
  the exact (t, u) is always feasible: G u >= t - 1e-12, ||u|| <= 1 + 1e-12;
  invariances (rotation, scaling, permutation, dominated rows) hold to ZERO_T = 1e-10
  (below that t is 0 to rounding: the solver may return any value in [0, 1e-10]).
"""
from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.synthesis.controls import DISABLING, ENABLING, ControlRow, DiscreteControl
from compiler.model.petri import Transition
from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.pipeline import solve_rows, synthesize_from_rows
from compiler.synthesis.reference import TIGHT, ClarabelMaxMin
from compiler.synthesis.results import BatchVelocity
from compiler.synthesis.tolerances import ZERO_T

DT = 1e-8
DU = 1e-5
T_WELL = 1e-3
FEAS = 1e-12


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _instances(rng):
    """(label, G (m, 3)) pairs: random and degenerate families, a few thousand in all."""
    out = []
    for _ in range(900):                                   # random unit rows, m = 1..8
        m = int(rng.integers(1, 9))
        out.append(("random", _unit(rng.normal(size=(m, 3)))))
    for _ in range(700):                                   # mostly feasible: rows in a cone
        m = int(rng.integers(2, 9))
        axis = _unit(rng.normal(size=3))
        G = _unit(axis * rng.uniform(0.2, 2.0) + rng.normal(size=(m, 3)))
        out.append(("cone", G))
    for _ in range(250):                                   # duplicate rows
        m = int(rng.integers(2, 6))
        G = _unit(rng.normal(size=3) * 0.8 + rng.normal(size=(m, 3)))
        G = np.concatenate([G, G[rng.integers(0, m, size=int(rng.integers(1, 4)))]])
        out.append(("duplicate", G))
    for _ in range(250):                                   # collinear and antipodal rows
        g = _unit(rng.normal(size=3))
        G = [g, -g] if rng.random() < 0.3 else [g, g]
        G += list(_unit(rng.normal(size=(int(rng.integers(0, 4)), 3)) + 1.5 * g))
        out.append(("collinear", np.array(G)))
    for _ in range(200):                                   # coplanar rows (great circle)
        m = int(rng.integers(2, 8))
        th = rng.uniform(-1.2, 1.2, size=m)
        G = np.stack([np.cos(th), np.sin(th), np.zeros(m)], 1)
        out.append(("coplanar", G @ _rotation(rng)))
    for eps in np.logspace(-9, -2, 200):                   # t near 0: a nearly flat cap
        m = int(rng.integers(3, 9))
        th = np.sort(rng.uniform(0, 2 * np.pi, size=m))
        G = _unit(np.stack([np.cos(th), np.sin(th), np.full(m, eps)], 1))
        out.append(("near-zero", G @ _rotation(rng)))
    for _ in range(200):                                   # optimum at a vertex (short row)
        g0 = _unit(rng.normal(size=3)) * rng.uniform(0.05, 0.5)
        rest = g0 + _unit(rng.normal(size=(int(rng.integers(1, 6)), 3))) * 0.3
        rest = rest + g0 * np.maximum(0, 1.05 - rest @ g0 / (g0 @ g0))[:, None]
        out.append(("vertex", np.concatenate([g0[None], rest])))
    for _ in range(200):                                   # optimum on an edge
        a, b = _unit(rng.normal(size=(2, 3)))
        mid = (a + b) / 2
        far = mid + _unit(rng.normal(size=(int(rng.integers(1, 5)), 3))) * 0.2 + mid * 1.5
        out.append(("edge", np.concatenate([[a, b], far])))
    return out


def _rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _solve_all(G):
    """Pad to a common m with invalid rows so one batched call covers mixed sizes."""
    m = max(len(g) for g in G)
    P = np.zeros((len(G), m, 3))
    V = np.zeros((len(G), m), bool)
    for n, g in enumerate(G):
        P[n, :len(g)] = g
        V[n, :len(g)] = True
    return maxmin_exact(P, V)


def test_differential_against_clarabel():
    rng = np.random.default_rng(20261213)
    cases = _instances(rng)
    t_ex, u_ex = _solve_all([g for _, g in cases])
    solvers = {}
    worst_dt, worst_du, n_well = 0.0, 0.0, 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")            # cvxpy's "may be inaccurate" notes
        for n, (label, G) in enumerate(cases):
            m = len(G)
            solver = solvers.setdefault(m, ClarabelMaxMin(m, **TIGHT))
            t_c, u_c, _ = solver.solve(G)
            # the exact answer is feasible and its margin is its own
            assert np.linalg.norm(u_ex[n]) <= 1 + FEAS
            assert (G @ u_ex[n] >= t_ex[n] - FEAS).all(), (label, n)
            dt = abs(t_ex[n] - t_c)
            worst_dt = max(worst_dt, dt)
            assert dt <= DT, (label, n, t_ex[n], t_c)
            if t_ex[n] >= T_WELL:
                n_well += 1
                du = np.abs(u_ex[n] - u_c).max()
                worst_du = max(worst_du, du)
                assert du <= DU, (label, n, u_ex[n], u_c)
            else:
                assert t_ex[n] >= min(t_c, (G @ u_c).min()) - 1e-9, (label, n)
    assert len(cases) >= 2900 and n_well >= 1000
    print(f"{len(cases)} instances, {n_well} with t >= {T_WELL}: max |dt| {worst_dt:.2e}, "
          f"max |du| {worst_du:.2e}")


def test_infeasible_is_zero_not_negative():
    G = np.array([[[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]]])
    t, u = maxmin_exact(G)
    assert t[0] == 0.0 and (u[0] == 0).all()
    G = _unit(np.random.default_rng(1).normal(size=(500, 8, 3)))      # mostly infeasible
    t, u = maxmin_exact(G)
    assert (t >= 0).all() and ((t > 0) | (np.abs(u).sum(1) == 0)).all()


def test_valid_mask_equals_removing_rows():
    rng = np.random.default_rng(7)
    G = _unit(rng.normal(size=(400, 6, 3)) + [1.0, 0.5, 0])
    V = rng.random((400, 6)) < 0.7
    V[:, 0] = True
    t, u = maxmin_exact(G, V)
    for n in range(0, 400, 7):
        t1, u1 = maxmin_exact(G[n][V[n]][None])
        assert t[n] == pytest.approx(t1[0], abs=1e-12)
        np.testing.assert_allclose(u[n], u1[0], atol=1e-9)


# --- properties ------------------------------------------------------------------------
rows_strategy = st.integers(1, 8).flatmap(lambda m: st.lists(
    st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(
        lambda v: sum(c * c for c in v) > 1e-2), min_size=m, max_size=m))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(rows=rows_strategy, seed=st.integers(0, 2**31 - 1), scale=st.floats(0.01, 100))
def test_rotation_and_scaling_invariance(rows, seed, scale):
    G = _unit(np.array(rows))
    Rm = _rotation(np.random.default_rng(seed))
    t, u = maxmin_exact(G[None])
    tr, ur = maxmin_exact((G @ Rm.T)[None])
    ts, us = maxmin_exact((G * scale)[None])
    assert tr[0] == pytest.approx(t[0], abs=ZERO_T)
    assert ts[0] == pytest.approx(t[0] * scale, abs=ZERO_T * max(1.0, scale))
    if t[0] > 1e-3:
        np.testing.assert_allclose(ur[0], Rm @ u[0], atol=1e-7)
        np.testing.assert_allclose(us[0], u[0], atol=1e-7)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(rows=rows_strategy, seed=st.integers(0, 2**31 - 1))
def test_dominated_row_and_permutation(rows, seed):
    rng = np.random.default_rng(seed)
    G = _unit(np.array(rows))
    t, u = maxmin_exact(G[None])
    perm = rng.permutation(len(G))
    tp, up = maxmin_exact(G[perm][None])
    assert tp[0] == pytest.approx(t[0], abs=ZERO_T)
    # a convex combination of the rows lies in the hull: the hull, hence t, is unchanged
    w = rng.dirichlet(np.ones(len(G)))
    tc, _ = maxmin_exact(np.concatenate([G, (w @ G)[None]])[None])
    assert tc[0] == pytest.approx(t[0], abs=ZERO_T)
    if t[0] > 1e-6:
        # g_k + c p* still satisfies p*.(g - p*) >= 0: p* stays the min-norm point
        extra = G[rng.integers(len(G))] + rng.uniform(0.1, 3) * t[0] * u[0]
        te, ue = maxmin_exact(np.concatenate([G, extra[None]])[None])
        assert te[0] == pytest.approx(t[0], abs=ZERO_T)


# --- relaxation ------------------------------------------------------------------------
def _control(kinds_targets):
    """A synthetic discrete control: rows[0] enabling, then disabling ones."""
    rows = []
    for k, (name, target) in enumerate(kinds_targets):
        rows.append(ControlRow(name, f"p{k}", +1, ENABLING if k == 0 else DISABLING,
                               frozenset([target])))
    chosen = Transition(rows[0].transition, frozenset(), rows[0].target, "p0", +1)
    return DiscreteControl(frozenset(), chosen, np.ones(1, np.int8), tuple(rows))


def _solve(control, G, **kw):
    b = synthesize_from_rows(control, np.asarray(G, float)[None], 1.0, **kw)
    assert isinstance(b, BatchVelocity)
    ex = solve_rows(control, np.asarray(G), np.asarray(G), 1.0, "exact", **kw)
    cl = solve_rows(control, np.asarray(G), np.asarray(G), 1.0, "clarabel", **kw)
    for r in (ex, cl):
        assert r.t == pytest.approx(float(b.t[0]), abs=1e-8)
        assert r.dropped == tuple(row.transition for row, d in zip(control.rows, b.dropped[0])
                                  if d)
    return ex


def test_relaxation_drops_the_conflicting_row_only():
    c = _control([("te", "A"), ("t1", "B"), ("t2", "C")])
    G = [[1, 0, 0], [-1, 0, 0], [0, 1, 0]]
    r = _solve(c, G)
    assert r.feasible and r.dropped == ("t1",)
    assert r.t == pytest.approx(1 / np.sqrt(2), abs=1e-12)


def test_relaxation_prefers_recoverable_then_margin():
    c = _control([("te", "A"), ("t1", "B"), ("t2", "C")])
    # enabling e; t1 and t2 each conflict with e only together: dropping either works,
    # dropping t2 leaves the larger margin
    G = _unit(np.array([[1, 0, 0], [-0.2, 1, 0], [-0.9, -1, 0]], float))
    r = _solve(c, G)
    t_keep1 = maxmin_exact(G[[0, 1]][None])[0][0]
    t_keep2 = maxmin_exact(G[[0, 2]][None])[0][0]
    assert t_keep1 > t_keep2 > 0
    assert r.dropped == ("t2",) and r.t == pytest.approx(t_keep1, abs=1e-12)
    r = _solve(c, G, recoverable=frozenset([frozenset(["B"])]))
    assert r.dropped == ("t1",) and r.t == pytest.approx(t_keep2, abs=1e-12)


def test_relaxation_drops_two_when_one_is_not_enough():
    c = _control([("te", "A"), ("t1", "B"), ("t2", "C"), ("t3", "D")])
    G = [[1, 0, 0], [-1, 0, 0], [-1, 0, 0], [0, 0, 1]]
    r = _solve(c, G)
    assert r.feasible and set(r.dropped) == {"t1", "t2"}
    assert r.t == pytest.approx(1 / np.sqrt(2), abs=1e-12)


def test_zero_rows():
    c = _control([("te", "A"), ("t1", "B"), ("t2", "C")])
    r = _solve(c, [[0, 0, 0], [0, 1, 0], [1, 0, 0]])        # nothing can enable te
    assert not r.feasible and r.t == 0 and (r.u == 0).all() and r.dropped == ()
    r = _solve(c, [[1, 0, 0], [0, 0, 0], [0, 1, 0]])        # t1 has no first-order test
    assert r.feasible and r.dropped == ("t1",)
    assert r.t == pytest.approx(1 / np.sqrt(2), abs=1e-12)


def test_batch_relaxation_matches_single():
    rng = np.random.default_rng(3)
    c = _control([("te", "A")] + [(f"t{k}", f"M{k}") for k in range(1, 6)])
    G = _unit(rng.normal(size=(300, 6, 3)))
    rec = frozenset([frozenset(["M2"]), frozenset(["M4"])])
    b = synthesize_from_rows(c, G, 2.0, recoverable=rec)
    assert b.feasible.all() and not b.dropped[:, 0].any()
    for n in range(0, 300, 10):
        r = solve_rows(c, G[n], G[n], 2.0, "clarabel", recoverable=rec)
        assert r.t == pytest.approx(b.t[n], abs=1e-8)
        assert r.dropped == tuple(f"t{k}" for k in range(1, 6) if b.dropped[n, k])
    np.testing.assert_allclose(b.qdot, b.u * [1, 1, 0.5])


def test_conflict_filter_does_not_change_the_relaxation(monkeypatch):
    # the relaxation skips drop sets certified infeasible by a conflict (a row set whose
    # hull holds the origin); with the filter off every drop set is solved: same answers.
    import compiler.synthesis.relax as S

    rng = np.random.default_rng(11)
    c = _control([("te", "A")] + [(f"t{k}", f"M{k}") for k in range(1, 8)])
    G = _unit(rng.normal(size=(400, 8, 3)))
    G[:50, 2] = -G[:50, 0]                       # exact antipodal conflicts
    G[50:100, 3] = _unit(G[50:100, 1] + G[50:100, 2]) * -1.0     # coplanar with origin
    on = synthesize_from_rows(c, G, 1.0)
    masks, conf = S._conflicts(G, None)
    has = conf.any(axis=1)
    assert has.mean() > 0.5
    assert (maxmin_exact(G)[0][has] <= 1e-9).all()           # sound: a conflict is infeasible
    monkeypatch.setattr(S, "_conflicts", lambda G, valid: (masks[:0], np.zeros((len(G), 0), bool)))
    off = synthesize_from_rows(c, G, 1.0)
    np.testing.assert_array_equal(on.dropped, off.dropped)
    np.testing.assert_allclose(on.t, off.t, atol=1e-12)
    assert on.feasible.all()


# --- the time-to-event guard -----------------------------------------------------------
def test_guard_sets_aside_the_bottom_face_of_a_sliding_peg():
    """{b-5} -> {b-5, 1-e} at Table 1's pose: sliding b toward corner 1 brings the bottom face
    f toward corner 1 exactly as fast; 1-f cannot close first, so the guard sets it aside."""
    from pathlib import Path

    from compiler.model.analysis import analyse
    from compiler.synthesis.controls import discrete_control
    from compiler.synthesis.pipeline import synthesize
    from compiler.task.load import load_task
    task = load_task(Path(__file__).resolve().parents[1] / "tasks" / "single_peg.yaml")
    an = analyse(task)
    src, dst = frozenset({"b-5"}), frozenset({"b-5", "1-e"})
    c = discrete_control(an.net, src, an.net.between(src, dst))
    q = np.array(task.initial_pose)
    plain = synthesize(an.model, c, q, task.lever, objective="maxmin", guard=False)
    guarded = synthesize(an.model, c, q, task.lever, objective="maxmin", guard=True)
    assert guarded.feasible and guarded.dropped == ()
    assert guarded.t > plain.t                 # the conservative row no longer binds
    i = [r.pair for r in guarded.control.rows].index("1-f")
    assert not np.any(guarded.G[i])            # set aside, not relaxed


# --- single-instance backends: scalar exact code and DAQP --------------------------------
def test_maxmin_one_and_daqp_match_the_batch_solver_on_every_family():
    """fast.maxmin_one is the batch solver's answer (t to 1e-12, u to 1e-9 where
    t >= 1e-3, the same feasibility); DAQP's to solver accuracy (t 1e-8, u 1e-5)."""
    from compiler.synthesis.fast import maxmin_one
    from compiler.synthesis.qp import maxmin_daqp
    cases = _instances(np.random.default_rng(5))
    for label, G in cases:
        t, u = maxmin_exact(G[None])
        t1, u1 = maxmin_one([tuple(g) for g in G.tolist()])
        td, ud = maxmin_daqp(G)
        assert abs(t1 - t[0]) <= 1e-12, (label, t[0], t1)
        assert (t1 > 1e-9) == (t[0] > 1e-9) == (td > 1e-9), (label, t[0], t1, td)
        if t[0] >= T_WELL:
            np.testing.assert_allclose(u1, u[0], atol=1e-9)
            np.testing.assert_allclose(ud, u[0], atol=DU)
            assert abs(td - t[0]) <= DT


@settings(max_examples=300, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(0, 12), rot=st.floats(-1, 1))
def test_posture_one_and_daqp_match_best_direction(seed, m, rot):
    """The posture step as the pipeline poses it: rows in a cone around u*, d = t*/2,
    c = u* + rot e_alpha. posture_one within 1e-9 of best_direction, DAQP within 1e-5."""
    from compiler.synthesis.fast import posture_one
    from compiler.synthesis.posture import best_direction
    from compiler.synthesis.qp import posture_daqp
    rng = np.random.default_rng(seed)
    G = _unit(rng.normal(size=(m, 3)) + rng.uniform(0, 2) * _unit(rng.normal(size=3)))
    t, us = maxmin_exact(G[None]) if m else (np.zeros(1), np.zeros((1, 3)))
    if t[0] <= T_WELL:
        return
    d = 0.5 * t[0]
    c = us[0] + rot * np.array([0.0, 0.0, 1.0])
    ref = best_direction(c[None], G[None], np.ones((1, m), bool), np.array([d]))[0]
    np.testing.assert_allclose(posture_one(c, [tuple(g) for g in G.tolist()], d), ref,
                               atol=1e-9)
    np.testing.assert_allclose(posture_daqp(c, G, d), ref, atol=DU)


@functools.lru_cache(maxsize=None)
def _dual_peg():
    from pathlib import Path

    from compiler.model.analysis import analyse
    from compiler.synthesis.controls import discrete_control
    from compiler.task.load import load_task
    task = load_task(Path(__file__).resolve().parents[1] / "tasks" / "dual_peg.yaml")
    an = analyse(task)
    jobs = [(discrete_control(an.net, mk, tr), an.space.samples[mk]) for mk in an.net.markings
            if len(an.space.samples.get(mk, ())) for tr in an.net.place_enabled(mk)]
    return task, an, jobs, frozenset(an.graph.nodes)


def _dual_peg_case(job, sample, jitter):
    task, an, jobs, rec = _dual_peg()
    c, Q = jobs[job % len(jobs)]
    q = Q[sample % len(Q)] + np.array(jitter) * [2.0, 2.0, np.radians(2.0)]
    return task, an, c, q, rec


dual_peg_cases = dict(job=st.integers(0, 10_000), sample=st.integers(0, 10_000),
                      jitter=st.tuples(*[st.floats(-1, 1)] * 3),
                      objective=st.sampled_from(["posture", "maxmin"]))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(**dual_peg_cases)
def test_single_instance_backends_make_the_tables_decision(job, sample, jitter, objective):
    """synthesize(solver="exact") (scalar code) and solver="daqp" against the tables' batch
    path at random configurations near tasks/dual_peg.yaml's state samples: the same
    relaxation (dropped set), feasibility, guard and objective; u within 1e-9 (exact) and
    1e-5 where t* > 1e-3 (DAQP)."""
    from compiler.synthesis.pipeline import synthesize, synthesize_batch
    task, an, c, q, rec = _dual_peg_case(job, sample, jitter)
    kw = dict(recoverable=rec, objective=objective, guard=objective == "posture")
    b = synthesize_batch(an.model, c, q[None], task.lever, **kw)
    names = tuple(r.transition for r, d in zip(b.rows, b.dropped[0]) if d)
    ex = synthesize(an.model, c, q, task.lever, solver="exact", **kw)
    dq = synthesize(an.model, c, q, task.lever, solver="daqp", **kw)
    for r in (ex, dq):
        assert r.dropped == names and r.feasible == bool(b.feasible[0])
    np.testing.assert_allclose(ex.u, b.u[0], atol=1e-9)
    assert ex.t == pytest.approx(float(b.t[0]), abs=1e-9)
    if b.t[0] > T_WELL:
        np.testing.assert_allclose(dq.u, b.u[0], atol=DU)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(**dual_peg_cases)
def test_single_instance_exact_against_clarabel(job, sample, jitter, objective):
    """The same configurations through cvxpy + Clarabel (TIGHT for the max-min, Clarabel's
    defaults for the posture step): same dropped set and feasibility, t within 1e-7, u
    within 1e-4 where t* > 1e-3 (the posture step's accuracy, ~1e-8 in the objective)."""
    pytest.importorskip("cvxpy")
    from compiler.synthesis.pipeline import synthesize
    task, an, c, q, rec = _dual_peg_case(job, sample, jitter)
    kw = dict(recoverable=rec, objective=objective, guard=objective == "posture")
    ex = synthesize(an.model, c, q, task.lever, solver="exact", **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cl = synthesize(an.model, c, q, task.lever, solver="clarabel", **kw)
    assert cl.dropped == ex.dropped and cl.feasible == ex.feasible
    assert cl.t == pytest.approx(ex.t, abs=1e-7)
    if ex.t > T_WELL:
        np.testing.assert_allclose(cl.u, ex.u, atol=1e-4)


def test_scalar_relaxation_with_conflicts_matches_the_batch():
    """relax.relax_one with fast.maxmin_one's conflicts (the scalar conflict filter) picks
    relax_batch's drop set, to the same t, on mostly infeasible m = 6 and m = 8 instances."""
    rng = np.random.default_rng(12)
    for m in (6, 8):
        c = _control([("te", "A")] + [(f"t{k}", f"M{k}") for k in range(1, m)])
        G = _unit(rng.normal(size=(200, m, 3)))
        G[:30, 2] = -G[:30, 0]                                   # antipodal conflicts
        rec = frozenset([frozenset(["M2"]), frozenset(["M5"])])
        b = synthesize_from_rows(c, G, 1.0, recoverable=rec)
        for n in range(len(G)):
            r = solve_rows(c, G[n], G[n], 1.0, "exact", recoverable=rec)
            assert r.dropped == tuple(f"t{k}" for k in range(1, m) if b.dropped[n, k]), n
            assert r.t == pytest.approx(float(b.t[n]), abs=1e-12)
            np.testing.assert_allclose(r.u, b.u[n], atol=1e-9)
