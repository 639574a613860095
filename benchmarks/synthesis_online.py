"""The online section of benchmarks/bench_synthesis.py: one decision at a time.

Per-decision costs of the online backends on configurations near the dual peg's state
samples (per max-min solve, the solver steps of a decision, a whole synthesize call, the
geometry alone), each as a ratio to cvxpy + Clarabel measured in the same run; what each
figure measures is in bench_synthesis.py's docstring. Imported by bench_synthesis.py, which
pins the BLAS threads to one before numpy loads.
"""
from __future__ import annotations

import time

import numpy as np

from compiler.synthesis import pipeline as PL
from compiler.synthesis import scalar as SC
from compiler.synthesis.approach import speed_cap
from compiler.synthesis.fast import maxmin_one
from compiler.synthesis.keep import keep_rows
from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.pipeline import synthesize
from compiler.synthesis.posture import posture_problem, posture_target
from compiler.synthesis.qp import maxmin_daqp
from compiler.synthesis.reference import ClarabelMaxMin

from synthesis_cases import TOL, control_jobs


def _stats(times):
    a = np.asarray(times) * 1e6
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99))}


class _ClarabelQP:
    """min |v|^2/2 s.t. G v >= 1 through Clarabel's Python API (no cvxpy), one per m."""

    def __init__(self, m):
        import clarabel
        from scipy import sparse
        self._c, self._sp = clarabel, sparse
        self.P = sparse.identity(3, format="csc")
        self.q = np.zeros(3)
        self.b = -np.ones(m)
        self.cones = [clarabel.NonnegativeConeT(m)]
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False

    def solve(self, G):
        A = self._sp.csc_matrix(-G)
        s = self._c.DefaultSolver(self.P, self.q, A, self.b, self.cones, self.settings)
        sol = s.solve()
        v = np.asarray(sol.x)
        n = np.linalg.norm(v)
        return (1.0 / n, v / n) if str(sol.status) == "Solved" and n > 0 else (0.0, np.zeros(3))


class _OsqpQP:
    """The same QP through OSQP, set up once per m, A's values updated per solve."""

    def __init__(self, m):
        import osqp
        from scipy import sparse
        self._sp = sparse
        self.solver = osqp.OSQP()
        A = sparse.csc_matrix(np.ones((m, 3)))
        self.solver.setup(sparse.identity(3, format="csc"), np.zeros(3), A, np.ones(m),
                          np.full(m, np.inf), verbose=False, eps_abs=1e-9, eps_rel=1e-9,
                          polishing=True)

    def solve(self, G):
        self.solver.update(Ax=np.asarray(G, float).T.ravel())   # CSC of a dense (m, 3)
        r = self.solver.solve()
        v = np.asarray(r.x)
        n = np.linalg.norm(v) if v is not None and np.all(np.isfinite(v)) else 0.0
        return (1.0 / n, v / n) if n > 0 else (0.0, np.zeros(3))


def online(an, task, rng, args):
    """Per-decision costs of the online backends (see bench_synthesis.py's docstring)."""
    rec = frozenset(an.graph.nodes)
    cases = []
    for c, Q in control_jobs(an):
        for q in Q[rng.integers(0, len(Q), args.online_per_control)]:
            q = q + rng.uniform(-1, 1, 3) * [2.0, 2.0, np.radians(2.0)]
            kc, _, G, inward, P, _ = keep_rows(an.model, c, q[None], task.lever, "segment")
            cases.append((c, q, kc, G, P))
    out = {"decisions": len(cases),
           "rows": {int(m): int(n) for m, n in zip(*np.unique(
               [len(k.rows) for _, _, k, _, _ in cases], return_counts=True))}}
    # per max-min solve, on the feasible instances (what a re-solve costs)
    inst = []
    for _, _, kc, G, _ in cases:
        valid = np.linalg.norm(G[0], axis=1) > 1e-12
        g = G[0][valid]
        if len(g) and maxmin_exact(g[None])[0][0] > 1e-9:
            inst.append(g)
    solvers = {"exact_scalar": lambda g: maxmin_one([tuple(r) for r in g.tolist()]),
               "daqp": maxmin_daqp}
    pools = {"clarabel_api": {}, "osqp": {}, "cvxpy_clarabel": {}}
    solvers["clarabel_api"] = lambda g: pools["clarabel_api"].setdefault(
        len(g), _ClarabelQP(len(g))).solve(g)
    solvers["osqp"] = lambda g: pools["osqp"].setdefault(len(g), _OsqpQP(len(g))).solve(g)
    solvers["cvxpy_clarabel"] = lambda g: pools["cvxpy_clarabel"].setdefault(
        len(g), ClarabelMaxMin(len(g))).solve(g)[:2]
    per = {}
    worst = {}
    for name, fn in solvers.items():
        for g in inst[:50]:
            fn(g)                                               # set-up / canonicalise
        times, err = [], 0.0
        for _ in range(max(1, args.repeats // 2)):
            for g in inst:
                t0 = time.perf_counter()
                t, u = fn(g)
                times.append(time.perf_counter() - t0)
                err = max(err, abs(t - maxmin_exact(g[None])[0][0]))
        per[name] = _stats(times)
        worst[name] = err
    ref = per["cvxpy_clarabel"]["median_us"]
    for name in per:
        per[name]["ratio_vs_cvxpy_clarabel"] = ref / per[name]["median_us"]
        per[name]["max_abs_dt"] = worst[name]
    out["per_solve"] = per
    out["per_solve_instances"] = len(inst)
    # the solver part of a decision: max-min + relaxation + posture, on precomputed rows
    from compiler.synthesis.reference import warm_up_clarabel
    warm_up_clarabel(max(len(k.rows) for _, _, k, _, _ in cases))
    backends = {"exact_batch_of_1": PL.ExactBatch, "exact": PL.backend("exact"),
                "daqp": PL.backend("daqp"), "clarabel": PL.backend("clarabel")}
    steps = {}
    for name, bk in backends.items():
        times = []
        for c, q, kc, G, P in cases:
            t0 = time.perf_counter()
            t, u, dropped = PL.solve_relaxed(bk, kc, G, rec, TOL)
            cc = posture_target(u, q[None], task.goal_pose[2], P)
            valid, d = posture_problem(G, dropped, t)
            bk.posture(cc, G, valid, d)
            times.append(time.perf_counter() - t0)
        steps[name] = _stats(times)
    ref = steps["clarabel"]["median_us"]
    for name in steps:
        steps[name]["ratio_vs_cvxpy_clarabel"] = ref / steps[name]["median_us"]
    out["solver_steps"] = steps
    # a whole synthesize call per solver
    full = {}
    for solver in ("exact", "daqp", "clarabel"):
        times = []
        for c, q, _, _, _ in cases:
            t0 = time.perf_counter()
            synthesize(an.model, c, q, task.lever, solver=solver, recoverable=rec)
            times.append(time.perf_counter() - t0)
        full[solver] = _stats(times)
    times = []
    for c, q, _, _, _ in cases:
        t0 = time.perf_counter()
        PL._result(PL.run(an.model, c, q[None], task.lever, PL.backend("exact"), rec), 0,
                   task.lever, "exact")
        times.append(time.perf_counter() - t0)
    full["exact_vectorised_geometry"] = _stats(times)
    ref = full["clarabel"]["median_us"]
    for name in full:
        full[name]["ratio_vs_cvxpy_clarabel"] = ref / full[name]["median_us"]
    out["synthesize"] = full
    # the geometry of one decision alone, vectorised (N = 1) and scalar
    pairs = sorted(set().union(*an.space.markings))
    qd = np.array([0.6, -0.8, 0.0])
    geom = SC.geometry(an.model)

    def vectorised(c, q):
        keep_rows(an.model, c, q[None], task.lever, "segment")
        if c.marking:
            an.model.project(c.marking, q[None])
        speed_cap(an.model, c.marking, q[None], qd[None], task.touch_speed,
                  task.brake_time, pairs)

    def scalar(c, q):
        SC.keep_rows_one(geom, geom.plan(c, rec)[0], tuple(q.tolist()), task.lever)
        if c.marking:
            SC.project(an.model, c.marking, q)
        SC.speed_cap(an.model, c.marking, q[None], qd[None], task.touch_speed,
                     task.brake_time, pairs)

    geo = {}
    for name, fn in (("vectorised", vectorised), ("scalar", scalar)):
        times = []
        for c, q, _, _, _ in cases:
            t0 = time.perf_counter()
            fn(c, q)
            times.append(time.perf_counter() - t0)
        geo[name] = _stats(times)
    geo["ratio_vectorised_vs_scalar"] = geo["vectorised"]["median_us"] / geo["scalar"]["median_us"]
    out["geometry"] = geo
    return out
