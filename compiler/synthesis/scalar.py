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

runtime/online.py calls geometry(model), project_one(geom, marking, q) and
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
import weakref

import numpy as np

from compiler.synthesis.approach import BEHIND, NO_CAP
from compiler.synthesis.approach import speed_cap as _speed_cap_batch
from compiler.synthesis.controls import ENABLING, ZERO_ROW
from compiler.synthesis.fast import ExactOne, maxmin_one_conflict, posture_one
from compiler.synthesis.guard import GUARD_PASSES, GUARD_SLACK
from compiler.synthesis.impact import Kept, impedance, landing_force_rate
from compiler.synthesis.keep import PRESS, keeping_contacts, kept_pairs
from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.posture import POSTURE_BAND, POSTURE_RHO, POSTURE_WEIGHT
from compiler.synthesis.qp import Daqp, maxmin_daqp_conflict, posture_daqp
from compiler.synthesis.results import VelocityResult
from compiler.synthesis.tolerances import INWARD_ZERO, PROJ_ZERO, RANK_SV, TINY, TOL, UNIT_RTOL

NAN = float("nan")
_CACHE_MAX = 4096            # per-control plans kept per model (synthesize's callers make
                             # new DiscreteControl objects; the online source reuses its own)


# --- the task's pair data as floats ------------------------------------------------------
class Geometry:
    """A ContactModel's pairs as Python floats, and the plans built from them (per control:
    the rows; per marking and pair set: the speed cap's groups)."""

    def __init__(self, model):
        self.n_w = model.n_w
        self.index = model.index
        self.labels = list(model.labels)
        self.alpha_goal = float(model.task.goal_pose[2])
        self.pairs = []
        for i in range(len(self.labels)):
            if i < model.n_w:      # workpiece vertex v on fixture surface (d, u, n, L)
                self.pairs.append((True, *model.w_v[i].tolist(), *model.w_d[i].tolist(),
                                   *model.w_u[i].tolist(), *model.w_n[i].tolist(),
                                   float(model.w_len[i])))
            else:                  # fixture vertex w on workpiece surface (d, u, m, L)
                j = i - model.n_w
                self.pairs.append((False, *model.f_w[j].tolist(), *model.f_d[j].tolist(),
                                   *model.f_u[j].tolist(), *model.f_m[j].tolist(),
                                   float(model.f_len[j])))
        self.tol_h = float(model.tol_h)
        self.lever = float(model.task.lever)
        self.impedance = impedance(model.task) if model.task.force_bound else None
        self._plans: dict = {}
        self._caps: dict = {}
        self._sorted: dict = {}

    def sorted_pairs(self, marking):
        """The pair indices of a marking in sorted-label order (ContactModel.project's)."""
        idx = self._sorted.get(marking)
        if idx is None:
            idx = self._sorted[marking] = [self.index[p] for p in sorted(marking)]
        return idx

    # --- one pair at one configuration (c, s) = (cos alpha, sin alpha), p = (x, y) ----
    def evaluate(self, i, c, s, x, y):
        """(h, a, t) of pair i: ContactModel.evaluate's h, a (3-tuple) and t."""
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = self.pairs[i]
        if w:
            r0, r1 = x + (c * v0 - s * v1), y + (s * v0 + c * v1)
            e0, e1 = r0 - d0, r1 - d1
            a2 = (-s * v0 - c * v1) * n0 + (c * v0 - s * v1) * n1
            return e0 * n0 + e1 * n1, (n0, n1, a2), (e0 * u0 + e1 * u1) / L
        m0, m1 = n0, n1             # fixture vertex w = v, workpiece surface normal m
        N0, N1 = c * m0 - s * m1, s * m0 + c * m1
        U0, U1 = c * u0 - s * u1, s * u0 + c * u1
        V0, V1 = v0 - x, v1 - y
        e0, e1 = V0 - (c * d0 - s * d1), V1 - (s * d0 + c * d1)
        a2 = V0 * (-s * m0 - c * m1) + V1 * (c * m0 - s * m1)
        return e0 * N0 + e1 * N1, (-N0, -N1, a2), (e0 * U0 + e1 * U1) / L

    def segment(self, i, c, s, x, y):
        """(dist, grad): ContactModel.segment_gradients of pair i."""
        h, a, t = self.evaluate(i, c, s, x, y)
        if 0.0 <= t <= 1.0:
            return h, a
        tc = 0.0 if t < 0.0 else 1.0
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = self.pairs[i]
        E0, E1 = d0 + tc * L * u0, d1 + tc * L * u1          # the end, its body's frame
        if w:
            Rv0, Rv1 = c * v0 - s * v1, s * v0 + c * v1
            r0, r1 = (x + Rv0) - E0, (y + Rv1) - E1
            dist = math.sqrt(r0 * r0 + r1 * r1)
            den = max(dist, 1e-300)
            h0, h1 = r0 / den, r1 / den
            return dist, (h0, h1, h0 * -Rv1 + h1 * Rv0)
        r0, r1 = (v0 - x) - (c * E0 - s * E1), (v1 - y) - (s * E0 + c * E1)
        dist = math.sqrt(r0 * r0 + r1 * r1)
        den = max(dist, 1e-300)
        h0, h1 = r0 / den, r1 / den
        return dist, (-h0, -h1, -(h0 * (-s * E0 - c * E1) + h1 * (c * E0 - s * E1)))

    def closing(self, i, c, s, x, y, qd):
        """(dist, rate): ContactModel.closing of pair i along qdot qd (3-tuple)."""
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = self.pairs[i]
        px, py, ad = qd
        if w:
            Rv0, Rv1 = c * v0 - s * v1, s * v0 + c * v1
            return _segment_closing((x + Rv0) - d0, (y + Rv1) - d1, u0, u1, n0, n1, L,
                                    -(px + ad * -Rv1), -(py + ad * Rv0))
        U0, U1 = c * u0 - s * u1, s * u0 + c * u1
        N0, N1 = c * n0 - s * n1, s * n0 + c * n1
        D0, D1 = x + (c * d0 - s * d1), y + (s * d0 + c * d1)
        e0, e1 = v0 - D0, v1 - D1
        f = (e0 * U0 + e1 * U1) / L
        f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
        C0, C1 = D0 + f * L * U0, D1 + f * L * U1
        return _segment_closing(e0, e1, U0, U1, N0, N1, L,
                                px + ad * -(C1 - y), py + ad * (C0 - x))

    # --- plans ------------------------------------------------------------------------
    def plan(self, control, recoverable):
        """The per-control constants of rows_one (cached by the control object)."""
        key = id(control)
        hit = self._plans.get(key)
        if hit is None or hit[0] is not control:
            if len(self._plans) >= _CACHE_MAX:
                self._plans.clear()
            hit = self._plans[key] = (control, _Plan(self, control), {})
        nonrec = hit[2].get(recoverable)
        if nonrec is None:
            kc = hit[1].kc
            nonrec = hit[2][recoverable] = [r.kind != ENABLING and r.target not in recoverable
                                            for r in kc.rows]
        return hit[1], nonrec

    def cap_plan(self, marking, pairs):
        key = (marking, None if pairs is None else tuple(pairs))
        hit = self._caps.get(key)
        if hit is None:
            allowed = set(self.labels if pairs is None else pairs)
            apart = [k for k, lab in enumerate(self.labels)
                     if lab not in marking and lab in allowed]
            hit = self._caps[key] = _cap_groups(self, apart)
        return hit


def _segment_closing(e0, e1, u0, u1, n0, n1, L, w0, w1):
    """contact._segment_closing for one point: (dist, rate) of the point e (relative to
    the segment's start) along velocity w."""
    t = (e0 * u0 + e1 * u1) / L
    if 0.0 <= t <= 1.0:
        return e0 * n0 + e1 * n1, w0 * n0 + w1 * n1
    tc = (0.0 if t < 0.0 else 1.0) * L
    r0, r1 = e0 - tc * u0, e1 - tc * u1
    norm = math.sqrt(r0 * r0 + r1 * r1)
    den = max(norm, 1e-300)
    return norm, w0 * (r0 / den) + w1 * (r1 / den)


_GEOMETRY: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


_LAST: list = [None, None]   # (model, its Geometry): the online loop's one model, no lookup


def geometry(model) -> Geometry:
    """The scalar Geometry of a ContactModel (built once per model)."""
    if _LAST[0] is model:
        return _LAST[1]
    g = _GEOMETRY.get(model)
    if g is None:
        g = _GEOMETRY[model] = Geometry(model)
    _LAST[0], _LAST[1] = model, g
    return g


class _Plan:
    """One control's rows for the scalar pipeline: the kept-contact control kc, its rows'
    pair indices, signs and apartness, the kept pairs, the guard's gain rows."""

    def __init__(self, geom, control):
        self.control = control
        self.kc = kc = keeping_contacts(control)
        self.idx = [geom.index[r.pair] for r in kc.rows]
        self.signs = [float(r.sign) for r in kc.rows]
        self.apart = [r.pair not in kc.marking for r in kc.rows]
        self.kept = [geom.index[p] for p in kept_pairs(control)]
        self.ne = ne = kc.n_enabling
        self.gains = [k for k, r in enumerate(kc.rows) if k >= ne and r.delta > 0]
        self.loss0 = kc.rows[0].delta < 0
        self.names = [r.transition for r in kc.rows]


def _cap_groups(geom, apart):
    """The cap's pairs grouped: workpiece vertices (each rotated once) with their fixture
    surfaces, workpiece surfaces (each rotated once) with their fixture vertices."""
    by_v, by_s = {}, {}
    for i in apart:
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = geom.pairs[i]
        if w:
            by_v.setdefault((v0, v1), []).append((d0, d1, u0, u1, n0, n1, L, i))
        else:
            by_s.setdefault((d0, d1, u0, u1, n0, n1, L), []).append((v0, v1, i))
    return (tuple((v, tuple(s)) for v, s in by_v.items()),
            tuple((s, tuple(v)) for s, v in by_s.items()))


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


def cap_one(geom, marking, q, qd, touch_speed, brake_time, pairs=None, force=True,
            ceiling=NO_CAP) -> float:
    """approach.speed_cap for one configuration q and unit-speed command qd (3-tuples),
    as min(cap, ceiling): a caller that will never command more than `ceiling` (mm/s)
    gets the same speed, and the pairs too far to matter below it are not examined."""
    wv, fs = geom.cap_plan(marking, pairs)
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    px, py, ad = qd
    behind = -BEHIND
    hits = []                      # (distance mm, closing rate, pair) of every pair ahead
    for (v0, v1), surfaces in wv:                 # a workpiece vertex, rotated once
        Rv0, Rv1 = c * v0 - s * v1, s * v0 + c * v1
        P0, P1 = x + Rv0, y + Rv1
        w0, w1 = -(px + ad * -Rv1), -(py + ad * Rv0)
        for d0, d1, u0, u1, n0, n1, L, i in surfaces:
            e0, e1 = P0 - d0, P1 - d1
            t = (e0 * u0 + e1 * u1) / L
            if 0.0 <= t <= 1.0:
                rate = w0 * n0 + w1 * n1
                if rate <= 1e-9:
                    continue
                dist = e0 * n0 + e1 * n1
            else:
                tc = L if t > 1.0 else 0.0
                r0, r1 = e0 - tc * u0, e1 - tc * u1
                dist = math.sqrt(r0 * r0 + r1 * r1)
                den = dist if dist > 1e-300 else 1e-300
                rate = w0 * (r0 / den) + w1 * (r1 / den)
                if rate <= 1e-9:
                    continue
            if dist > behind:
                hits.append((dist, rate, i))
    for (d0, d1, u0, u1, n0, n1, L), vertices in fs:   # a workpiece surface, rotated once
        U0, U1 = c * u0 - s * u1, s * u0 + c * u1
        N0, N1 = c * n0 - s * n1, s * n0 + c * n1
        D0, D1 = x + (c * d0 - s * d1), y + (s * d0 + c * d1)
        for v0, v1, i in vertices:
            e0, e1 = v0 - D0, v1 - D1
            t = (e0 * U0 + e1 * U1) / L
            if 0.0 <= t <= 1.0:
                C0, C1 = D0 + t * L * U0, D1 + t * L * U1
                w0, w1 = px + ad * -(C1 - y), py + ad * (C0 - x)
                rate = w0 * N0 + w1 * N1
                if rate <= 1e-9:
                    continue
                dist = e0 * N0 + e1 * N1
            else:
                tc = L if t > 1.0 else 0.0
                C0, C1 = D0 + tc * U0, D1 + tc * U1
                w0, w1 = px + ad * -(C1 - y), py + ad * (C0 - x)
                r0, r1 = e0 - tc * U0, e1 - tc * U1
                dist = math.sqrt(r0 * r0 + r1 * r1)
                den = dist if dist > 1e-300 else 1e-300
                rate = w0 * (r0 / den) + w1 * (r1 / den)
                if rate <= 1e-9:
                    continue
            if dist > behind:
                hits.append((dist, rate, i))
    cap = ceiling
    near = [] if force and geom.impedance is not None else None  # (distance term, pair)
    for dist, rate, i in hits:
        dpos = dist if dist > 0.0 else 0.0
        allowed = (touch_speed + dpos / brake_time) / rate
        if allowed < cap:
            cap = allowed
        if near is not None:
            near.append((dpos / (brake_time * rate), i))
    if near:
        cap = _force_cap_one(geom, marking, q, qd, near, cap)
    return cap


def _force_cap_one(geom, marking, q, qd, near, cap):
    """approach._force_cap for one configuration: the pairs whose distance term is below
    the closing-speed cap, nearest first, each lowered to impact.py's force bound."""
    imp = geom.impedance
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    kept = None
    for far, i in sorted(near):
        if far >= cap:
            break
        if kept is None:
            kept = Kept.of(imp, [_closing_row(geom, k, c, s, x, y)
                                 for k in geom.sorted_pairs(marking)], qd, al)
        kappa = landing_force_rate(kept, _closing_row(geom, i, c, s, x, y))
        if kappa > 0.0:
            bound = imp.limit / kappa + far
            if bound < cap:
                cap = bound
    return cap


def _closing_row(geom, i, c, s, x, y):
    """Pair i's closing speed per q-dot: minus its segment-distance gradient."""
    _, g = geom.segment(i, c, s, x, y)
    return (-g[0], -g[1], -g[2])


def speed_cap(model, marking, Q, qdot, touch_speed: float, brake_time: float,
              pairs=None) -> np.ndarray:
    """approach.speed_cap, scalar for one configuration (the online controllers' cap)."""
    Q = np.asarray(Q, float)
    if Q.size != 3:
        return _speed_cap_batch(model, marking, Q, qdot, touch_speed, brake_time, pairs)
    (q,) = Q.reshape(1, 3).tolist()
    (qd,) = np.asarray(qdot, float).reshape(1, 3).tolist()
    if type(marking) is not frozenset:
        marking = frozenset(marking)
    return np.array([cap_one(geometry(model), marking, q, qd, touch_speed, brake_time,
                             pairs)])


def project_one(geom, marking, q, iters: int = 8):
    """ContactModel.project for one configuration q (3-tuple): q moved onto the contact
    manifold of `marking` by the same Gauss-Newton steps (x and y for one or two pairs, the
    minimum-norm step in (x, y, l alpha) for three or more). Returns a 3-tuple."""
    x, y, al = q
    if not marking:
        return (x, y, al)
    idx = geom.sorted_pairs(marking)
    tol = geom.tol_h
    c, s = math.cos(al), math.sin(al)
    for _ in range(iters):
        ev = [geom.evaluate(i, c, s, x, y) for i in idx]
        if max(abs(e[0]) for e in ev) < tol:
            break
        if len(idx) == 1:                        # closed form: a h / |a|^2
            h, a = ev[0][0], ev[0][1]
            k = h / max(a[0] * a[0] + a[1] * a[1], 1e-300)
            x, y = x - a[0] * k, y - a[1] * k
        elif len(idx) == 2:
            dx, dy = _solve_2x2(ev[0][1], ev[1][1], ev[0][0], ev[1][0])
            x, y = x - dx, y - dy
        else:
            lev = geom.lever
            aw = np.array([(e[1][0], e[1][1], e[1][2] / lev) for e in ev])
            step = np.linalg.pinv(aw) @ np.array([e[0] for e in ev])
            x, y, al = x - step[0], y - step[1], al - step[2] / lev
            c, s = math.cos(al), math.sin(al)
    return (x, y, al)


def _solve_2x2(a, b, ha, hb):
    """contact._solve_2x2 for one system [a_xy; b_xy] x = (ha, hb)."""
    A00, A01, A10, A11 = a[0], a[1], b[0], b[1]
    det = A00 * A11 - A01 * A10
    scale = max(max(abs(A00), abs(A01), abs(A10), abs(A11)) ** 2, 1e-300)
    if abs(det) > 1e-9 * scale:
        return (A11 * ha - A01 * hb) / det, (A00 * hb - A10 * ha) / det
    x = np.linalg.pinv(np.array([[A00, A01], [A10, A11]])) @ np.array([ha, hb])
    return float(x[0]), float(x[1])


def project(model, marking, q, iters: int = 8) -> np.ndarray:
    """model.project(marking, q[None])[0] for one q (3,): the online source's projection."""
    q = np.asarray(q, float).reshape(3)
    if not marking:
        return q.copy()
    return np.array(project_one(geometry(model), marking, q.tolist(), iters))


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
