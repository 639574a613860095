"""Progress-first direction: the fastest approach to the wanted transition that keeps every
unwanted one excluded by a margin delta.

    maximise  g_0 . u    subject to  g_k . u >= delta (k >= 1),  ||u|| <= 1

g_0 is the enabling row, g_k the kept disabling rows (unit vectors in u-space). The max-min
of eq. (20) maximises the *smallest* margin, so it trades progress toward the wanted event
for distance from hyperplanes of transitions the geometry may not even allow yet (a peg
tilted on its corner is driven to rotate ever faster to keep its bottom face from a corner
it cannot reach while tilted). With delta = min(DELTA, t*/2), t* the max-min margin, the
max-min solution is feasible, so this problem always is.

Exact in 3-D: the optimum is u = g_0, or lies on the sphere with one or two planes active,
or at the meeting point of three planes inside the ball. Every candidate is built in closed
form, vectorised over the batch, and the best feasible one is taken.
"""
from __future__ import annotations

import itertools

import numpy as np

DELTA = 0.1


def progress_direction(G, valid, t_star, delta=DELTA):
    """G (N, m, 3) unit rows, rows[0] enabling; valid (N, m); t_star (N,) max-min margins.

    Returns (u (N, 3), d (N,)): the direction and the margin delta used. Where t_star <= 0
    (nothing strictly feasible), u is zero.
    """
    G = np.asarray(G, float)
    d = np.minimum(delta, 0.5 * np.asarray(t_star, float))
    valid = np.asarray(valid, bool).copy()
    valid[:, 0] = False                              # the objective row is not a constraint
    u = best_direction(G[:, 0], G, valid, d)
    u[np.asarray(t_star) <= 0] = 0.0
    return u, d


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
    eps = 1e-10
    cn = np.linalg.norm(c, axis=-1, keepdims=True)
    chat = np.where(cn > 1e-12, c / np.maximum(cn, 1e-300), 0.0)

    def consider(u):
        ok = np.linalg.norm(u, axis=-1) <= 1 + 1e-9
        dots = np.einsum("nmi,ni->nm", G, u)
        ok &= np.all((dots >= d[:, None] - eps) | ~valid, axis=1)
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
        w = np.where(wn > 1e-12, w / np.maximum(wn, 1e-300), 0.0)
        s = np.sqrt(np.maximum(1 - d * d, 0.0))[:, None]
        u = d[:, None] * g + s * w
        u[~valid[:, k]] = 0.0
        consider(u)
    for k, j in itertools.combinations(rows, 2):    # two planes active, on the sphere
        gk, gj = G[:, k], G[:, j]
        rho = np.einsum("ni,ni->n", gk, gj)
        coef = d / np.maximum(1 + rho, 1e-12)
        p0 = coef[:, None] * (gk + gj)
        dirn = np.cross(gk, gj)
        dn = np.linalg.norm(dirn, axis=-1, keepdims=True)
        dirn = np.where(dn > 1e-12, dirn / np.maximum(dn, 1e-300), 0.0)
        r2 = 1 - np.einsum("ni,ni->n", p0, p0)
        s = np.sqrt(np.maximum(r2, 0.0))
        sign = np.where(np.einsum("ni,ni->n", c, dirn) >= 0, 1.0, -1.0)
        u = p0 + (sign * s)[:, None] * dirn
        u[~(valid[:, k] & valid[:, j]) | (r2 < 0) | (dn[:, 0] <= 1e-12)] = 0.0
        consider(u)
    for k, j, i in itertools.combinations(rows, 3):  # three planes meet inside the ball
        M = np.stack([G[:, k], G[:, j], G[:, i]], 1)
        det = np.linalg.det(M)
        okd = np.abs(det) > 1e-12
        u = np.zeros((N, 3))
        if okd.any():
            u[okd] = np.linalg.solve(M[okd], np.repeat(d[okd, None], 3, 1)[..., None])[..., 0]
        u[~(valid[:, k] & valid[:, j] & valid[:, i]) | ~okd] = 0.0
        consider(u)
    n = np.linalg.norm(best_u, axis=-1, keepdims=True)
    return np.where(n > 0, best_u / np.maximum(n, 1e-300), 0.0)
