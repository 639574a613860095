"""The posture objective: after the max-min margin t*, turn toward the goal orientation.

The max-min of eq. (20) is local: it picks, among the commands that enable the wanted
transition and disable the others, the one farthest from every hyperplane, and says
nothing about the orientation the part will have when the next state is entered. On the
dual peg that orientation decides everything: a leg 2.28 cm wide passes the 2.36 cm hole's
far corner only below 15 deg of tilt, and the max-min keeps turning the casing away from
upright (docs/experiments.md). The posture objective is lexicographic: first t*, the
max-min margin; then, among the commands that keep every kept row at margin >=
POSTURE_RHO * t*, the one that best follows the max-min direction plus a rotation toward
the goal orientation (weight POSTURE_WEIGHT, faded in over POSTURE_BAND of remaining
tilt). The paper's own commands do this by hand: (39) adds a counter-clockwise rotation
to the slide, (40) is dominated by rotation.

numpy only: best_direction is the exact solver of the step (the table path's); the online
backends of pipeline.py solve the same problem their own way.
"""
from __future__ import annotations

import itertools

import numpy as np

from compiler.synthesis.controls import ZERO_ROW
from compiler.synthesis.tolerances import BALL, POST_FEAS, POST_ZERO, TINY

POSTURE_RHO = 0.5
POSTURE_WEIGHT = 1.0
POSTURE_BAND = np.radians(5.0)


def posture_target(u_star, Q, alpha_goal, P):
    """The objective c = u* + w e_alpha toward alpha_goal, in the kept contacts' tangent space.

    w = POSTURE_WEIGHT * clip((alpha_goal - alpha) / POSTURE_BAND, -1, 1); u_star (N, 3) the
    max-min directions, Q (N, 3) the configurations, P (N, 3, 3) the tangent projector or None.
    """
    rot = np.clip((alpha_goal - Q[:, 2]) / POSTURE_BAND, -1.0, 1.0) * POSTURE_WEIGHT
    c = u_star + rot[:, None] * np.array([0.0, 0.0, 1.0])
    return c if P is None else np.einsum("nij,nj->ni", P, c)


def posture_problem(G, dropped, t):
    """The step's constraints: valid (N, m) -- nonzero rows not dropped -- and the margins
    d = POSTURE_RHO * max(t*, 0) (N,) every valid row must keep."""
    valid = (np.linalg.norm(G, axis=-1) > ZERO_ROW) & ~dropped
    d = POSTURE_RHO * np.maximum(np.asarray(t, float), 0.0)
    return valid, d


# maximise c . u  s.t.  g_k . u >= d (valid k), ||u|| <= 1. A linear objective over a convex
# set: the optimum is a vertex of the active set, and in R^3 there are four kinds --
#   c/||c||                                   (no constraint active, on the sphere),
#   d g + sqrt(1 - d^2) w,  w = unit(c - (c.g) g)            (one plane, on the sphere),
#   p0 +- sqrt(1 - |p0|^2) unit(g_k x g_j),  p0 = d (g_k + g_j) / (1 + g_k.g_j)
#                                              (two planes, on the sphere; sign toward c),
#   the meeting point of three planes          (inside the ball).
# Every candidate is built in closed form, vectorised over the batch, and the best feasible
# one is kept. O(m^3) candidates: fine for the m <= 12 of the tasks.
def best_direction(c, G, valid, d):
    """maximise c . u  subject to  G[k] . u >= d (valid rows k),  ||u|| <= 1, exactly.

    c (N, 3) objective, G (N, m, 3) unit rows, valid (N, m), d (N,) >= 0 margins for which
    the problem is feasible. Returns the optimal u (N, 3) scaled to unit length (a
    direction; the speed sets |qdot|); zeros where no candidate is feasible.
    """
    c, G = np.asarray(c, float), np.asarray(G, float)
    N, m, _ = G.shape
    valid = np.asarray(valid, bool)
    d = np.asarray(d, float)
    best_val = np.full(N, -np.inf)
    best_u = np.zeros((N, 3))
    cn = np.linalg.norm(c, axis=-1, keepdims=True)
    chat = np.where(cn > POST_ZERO, c / np.maximum(cn, TINY), 0.0)

    def consider(u):
        ok = np.linalg.norm(u, axis=-1) <= 1 + BALL
        dots = np.einsum("nmi,ni->nm", G, u)
        ok &= np.all((dots >= d[:, None] - POST_FEAS) | ~valid, axis=1)
        val = np.einsum("ni,ni->n", c, u)
        better = ok & (val > best_val)
        best_val[better] = val[better]
        best_u[better] = u[better]

    consider(chat.copy())
    rows = range(m)
    for k in rows:                                  # one plane active, on the sphere
        g = G[:, k]
        w = c - np.einsum("ni,ni->n", c, g)[:, None] * g
        wn = np.linalg.norm(w, axis=-1, keepdims=True)
        w = np.where(wn > POST_ZERO, w / np.maximum(wn, TINY), 0.0)
        s = np.sqrt(np.maximum(1 - d * d, 0.0))[:, None]
        u = d[:, None] * g + s * w
        u[~valid[:, k]] = 0.0
        consider(u)
    for k, j in itertools.combinations(rows, 2):    # two planes active, on the sphere
        gk, gj = G[:, k], G[:, j]
        rho = np.einsum("ni,ni->n", gk, gj)
        coef = d / np.maximum(1 + rho, POST_ZERO)
        p0 = coef[:, None] * (gk + gj)
        dirn = np.cross(gk, gj)
        dn = np.linalg.norm(dirn, axis=-1, keepdims=True)
        dirn = np.where(dn > POST_ZERO, dirn / np.maximum(dn, TINY), 0.0)
        r2 = 1 - np.einsum("ni,ni->n", p0, p0)
        s = np.sqrt(np.maximum(r2, 0.0))
        sign = np.where(np.einsum("ni,ni->n", c, dirn) >= 0, 1.0, -1.0)
        u = p0 + (sign * s)[:, None] * dirn
        u[~(valid[:, k] & valid[:, j]) | (r2 < 0) | (dn[:, 0] <= POST_ZERO)] = 0.0
        consider(u)
    for k, j, i in itertools.combinations(rows, 3):  # three planes meet inside the ball
        M = np.stack([G[:, k], G[:, j], G[:, i]], 1)
        det = np.linalg.det(M)
        okd = np.abs(det) > POST_ZERO
        u = np.zeros((N, 3))
        if okd.any():
            u[okd] = np.linalg.solve(M[okd], np.repeat(d[okd, None], 3, 1)[..., None])[..., 0]
        u[~(valid[:, k] & valid[:, j] & valid[:, i]) | ~okd] = 0.0
        consider(u)
    n = np.linalg.norm(best_u, axis=-1, keepdims=True)
    return np.where(n > 0, best_u / np.maximum(n, TINY), 0.0)
