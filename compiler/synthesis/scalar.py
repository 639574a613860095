"""The pipeline's geometry for ONE configuration, in plain Python floats: the online path.

The vectorised contact model (compiler/model/contact.py, pairs.py) and the pipeline's
numpy steps (controls.rows_and_segments, keep.keep_rows / tangent, guard.not_first,
posture.posture_target, approach.speed_cap) cost ~50-100 numpy calls each; for N = 1
that overhead, not the arithmetic, is the decision. This module computes the same
quantities for one q with scalar code over per-task tables built once (the pair data as
floats, per-control row plans, per-marking cap plans), and runs the whole pipeline of
pipeline.py for one instance with the single-instance solvers (fast.py's exact scalar
solvers, or qp.py's DAQP): what pipeline.synthesize and pipeline.online use for the
"exact" and "daqp" backends with the default orientation ("segment") and contacts
("keep"). The tables' path (synthesize_batch) is untouched.

The arithmetic is the contact model's, operation for operation where it is cheap to be
(same products and sums in the same order); the values agree with the vectorised ones to
rounding (tests/test_scalar_geometry.py: 1e-12 relative; commands within 1e-9, same
dropped set and feasibility; the speed cap within 1e-9 relative). Kept contacts' tangent
projector: closed form for one and two kept contacts (I - n n^T; m m^T with m the unit
n_1 x n_2), the batch's SVD for three or more; the rank test is the batch's (singular
values above RANK_SV), from the Gram matrix's eigenvalues.

speed_cap here has approach.speed_cap's signature and answer; for one configuration it
is scalar (grouped by vertex / surface, so each body point is rotated once), otherwise it
is approach.speed_cap itself. The compiler keeps calling approach.speed_cap (the tables
stay bit-identical).

Measured (December 2026, 2 shared noisy cores; medians / p99 in us). bench_decision.py
tables/dual_peg.h5 --repeats 3 (377 decisions of the 30 deg insertion; the whole decision,
NetController.decide with OnlineSource.command and its delay-aware cap):
                                             online-exact      online-daqp
    before: numpy geometry (runtime with no
      projection, the first runs' executor) 1018 / 1202       1046 / 1219
    before: numpy geometry, today's runtime
      (online.py projects q: model.project)   1303 / 2630       1347 / 5708
    after, runtime/online.py unchanged         731 / 1074        737 / 1151
    after, online.py calling project_one
      and cap_one (81abc7e)                    103 / 135         128 / 193
(the table decision in the same runs: 3-5 us). Without the source's own calls here its
model.project (~270 us) and approach.speed_cap (~150 us, twice) stay numpy.

Modules: the pair data as floats and the per-control and per-marking plans
(scalar_geometry.py: Geometry, geometry), the speed cap and the projection for one
configuration (scalar_cap.py: cap_one, speed_cap, project_one, project); here the rows,
the kept contacts' tangent projector, the guard, the posture and the solvers of one
instance. runtime/online.py calls geometry(model), project_one(geom, marking, q) and
cap_one(geom, marking, q, qdot, touch_speed, brake_time, pairs) directly (tuples / lists
of floats in, floats out): keep those signatures. project() and speed_cap() are the same
two with numpy arrays in and out.
bench_synthesis.py (392 decisions near the dual peg's samples): the geometry of a decision
alone (keep_rows, projection, one speed cap) vectorised 1047 / 2449, scalar 28 / 236
(37x); a whole synthesize(solver="exact") 72 / 717 (735 / 1335 through the numpy
geometry).
"""
from __future__ import annotations

import math
import time

import numpy as np

from compiler.synthesis.controls import ZERO_ROW
from compiler.synthesis.fast import ExactOne, maxmin_one_conflict, posture_one
from compiler.synthesis.guard import GUARD_PASSES, GUARD_SLACK
from compiler.synthesis.keep import PRESS
from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.posture import POSTURE_BAND, POSTURE_RHO, POSTURE_WEIGHT
from compiler.synthesis.qp import Daqp, maxmin_daqp_conflict, posture_daqp
from compiler.synthesis.results import VelocityResult
from compiler.synthesis.tolerances import INWARD_ZERO, PROJ_ZERO, RANK_SV, TINY, TOL, UNIT_RTOL

# the pair data as floats and the single-configuration cap and projection live in their
# own modules; their names stay importable from here for the callers that use the pipeline
from compiler.synthesis.scalar_cap import (cap_one, project, project_one,  # noqa: F401
                                           speed_cap)
from compiler.synthesis.scalar_geometry import Geometry, geometry  # noqa: F401

NAN = float("nan")




# --- the geometry of the pipeline for one q ------------------------------------------------
def rows_one(geom, plan, q, lever):
    """(A, G, seg) of controls.rows_and_segments for the plan's control kc at one q, as lists
    of 3-tuples; seg = (dist, grad) lists, NaN for the pairs in the marking."""
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    il = 1.0 / lever
    A, G, dist, grad = [], [], [], []
    for i, sg, ap in zip(plan.idx, plan.signs, plan.apart):
        if ap:
            d, a = geom.segment(i, c, s, x, y)
            dist.append(d)
            grad.append(a)
        else:
            a = geom.evaluate(i, c, s, x, y)[1]
            dist.append(NAN)
            grad.append((NAN, NAN, NAN))
        A.append(a)
        g0, g1, g2 = a[0] * sg, a[1] * sg, a[2] * il * sg
        n = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        G.append((g0 / n, g1 / n, g2 / n) if n > ZERO_ROW else (0.0, 0.0, 0.0))
    return A, G, (dist, grad)


def tangent_one(geom, plan, q, lever):
    """(P, inward) of keep.tangent at one q: P a 3x3 tuple of row tuples, inward a 3-tuple;
    (None, None) without kept contacts."""
    if not plan.kept:
        return None, None
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    il = 1.0 / lever
    ns = []
    sx = sy = sz = 0.0
    for i in plan.kept:
        a = geom.evaluate(i, c, s, x, y)[1]
        a0, a1, a2 = a[0], a[1], a[2] * il
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        n = n if n > TINY else TINY
        a0, a1, a2 = a0 / n, a1 / n, a2 / n
        ns.append((a0, a1, a2))
        sx, sy, sz = sx - a0, sy - a1, sz - a2
    if len(ns) == 1:
        e = ns[0]
        P = _proj_rank1(e) if _dot(e, e) > RANK_SV * RANK_SV else _EYE
    elif len(ns) == 2:
        P = _proj_two(ns[0], ns[1])
    else:
        P = _proj_svd(ns)
    inw = (sx - (P[0][0] * sx + P[0][1] * sy + P[0][2] * sz),
           sy - (P[1][0] * sx + P[1][1] * sy + P[1][2] * sz),
           sz - (P[2][0] * sx + P[2][1] * sy + P[2][2] * sz))
    nn = math.sqrt(_dot(inw, inw))
    inward = (inw[0] / nn, inw[1] / nn, inw[2] / nn) if nn > INWARD_ZERO else (0.0, 0.0, 0.0)
    return P, inward


_EYE = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_ZERO3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _proj_rank1(e):
    """I - e e^T / |e|^2."""
    e0, e1, e2 = e
    k = 1.0 / (e0 * e0 + e1 * e1 + e2 * e2)
    f0, f1, f2 = e0 * k, e1 * k, e2 * k
    p01, p02, p12 = -e0 * f1, -e0 * f2, -e1 * f2
    return ((1.0 - e0 * f0, p01, p02), (p01, 1.0 - e1 * f1, p12), (p02, p12, 1.0 - e2 * f2))


def _proj_two(n1, n2):
    """The tangent projector of two normals, the rank by the batch's singular-value test."""
    a, b, g = _dot(n1, n1), _dot(n2, n2), _dot(n1, n2)
    mx = _cross(n1, n2)
    half = 0.5 * (a + b)
    lam_max = half + math.sqrt(0.25 * (a - b) * (a - b) + g * g)
    if not lam_max > RANK_SV * RANK_SV:
        return _EYE                                     # rank 0
    lam_min = _dot(mx, mx) / lam_max                    # (ab - g^2) / lam_max, stably
    if lam_min > RANK_SV * RANK_SV:                     # rank 2: the tangent line m m^T
        k = 1.0 / _dot(mx, mx)
        return tuple(tuple(mx[r] * mx[j] * k for j in range(3)) for r in range(3))
    # rank 1: the top right singular vector, N^T x with x the Gram matrix's top eigenvector
    x0, x1 = (lam_max - b, g) if a >= b else (g, lam_max - a)
    return _proj_rank1(tuple(x0 * n1[k] + x1 * n2[k] for k in range(3)))


def _proj_svd(ns):
    """keep.tangent's own SVD, for three kept contacts or more."""
    _, sv, vt = np.linalg.svd(np.array(ns), full_matrices=True)
    r = int((sv > RANK_SV).sum())
    P = np.eye(3) - vt[:r].T @ vt[:r]
    return tuple(tuple(row) for row in P.tolist())


def project_rows(G, P):
    """keep_rows' projection: P g renormalised, zero below PROJ_ZERO."""
    out = []
    for g in G:
        v0 = P[0][0] * g[0] + P[0][1] * g[1] + P[0][2] * g[2]
        v1 = P[1][0] * g[0] + P[1][1] * g[1] + P[1][2] * g[2]
        v2 = P[2][0] * g[0] + P[2][1] * g[1] + P[2][2] * g[2]
        n = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        out.append((v0 / n, v1 / n, v2 / n) if n > PROJ_ZERO else (0.0, 0.0, 0.0))
    return out


def keep_rows_one(geom, plan, q, lever):
    """(A, G, inward, P, seg) of keep.keep_rows (contacts="keep") at one q."""
    A, G, seg = rows_one(geom, plan, q, lever)
    P, inward = tangent_one(geom, plan, q, lever)
    if P is not None:
        G = project_rows(G, P)
    return A, G, inward, P, seg


def not_first_one(geom, plan, q, lever, u, seg):
    """guard.not_first at one q for the command u (3-tuple): the list of late rows."""
    m = len(plan.idx)
    out = [False] * m
    if not plan.gains or not (u[0] or u[1] or u[2]):
        return out
    qd = (u[0], u[1], u[2] * (1.0 / lever))
    dist, grad = seg
    if plan.loss0:
        tau0 = 0.0
    else:
        tau0 = math.inf                   # the first of the enabling pairs to close
        for k in range(plan.ne):
            d0, g0 = dist[k], grad[k]
            if d0 != d0:                  # the enabling pair in the marking: not in seg
                x, y, al = q
                d0, g0 = geom.segment(plan.idx[k], math.cos(al), math.sin(al), x, y)
            rate0 = -(g0[0] * qd[0] + g0[1] * qd[1] + g0[2] * qd[2])
            tk = d0 / rate0 if rate0 > 0 else math.inf
            if tk < tau0:
                tau0 = tk
    if tau0 == math.inf or tau0 != tau0:
        return out
    lim = (1 - GUARD_SLACK) * tau0
    for k in plan.gains:
        dk, gk = dist[k], grad[k]
        rate = -(gk[0] * qd[0] + gk[1] * qd[1] + gk[2] * qd[2])
        tau = max(dk, 0.0) / rate if rate > 0 else math.inf
        out[k] = tau >= lim and dk > 0
    return out


def posture_target_one(u, alpha, alpha_goal, P):
    """posture.posture_target for one instance: a 3-tuple."""
    rot = min(max((alpha_goal - alpha) / POSTURE_BAND, -1.0), 1.0) * POSTURE_WEIGHT
    c = (u[0], u[1], u[2] + rot)
    if P is None:
        return c
    return (P[0][0] * c[0] + P[0][1] * c[1] + P[0][2] * c[2],
            P[1][0] * c[0] + P[1][1] * c[1] + P[1][2] * c[2],
            P[2][0] * c[0] + P[2][1] * c[1] + P[2][2] * c[2])


def add_press_one(u, t, inward, press):
    """keep.add_press for one instance."""
    if inward is None or press <= 0:
        return u, t
    on = math.sqrt(_dot(u, u)) > 0
    k = press if on else 0.0
    v = (u[0] + k * inward[0], u[1] + k * inward[1], u[2] + k * inward[2])
    n = math.sqrt(_dot(v, v))
    scale = 1.0 / n if n > 0 else 0.0
    return (v[0] * scale, v[1] * scale, v[2] * scale), (t * scale if on else t)


# --- the solvers for one instance ----------------------------------------------------------
def _exact_maxmin(P):
    """ExactOne._one on a list of rows: (t, u tuple-like, conflict)."""
    for g in P:
        if abs(_dot(g, g) - 1.0) > UNIT_RTOL:
            t, u = maxmin_exact(np.array(P, float).reshape(1, -1, 3))
            return float(t[0]), u[0], None
    return maxmin_one_conflict(P)


def _daqp_maxmin(P):
    return maxmin_daqp_conflict(np.array(P, float).reshape(-1, 3))


def _daqp_posture(c, P, d):
    return posture_daqp(c, np.array(P, float).reshape(-1, 3), d)


def _solvers(bk):
    """(maxmin(rows) -> (t, u, conflict), posture(c, rows, d) -> u) of a single-instance
    backend, or None (then the vectorised pipeline runs)."""
    if isinstance(bk, ExactOne):
        return _exact_maxmin, posture_one
    if isinstance(bk, Daqp):
        return _daqp_maxmin, _daqp_posture
    return None


def supports(bk, orientation="segment", contacts="keep") -> bool:
    """Whether run_one handles this backend and these options."""
    return orientation == "segment" and contacts == "keep" and _solvers(bk) is not None


def _relax(maxmin, G, valid, nonrec, tol, ne=1):
    """relax.relax_one over lists (same drop sets in the same order, same key)."""
    m = len(G)
    conflicts = []

    def run(keep):
        kept = [k for k in range(m) if keep[k]]
        t, u, C = maxmin([G[k] for k in kept])
        if C is not None:
            conflicts.append(frozenset(kept[j] for j in C))
        return t, u

    run(valid)
    from itertools import combinations
    for k in range(1, m - ne + 1):
        best = None
        for D in combinations(range(ne, m), k):
            if any(c.isdisjoint(D) for c in conflicts):
                continue
            keep = list(valid)
            for r in D:
                keep[r] = False
            t, u = run(keep)
            if t > tol:
                key = sum(1 for r in D if nonrec[r]) - t / 4.0
                if best is None or key < best[0]:
                    best = (key, t, u, D)
        if best is not None:
            return best[1], best[2], best[3]
    return 0.0, (0.0, 0.0, 0.0), ()


def solve_relaxed_one(maxmin, G, nonrec, tol, ne=1):
    """pipeline.solve_relaxed for one instance: (t, u 3-tuple, dropped list); ne the
    enabling rows."""
    valid = [(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) > ZERO_ROW * ZERO_ROW for g in G]
    dropped = [not v for v in valid]
    for k in range(ne):
        dropped[k] = False
    if not valid[0]:                                   # dead: nothing enables it
        return 0.0, (0.0, 0.0, 0.0), [False] * len(G)
    t, u, _ = maxmin([g for g, v in zip(G, valid) if v])
    if t <= tol:
        t, u, D = _relax(maxmin, G, valid, nonrec, tol, ne)
        for r in D:
            dropped[r] = True
    u = (float(u[0]), float(u[1]), float(u[2])) if t > 0.0 else (0.0, 0.0, 0.0)
    return float(t), u, dropped


# --- the pipeline for one instance -----------------------------------------------------------
def run_one(model, control, q, lever, bk, recoverable=frozenset(), tol=TOL, *,
            press=PRESS, objective="posture", guard=True) -> VelocityResult:
    """pipeline.run + pipeline._result for one configuration q with a single-instance
    backend (supports(bk)), the geometry in scalar code."""
    maxmin, posture = _solvers(bk)
    geom = geometry(model)
    plan, nonrec = geom.plan(control, recoverable)
    q = (float(q[0]), float(q[1]), float(q[2]))
    A, G, inward, P, seg = keep_rows_one(geom, plan, q, lever)
    seconds = 0.0
    t0 = time.perf_counter()
    t, u, dropped = solve_relaxed_one(maxmin, G, nonrec, tol, plan.ne)
    seconds += time.perf_counter() - t0
    if guard:
        m = len(G)
        aside = [False] * m
        for _ in range(GUARD_PASSES):
            late = not_first_one(geom, plan, q, lever, u, seg)
            late = [a and not b for a, b in zip(late, aside)]
            if not any(late):
                break
            aside = [a or b for a, b in zip(aside, late)]
            Gs = [(0.0, 0.0, 0.0) if a else g for g, a in zip(G, aside)]
            t0 = time.perf_counter()
            t, u, dropped = solve_relaxed_one(maxmin, Gs, nonrec, tol, plan.ne)
            seconds += time.perf_counter() - t0
            dropped = [d and not a for d, a in zip(dropped, aside)]
        if any(aside):
            G = [(0.0, 0.0, 0.0) if a else g for g, a in zip(G, aside)]
    feasible = t > tol
    if objective == "posture":
        c = posture_target_one(u, q[2], geom.alpha_goal, P)
        rows = [g for g, dr in zip(G, dropped)
                if not dr and (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) > ZERO_ROW * ZERO_ROW]
        d = POSTURE_RHO * max(t, 0.0)
        t0 = time.perf_counter()
        uu = posture(c, rows, d)
        seconds += time.perf_counter() - t0
        u = (float(uu[0]), float(uu[1]), float(uu[2])) if t > 0 else (0.0, 0.0, 0.0)
    u, t = add_press_one(u, t, inward, press)
    names = tuple(nm for nm, dr in zip(plan.names, dropped) if dr) if any(dropped) else ()
    m = len(A)
    out = np.array([u, (u[0], u[1], u[2] * (1.0 / lever)), *A, *G])   # one array, four views
    return VelocityResult(u=out[0], qdot=out[1], t=float(t), feasible=bool(feasible),
                          dropped=names, solver=bk.name, seconds=seconds, control=plan.kc,
                          A=out[2:2 + m], G=out[2 + m:])
