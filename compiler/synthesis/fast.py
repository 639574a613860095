"""The exact solvers for ONE instance, in plain Python floats: the online controllers' backend.

maxmin_exact and best_direction are vectorised over a batch; on a batch of one their numpy
call overhead (hundreds of array operations of a few elements) costs 0.1-1 ms. The online
controllers solve one instance per decision, so this module solves the same two problems
with scalar code, and hands the rare instances it cannot certify to the batch solvers --
the answer is the batch path's in every case (tests/test_synthesis.py).

Max-min, t* = ||p*||, p* the min-norm point of conv{g_k} (maxmin.py): Wolfe's algorithm.
Keep a corral S (affinely independent rows) and x = sum_S w_i g_i, w > 0, sum w = 1;

    j = argmin_k g_k . x;  stop when x.x - g_j . x <= WOLFE_EPS          (x is optimal)
    else S += j; repeat: y = the affine minimum of S (weights v, sum v = 1);
        v > 0: x = y, next major step;
        else:  move x toward y until a weight vanishes, drop it, repeat.

In R^3 |S| <= 4; |S| = 4 with all v > 0 is the origin inside a tetrahedron (t* = 0). The
result is then re-derived exactly as the batch solver does: u from S's own formula
(vertex g_i/|g_i|, edge foot re-orthogonalised, triangle normal), margin = min_k g_k . u,
and accepted only under the batch's certificate |p| (margin - |p|) >= -EPS_OPT with
|p|^2 > NEAR_ZERO; ||x|| <= WOLFE_ZERO is accepted as t* = 0 (t* <= ||x|| for any x in the
hull, far below tol). Anything else goes to maxmin_exact.

Posture step, max c . u s.t. g_k . u >= d, ||u|| <= 1 (posture.py): constraint generation.
Solve the problem on a working set W of rows (W empty: u = c/|c|) with best_direction's
own candidate enumeration; if the optimum satisfies every row it is the optimum of the
whole problem (a relaxation's optimum that is feasible is optimal), else add the most
violated row to W and repeat. W stays at 1-4 rows, so the enumeration is a few dozen
candidates instead of O(m^3).
"""
from __future__ import annotations

import math
from itertools import combinations

import numpy as np

from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.posture import best_direction
from compiler.synthesis.relax import relax_each
from compiler.synthesis.tolerances import (BALL, EPS_DEGEN, EPS_OPT, EPS_THIN, EPS_ZERO,
                                           NEAR_ZERO, POST_FEAS, POST_ZERO, UNIT_RTOL)

WOLFE_EPS = 1e-15     # Wolfe's stopping test x.x - min_k g_k.x <= WOLFE_EPS (unit rows);
                      # the batch certificate decides afterwards, this only ends the loop
WOLFE_ZERO = 1e-10    # ||x|| at or below this: t* <= ||x|| < tol, infeasible for sure
WOLFE_ITERS = 64      # major + minor steps before giving up (to the batch solver)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _affine(P, S):
    """Weights v (sum 1) of the affine minimum of the rows S, or None when degenerate."""
    if len(S) == 1:
        return [1.0]
    p0 = P[S[0]]
    if len(S) == 2:
        e = _sub(P[S[1]], p0)
        ee = _dot(e, e)
        if not ee > EPS_DEGEN:
            return None
        lam = -_dot(p0, e) / ee
        return [1.0 - lam, lam]
    e1, e2 = _sub(P[S[1]], p0), _sub(P[S[2]], p0)
    if len(S) == 3:
        a11, a22, a12 = _dot(e1, e1), _dot(e2, e2), _dot(e1, e2)
        b1, b2 = -_dot(p0, e1), -_dot(p0, e2)
        det = a11 * a22 - a12 * a12
        if not det > EPS_THIN * a11 * a22 or not a11 > EPS_DEGEN or not a22 > EPS_DEGEN:
            return None
        s = (b1 * a22 - b2 * a12) / det
        t = (a11 * b2 - a12 * b1) / det
        return [1.0 - s - t, s, t]
    e3 = _sub(P[S[3]], p0)                        # four rows: barycentrics of the origin
    n23 = _cross(e2, e3)
    det = _dot(e1, n23)
    if not abs(det) > EPS_THIN:
        return None
    r = (-p0[0], -p0[1], -p0[2])
    s = _dot(r, n23) / det
    t = _dot(e1, _cross(r, e3)) / det
    q = _dot(e1, _cross(e2, r)) / det
    return [1.0 - s - t - q, s, t, q]


def _wolfe(P):
    """(x, S): the min-norm point of conv P and its corral; None if not converged."""
    _, k = min((a * a + b * b + c * c, i) for i, (a, b, c) in enumerate(P))
    S, w, x = [k], [1.0], P[k]
    for _ in range(WOLFE_ITERS):
        x0, x1, x2 = x
        xx = x0 * x0 + x1 * x1 + x2 * x2
        if xx <= WOLFE_ZERO * WOLFE_ZERO:
            return x, S
        gx, j = min((a * x0 + b * x1 + c * x2, i) for i, (a, b, c) in enumerate(P))
        if xx - gx <= WOLFE_EPS or j in S:
            return x, S
        S, w = S + [j], w + [0.0]
        for _ in range(WOLFE_ITERS):
            v = _affine(P, S)
            if v is None:
                return None
            if min(v) > 0.0:
                w = v
                break
            theta, out = min((w[i] / (w[i] - v[i]), i) for i in range(len(S)) if v[i] <= 0.0)
            w = [(1.0 - theta) * a + theta * b for a, b in zip(w, v)]
            keep = [i for i in range(len(S)) if i != out and w[i] > 0.0]
            if not keep:
                return None
            S = [S[i] for i in keep]
            tot = sum(w[i] for i in keep)
            w = [w[i] / tot for i in keep]
        else:
            return None
        if len(S) == 4:                           # the origin inside a tetrahedron
            return (0.0, 0.0, 0.0), S
        x = tuple(sum(wi * P[i][d] for wi, i in zip(w, S)) for d in range(3))
    return None


def _direction(P, S):
    """The batch solver's unit direction for the support S (maxmin._directions_impl)."""
    S = sorted(S)
    gi = P[S[0]]
    if len(S) == 1:
        u = gi
    elif len(S) == 2:
        gj = P[S[1]]
        kii, kjj, kij = _dot(gi, gi), _dot(gj, gj), _dot(gi, gj)
        num = kii - kij
        lam = num / (num + kjj - kij)
        d = _sub(gj, gi)
        u = (gi[0] + lam * d[0], gi[1] + lam * d[1], gi[2] + lam * d[2])
        dd = _dot(d, d)
        for _ in range(2):
            f = _dot(u, d) / dd
            u = (u[0] - f * d[0], u[1] - f * d[1], u[2] - f * d[2])
    else:
        u = _cross(_sub(P[S[1]], gi), _sub(P[S[2]], gi))
        if _dot(u, gi) < 0:
            u = (-u[0], -u[1], -u[2])
    n = math.sqrt(_dot(u, u))
    if not n > EPS_ZERO:
        return None
    return (u[0] / n, u[1] / n, u[2] / n), _dot(gi, (u[0] / n, u[1] / n, u[2] / n))


def maxmin_one(P):
    """(t, u) of max t s.t. g . u >= t, ||u|| <= 1 for the rows P (list of unit 3-tuples),
    exactly the batch solver's answer (maxmin_exact on one instance when uncertified)."""
    return maxmin_one_conflict(P)[:2]


def maxmin_one_conflict(P):
    """maxmin_one and, when t* = 0 is certified by Wolfe's corral (the origin within
    WOLFE_ZERO of its hull), the corral's row indices: a conflict for relax.relax_one."""
    if not P:
        return 0.0, np.zeros(3), None
    res = _wolfe(P)
    if res is not None:
        x, S = res
        if _dot(x, x) <= WOLFE_ZERO * WOLFE_ZERO:
            return 0.0, np.zeros(3), tuple(S)
        if len(S) <= 3:
            du = _direction(P, S)
            if du is not None:
                u, own = du
                u0, u1, u2 = u
                margin = min(a * u0 + b * u1 + c * u2 for a, b, c in P)
                if own * own > NEAR_ZERO and own * (margin - own) >= -EPS_OPT:
                    return max(margin, 0.0), np.array(u), None
    t, u = maxmin_exact(np.array(P)[None])
    return float(t[0]), u[0], None


# --- the posture step ------------------------------------------------------------------
def _candidates(c, chat, W, d):
    """best_direction's candidates built from the rows W (same formulas, same order)."""
    yield chat
    s = math.sqrt(max(1 - d * d, 0.0))
    for g in W:                                   # one plane active, on the sphere
        cg = _dot(c, g)
        w = (c[0] - cg * g[0], c[1] - cg * g[1], c[2] - cg * g[2])
        wn = math.sqrt(_dot(w, w))
        w = (w[0] / wn, w[1] / wn, w[2] / wn) if wn > POST_ZERO else (0.0, 0.0, 0.0)
        yield (d * g[0] + s * w[0], d * g[1] + s * w[1], d * g[2] + s * w[2])
    for gk, gj in combinations(W, 2):             # two planes active, on the sphere
        coef = d / max(1 + _dot(gk, gj), POST_ZERO)
        p0 = (coef * (gk[0] + gj[0]), coef * (gk[1] + gj[1]), coef * (gk[2] + gj[2]))
        dirn = _cross(gk, gj)
        dn = math.sqrt(_dot(dirn, dirn))
        r2 = 1 - _dot(p0, p0)
        if r2 < 0 or dn <= POST_ZERO:
            continue
        sg = math.sqrt(r2) * (1.0 if _dot(c, dirn) >= 0 else -1.0) / dn
        yield (p0[0] + sg * dirn[0], p0[1] + sg * dirn[1], p0[2] + sg * dirn[2])
    for gk, gj, gi in combinations(W, 3):         # three planes meet inside the ball
        n = _cross(gj, gi)
        det = _dot(gk, n)
        if not abs(det) > POST_ZERO:
            continue
        # Cramer's rule for [gk; gj; gi] u = (d, d, d)
        r = (d, d, d)
        cols = [(gk[0], gj[0], gi[0]), (gk[1], gj[1], gi[1]), (gk[2], gj[2], gi[2])]
        u = []
        for a in range(3):
            M = [list(col) for col in cols]
            M[a] = list(r)
            u.append(_dot(M[0], _cross(M[1], M[2])) / det)
        yield tuple(u)


def _best_on(c, chat, W, d):
    best, best_val = None, -math.inf
    for u in _candidates(c, chat, W, d):
        if math.sqrt(_dot(u, u)) > 1 + BALL:
            continue
        if any(_dot(g, u) < d - POST_FEAS for g in W):
            continue
        val = _dot(c, u)
        if val > best_val:
            best, best_val = u, val
    return best


def posture_one(c, P, d):
    """max c . u s.t. g . u >= d (g in P), ||u|| <= 1: best_direction's answer (unit u)."""
    c = tuple(float(v) for v in c)
    cn = math.sqrt(_dot(c, c))
    chat = (c[0] / cn, c[1] / cn, c[2] / cn) if cn > POST_ZERO else (0.0, 0.0, 0.0)
    W = []
    for _ in range(len(P) + 1):
        u = _best_on(c, chat, W, d)
        if u is None:
            break
        worst = min(range(len(P)), key=lambda k: _dot(P[k], u)) if P else None
        if worst is None or _dot(P[worst], u) >= d - POST_FEAS:
            n = math.sqrt(_dot(u, u))
            return np.array(u) / n if n > 0 else np.zeros(3)
        if P[worst] in W:
            break
        W.append(P[worst])
    G = np.array(P, float).reshape(1, len(P), 3)
    return best_direction(np.asarray(c)[None], G, np.ones((1, len(P)), bool),
                          np.array([d]))[0]


# --- the backend -----------------------------------------------------------------------
def _rows(G, valid):
    rows = G[valid].tolist()
    for g in rows:                                # maxmin_exact rescales non-unit rows
        if abs(_dot(g, g) - 1.0) > UNIT_RTOL:
            return None
    return [tuple(g) for g in rows]


class ExactOne:
    """pipeline backend: the exact solvers instance by instance in scalar code (see above)."""

    name = "exact"

    @staticmethod
    def _one(G):
        P = _rows(G, np.ones(len(G), bool))
        if P is None:
            t, u = maxmin_exact(G[None])
            return float(t[0]), u[0], None
        return maxmin_one_conflict(P)

    def solve(self, G, valid):
        t, u = np.zeros(len(G)), np.zeros((len(G), 3))
        for n in range(len(G)):
            P = _rows(G[n], valid[n])
            if P is None:
                tn, un = maxmin_exact(G[n][None], valid[n][None])
                t[n], u[n] = tn[0], un[0]
            else:
                t[n], u[n] = maxmin_one(P)
        return t, u

    def relax(self, G, valid, nonrec, tol, ne=1):
        return relax_each(self._one, G, valid, nonrec, tol, ne)

    @staticmethod
    def posture(c, G, valid, d):
        return np.array([posture_one(c[n], [tuple(g) for g in G[n][valid[n]].tolist()],
                                     float(d[n])) for n in range(len(G))]).reshape(len(G), 3)
