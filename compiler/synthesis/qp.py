"""The DAQP backend: both optimisation steps of the pipeline as small QPs for DAQP, the
dual active-set solver made for embedded MPC (Arnström, Bemporad, Axehill 2022).

Max-min. max t s.t. G u >= t, ||u|| <= 1. When t* > 0, scaling v = u / t turns it into

    min 1/2 ||v||^2  s.t.  G v >= 1,        u* = v*/||v*||,  t* = 1/||v*||,

a QP in 3 variables and m rows; the QP is infeasible exactly when t* = 0 (no v with every
g_k . v > 0). DAQP reports infeasibility itself (exitflag -1) -- but also, wrongly, for
0 < t* < ~3e-6, where ||v*|| = 1/t* > 3e5 (measured on the near-zero family of
tests/test_synthesis.py). A relaxation decision (t* > tol = 1e-9?) in that band would
differ from the tables', so every "infeasible" answer is confirmed by the exact scalar
solver (fast.maxmin_one, ~10 us): the decision is the tables' in every case.

Posture step. max c . u s.t. G u >= d, ||u|| <= 1. With the ball's multiplier nu the KKT
conditions are c + G^T mu = 2 nu u, so for lambda = 2 nu > 0 the optimum solves the
projection QP

    u(lambda) = argmin 1/2 lambda ||u||^2 - c . u  s.t.  G u >= d   (= Proj_{Gu>=d}(c/lambda)),

and ||u(lambda)|| is continuous and non-increasing in lambda: the answer is the lambda with
||u(lambda)|| = 1 (nu > 0), or, when ||u(lambda)|| < 1 already as lambda -> 0, the LP
optimum inside the ball (nu = 0: three planes meet inside it; best_direction returns it
scaled to unit length, so does this). The 1-D search is exact per active set: with
the active rows A of u(lambda), u(lambda) = u_A + w / lambda, u_A = G_A^+ d (the min-norm
point of the active planes), w = (I - P_A) c (c in their null space), orthogonal, so

    ||u(lambda)|| = 1  <=>  lambda = ||w|| / sqrt(1 - ||u_A||^2),

one re-solve confirms the active set (a bracketed geometric bisection is the safeguard).
Start: lambda = ||c|| (u = c/||c|| when no row is active).

Relaxation and guard are the pipeline's (relax.relax_one over the drop sets, guard.py), so
the backend makes the tables' decisions up to solver accuracy (tests/test_synthesis.py:
u within 1e-5 of the exact solver where t* > 1e-3).

Measured (benchmarks/bench_synthesis.py, section "online"; 322 feasible max-min instances
of the dual peg's rows, m = 1..12; 2 shared cores under load, December 2026), per solve,
median / p99 in us: DAQP 16.2 / 73; the exact scalar solver (fast.maxmin_one) 17.5 / 74;
Clarabel's Python API without cvxpy (same QP, built per solve) 174 / 4,418; OSQP (set up
once per m, A updated, eps 1e-9) 716 / 5,179 and |dt| up to 5e-3; cvxpy + Clarabel (DPP
re-solve) 2,252 / 14,444. Per decision (max-min, relaxation, posture): DAQP 105 / 4,229,
exact 69 / 4,030, cvxpy + Clarabel 4,714 / 570,369. See docs/synthesis.md.
"""
from __future__ import annotations

import math

import numpy as np

from compiler.synthesis.fast import maxmin_one_conflict
from compiler.synthesis.relax import relax_each

INF = 1e30            # DAQP's "no upper bound"
PRIMAL_TOL = 1e-10    # DAQP's primal feasibility tolerance (default 1e-6: too loose for the
                      # 1e-5 agreement with the exact solver near the relaxation threshold)
ACTIVE = 1e-12        # |dual| above this: the row is active at u(lambda)
UNIT = 1e-10          # | ||u(lambda)|| - 1 | below this ends the lambda search
LAMBDA_ITERS = 60     # lambda updates before settling for the last iterate
TINY_LAMBDA = 1e-9    # lambda / ||c|| below this: the optimum is inside the ball (nu = 0)


def _daqp():
    import daqp  # imported here: the table path must not need it
    return daqp


def maxmin_daqp(G):
    """(t, u) of max t s.t. G u >= t, ||u|| <= 1 for rows G (k, 3) through DAQP."""
    return maxmin_daqp_conflict(G)[:2]


def maxmin_daqp_conflict(G):
    """maxmin_daqp and, for a confirmed t* = 0, the exact solver's conflict (relax_one)."""
    k = len(G)
    if not k:
        return 0.0, np.zeros(3), None
    x, _, flag, _ = _daqp().solve(np.eye(3), np.zeros(3), np.ascontiguousarray(G, float),
                                   np.full(k, INF), np.ones(k), primal_tol=PRIMAL_TOL)
    if flag != 1:                       # -1: infeasible -- or t* below ~3e-6 (see above)
        return maxmin_one_conflict([tuple(g) for g in np.asarray(G, float).tolist()])
    n = math.sqrt(float(x @ x))
    if not n > 0 or not math.isfinite(n):
        return 0.0, np.zeros(3), None
    return 1.0 / n, x / n, None


def _closed_form(G, active, c, d):
    """lambda with ||u_A + w/lambda|| = 1 for the active rows, None without a null space."""
    GA = G[active]
    if len(GA):
        pinv = np.linalg.pinv(GA)
        uA = pinv @ np.full(len(GA), d)
        w = c - pinv @ (GA @ c)
    else:
        uA, w = np.zeros(3), c
    wn, ua = float(np.linalg.norm(w)), float(uA @ uA)
    if wn <= 1e-12 or ua >= 1.0:
        return None
    return wn / math.sqrt(1.0 - ua)


def posture_daqp(c, G, d):
    """max c . u s.t. G u >= d, ||u|| <= 1 (the posture step) through DAQP, unit u."""
    c = np.asarray(c, float)
    cn = float(np.linalg.norm(c))
    if not cn > 0:
        return np.zeros(3)
    G = np.ascontiguousarray(G, float).reshape(-1, 3)
    k = len(G)
    if not k:
        return c / cn
    daqp = _daqp()
    lo, hi = 0.0, math.inf
    lam = cn
    u = None
    for _ in range(LAMBDA_ITERS):
        x, _, flag, info = daqp.solve(lam * np.eye(3), -c, G, np.full(k, INF), np.full(k, d),
                                      primal_tol=PRIMAL_TOL)
        if flag != 1:
            return np.zeros(3) if u is None else u / np.linalg.norm(u)
        u = x
        n = float(np.linalg.norm(u))
        if abs(n - 1.0) <= UNIT:
            break
        if n > 1.0:
            lo = lam
        else:
            hi = lam
        prop = _closed_form(G, np.abs(info["lam"]) > ACTIVE, c, d)
        if prop is not None and lo < prop < hi and prop != lam:
            lam = prop
        elif n < 1.0 and lo == 0.0:     # still inside the ball: smaller lambda
            if lam < TINY_LAMBDA * cn:
                break                   # nu = 0: the optimum is inside the ball
            lam /= 16.0
        elif hi == math.inf:
            lam *= 16.0
        else:
            lam = math.sqrt(lo * hi)
    n = float(np.linalg.norm(u))
    return u / n if n > 0 else np.zeros(3)


class Daqp:
    """pipeline backend: DAQP for the max-min (with relax.relax_one) and the posture step."""

    name = "daqp"

    def solve(self, G, valid):
        t, u = np.zeros(len(G)), np.zeros((len(G), 3))
        for n in range(len(G)):
            if valid[n, 0]:            # a dead instance (zero enabling row) is not solved
                t[n], u[n] = maxmin_daqp(G[n][valid[n]])
        return t, u

    def relax(self, G, valid, nonrec, tol, ne=1):
        return relax_each(maxmin_daqp_conflict, G, valid, nonrec, tol, ne)

    @staticmethod
    def posture(c, G, valid, d):
        return np.array([posture_daqp(c[n], G[n][valid[n]], float(d[n]))
                         for n in range(len(G))]).reshape(len(G), 3)
