"""The max-min problem (20)-(21), exactly: the min-norm point of the rows' convex hull.

With the unit rows g_k of compiler.synthesis.controls (u = W q-dot, W = diag(1, 1, l)):

    maximize t  subject to  g_k . u >= t  (k = 1..m),   ||u|| <= 1.

u = 0, t = 0 is always feasible, so t* >= 0. By duality (Gilbert, Wolfe)

    t* = dist(0, conv{g_k}) = ||p*||,   u* = p* / ||p*||      when 0 is not in the hull,
    t* = 0, u* = 0                                             when it is.

The problem equals the paper's (20)-(21) whenever t* > 0 (the optimum then lies on the
sphere ||u|| = 1). The command is strictly feasible -- the chosen transition enabled (17),
every other disabled (18, 19), with a margin -- exactly when t* > tol; t <= tol is
infeasible (never "t < 0": the SOCP cannot return a negative optimum).

maxmin_exact: the min-norm point of the hull, by enumerating supports. In R^3 a nonzero
p* lies on a face of dimension <= 2, so it is the min-norm point of the convex hull of
one, two or three rows, and t* = min over supports S of dist(0, conv S). Every quantity
comes from the Gram matrix K = G G^T, so the enumeration is a few elementwise array
operations on (N, #supports), vectorised over a whole batch. The winner is then checked
in coordinates: u = p/||p||, margin = min_k g_k . u; the optimality condition
p . (g_k - p) >= -eps for all k certifies it. Uncertified instances with margin > -eps
(near-degenerate, t ~ 0) fall back to the max over every support's direction of
min_k g_k . u, which is exact because the optimal direction is among them.

numpy only (the table path and the runtime import it; the cvxpy reference is reference.py).
"""
from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import numpy as np

from compiler.synthesis.tolerances import (BIG, CHUNK, EPS_DEGEN, EPS_OPT, EPS_THIN, EPS_ZERO,
                                           NEAR_ZERO, SLACK, TIE, TIES, UNIT_RTOL)


@functools.lru_cache(maxsize=None)
def supports_of(m: int):
    """Index tables of every support of 1, 2, 3 rows out of m, in that order."""
    i2, j2 = (np.array(v, dtype=np.intp).reshape(-1) for v in
              zip(*itertools.combinations(range(m), 2))) if m >= 2 else (np.zeros(0, np.intp),) * 2
    if m >= 3:
        i3, j3, k3 = (np.array(v, dtype=np.intp) for v in zip(*itertools.combinations(range(m), 3)))
    else:
        i3 = j3 = k3 = np.zeros(0, np.intp)
    rows = np.concatenate([np.stack([np.arange(m)] * 3, 1),
                           np.stack([i2, j2, j2], 1), np.stack([i3, j3, k3], 1)]).astype(np.intp)
    pair = np.zeros((m, m), np.intp)
    pair[i2, j2] = np.arange(len(i2))
    member = np.zeros((len(rows), m), bool)
    member[np.arange(len(rows))[:, None], rows] = True
    return {"m": m, "i2": i2, "j2": j2, "i3": i3, "j3": j3, "k3": k3, "rows": rows,
            "p_ij": pair[i3, j3], "p_ik": pair[i3, k3], "p_jk": pair[j3, k3],
            "member": member, "member_f": member.astype(np.float64), "n1": m, "n2": len(i2), "n3": len(i3)}


def support_table(G, valid, sup, slack=0.0):
    """Squared distance from 0 to conv(S) for each support S whose foot lies inside it.

    Support-major layout (C, n), so that gathers run along contiguous rows. Returns
    (d2, lam, s, t): d2 (C, n) is >= BIG where the affine foot falls outside S, S is
    degenerate, or S touches an invalid row; lam (C2, n) and s, t (C3, n) are the affine
    coordinates of the foot on the edges and triangles (see _directions).
    """
    n, m, _ = G.shape
    Gt = np.ascontiguousarray(G.transpose(2, 1, 0))                 # (3, m, n)
    d = np.einsum("dmn,dmn->mn", Gt, Gt)                            # K_ii (m, n)
    parts = [d]
    lam = s = t = None
    i2, j2 = sup["i2"], sup["j2"]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if sup["n2"]:
            kp = (Gt[0].take(i2, 0) * Gt[0].take(j2, 0) + Gt[1].take(i2, 0) * Gt[1].take(j2, 0)
                  + Gt[2].take(i2, 0) * Gt[2].take(j2, 0))         # K_ij over pairs (C2, n)
            # edges: p = g_i + lam (g_j - g_i), lam = (K_ii - K_ij) / |g_j - g_i|^2
            kii, kjj = d.take(i2, 0), d.take(j2, 0)
            num = kii - kp
            dd = num + kjj - kp
            lam = num / dd
            bad = ~((dd > EPS_DEGEN * (kii + kjj)) & (lam > -slack) & (lam < 1.0 + slack))
            parts.append(np.maximum(kii - lam * num, 0.0) + bad * BIG)
        # triangles: p = g_i + s e1 + t e2, e1 = g_j - g_i, e2 = g_k - g_i, p . e1 = p . e2 = 0
        if sup["n3"]:
            kii = d.take(sup["i3"], 0)
            kij, kik, kjk = kp.take(sup["p_ij"], 0), kp.take(sup["p_ik"], 0), kp.take(sup["p_jk"], 0)
            b1, b2 = kii - kij, kii - kik                      # -g_i . e1, -g_i . e2
            kjj, kkk = d.take(sup["j3"], 0), d.take(sup["k3"], 0)
            a11 = kjj - kij + b1                               # e1 . e1
            a22 = kkk - kik + b2                               # e2 . e2
            a12 = kjk - kij + b2                               # e1 . e2
            det = a11 * a22 - a12 * a12
            s = (b1 * a22 - b2 * a12) / det
            t = (a11 * b2 - a12 * b1) / det
            bad = ~((a11 > EPS_DEGEN * (kii + kjj)) & (a22 > EPS_DEGEN * (kii + kkk))
                    & (det > EPS_THIN * a11 * a22) & (s > -slack) & (t > -slack)
                    & (s + t < 1.0 + slack))
            parts.append(np.maximum(kii - s * b1 - t * b2, 0.0) + bad * BIG)
    d2 = np.concatenate(parts, axis=0)
    np.nan_to_num(d2, copy=False, nan=BIG, posinf=BIG, neginf=BIG)
    if valid is not None and not valid.all():
        d2 += (sup["member_f"] @ (~valid).T.astype(np.float64)) * BIG
    return d2, lam, s, t


def _directions(G, tab, sup, which, rows_of=None):
    with np.errstate(all="ignore"):   # degenerate supports give nan/inf, zeroed at the end
        return _directions_impl(G, tab, sup, which, rows_of)


def _directions_impl(G, tab, sup, which, rows_of=None):
    """Unit direction u (n, 3) of support which[n] for instance n, computed stably.

    vertex: g_i/|g_i|; edge: the foot p = g_i + lam (g_j - g_i), re-orthogonalised against
    g_j - g_i (so g_i.u = g_j.u to rounding even when p is tiny); triangle: the plane
    normal (g_j - g_i) x (g_k - g_i), oriented towards g_i. rows_of[n] is the row of the
    table arrays belonging to G[n] (default n). Where the foot is the origin, u = 0.
    """
    _, lam, _, _ = tab
    n = len(which)
    ar = np.arange(n)
    tr = ar if rows_of is None else rows_of
    m, n2 = sup["n1"], sup["n2"]
    rows = sup["rows"][which]
    gi, gj, gk = (G[ar, rows[:, r]] for r in range(3))
    u = gi.copy()
    e = (which >= m) & (which < m + n2)
    if e.any():
        le = lam[which[e] - m, tr[e]][:, None]
        d = gj[e] - gi[e]
        pe = gi[e] + le * d
        dd = np.einsum("nd,nd->n", d, d)[:, None]
        for _ in range(2):
            pe = pe - np.einsum("nd,nd->n", pe, d)[:, None] / dd * d
        u[e] = pe
    f = which >= m + n2
    if f.any():
        nf = np.cross(gj[f] - gi[f], gk[f] - gi[f])
        side = np.einsum("nd,nd->n", nf, gi[f])
        u[f] = nf * np.where(side < 0, -1.0, 1.0)[:, None]
    norm = np.sqrt(np.einsum("nd,nd->n", u, u))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        u = u / norm[:, None]
    u[~(norm > EPS_ZERO) | ~np.isfinite(u).all(1)] = 0.0
    return u


def _margins(G, valid, u):
    proj = np.einsum("nmd,nd->nm", G, u)
    if valid is not None:
        proj = np.where(valid, proj, np.inf)
    return proj.min(axis=1)


class Pick(NamedTuple):
    """The argmin support of each instance of a block (see _pick)."""

    margin: np.ndarray     # (n,) min_k g_k . u over the valid rows; 0 where zero
    u: np.ndarray          # (n, 3) the support's unit direction; 0 where zero
    certified: np.ndarray  # (n,) bool: the optimality condition holds (u is optimal)
    none: np.ndarray       # (n,) bool: no valid row at all
    dmin: np.ndarray       # (n,) the smallest squared distance of the table
    own: np.ndarray        # (n,) |p| = g_i . u for the support's own first row


def _pick(G, valid, tab, sup, allowed=None) -> Pick:
    """The argmin support, its direction and margin, and whether it is certified optimal."""
    n, m, _ = G.shape
    d2 = tab[0]
    if allowed is not None:
        d2 = d2 + (~allowed * BIG)[:, None]
    best = np.argmin(d2, axis=0)
    ar = np.arange(n)
    dmin = d2[best, ar]
    none = ~(dmin < BIG / 2)                                        # no valid row at all
    u = _directions(G, tab, sup, best)
    # |p| = g_i . u for the support's own first row (all its rows tie)
    own = np.einsum("nd,nd->n", G[ar, sup["rows"][best, 0]], u)
    zero = ~(own > EPS_ZERO) | none
    u[zero] = 0.0
    margin = _margins(G, valid, u)
    margin[zero] = 0.0
    # optimality condition p . (g_k - p) >= -eps for every valid k, p = |p| u
    certified = ~zero & (own * (margin - own) >= -EPS_OPT) & (dmin > NEAR_ZERO)
    return Pick(margin, u, certified, none, dmin, own)


def _fallback(G, valid, tab, sup, idx, allowed=None):
    """Exact by brute force: the best of every support's direction (used when uncertified)."""
    n, m, _ = G.shape
    C = len(sup["rows"])
    which = np.tile(np.arange(C), n)
    inst = np.repeat(np.arange(n), C)
    U = _directions(G[inst], tab, sup, which, np.repeat(idx, C))
    marg = _margins(G[inst], None if valid is None else valid[inst], U).reshape(n, C)
    usable = np.ones((n, C), bool)
    if valid is not None:   # a support touching an invalid row is not a direction here
        usable &= ~((~valid).astype(np.float64) @ sup["member_f"].T > 0)
    if allowed is not None:
        usable &= allowed
    marg = np.where(usable, marg, -np.inf)
    best = np.argmax(marg, axis=1)
    ar = np.arange(n)
    return marg[ar, best], U.reshape(n, C, 3)[ar, best]


def _repair(G, valid, sup, allowed, tab=None):
    """Re-rank near-ties in coordinates: the supports within TIE of the smallest distance
    (feet allowed SLACK outside their simplex), each direction's own margin, the best one.

    Rounding in the Gram distances (~1e-16) can rank a support whose foot lies on the
    optimal face's boundary above the face itself; the optimal support is always among
    these near-ties. Returns margin, u, own (= |p| of the chosen support).
    """
    n = len(G)
    if tab is None:
        tab = support_table(G, valid, sup, slack=SLACK)
    d2 = tab[0] if allowed is None else tab[0] + (~allowed * BIG)[:, None]
    C = d2.shape[0]
    K = min(C, TIES)
    cand = np.argpartition(d2, K - 1, axis=0)[:K] if K < C else np.broadcast_to(
        np.arange(C)[:, None], (C, n))
    dc = np.take_along_axis(d2, cand, axis=0)                      # (K, n)
    ok = dc <= dc.min(axis=0) + TIE
    ok &= dc < BIG / 2
    which = cand.T.reshape(-1)
    inst = np.repeat(np.arange(n), K)
    U = _directions(G[inst], tab, sup, which, inst)
    vi = None if valid is None else valid[inst]
    marg = _margins(G[inst], vi, U).reshape(n, K)
    own = np.einsum("nd,nd->n", G[inst, sup["rows"][which, 0]], U).reshape(n, K)
    marg = np.where(ok.T & (np.abs(U).sum(1).reshape(n, K) > 0), marg, -np.inf)
    best = np.argmax(marg, axis=1)
    ar = np.arange(n)
    m_best = marg[ar, best]
    m_best[~np.isfinite(m_best)] = 0.0
    return m_best, U.reshape(n, K, 3)[ar, best], own[ar, best], tab


def solve_block(G, valid, tab, sup, allowed=None, tab_slack=None):
    """(t, u) of one block given its support table; t >= 0, u = 0 where t = 0.

    tab_slack: the same block's table built with slack=SLACK, when the caller re-solves
    the block many times (relaxation); built on demand otherwise.
    """
    pick = _pick(G, valid, tab, sup, allowed)
    margin, u = pick.margin, pick.u
    redo = ~pick.certified & ~pick.none
    if redo.any():
        ri = np.flatnonzero(redo)
        vr = None if valid is None else valid[ri]
        ts = None if tab_slack is None else tuple(None if a is None else a[:, ri]
                                                   for a in tab_slack)
        mr, ur, own_r, tab_r = _repair(G[ri], vr, sup, allowed, ts)
        better = mr > margin[ri]
        margin[ri[better]], u[ri[better]] = mr[better], ur[better]
        # still not certified but strictly positive: brute force over every support
        cert_r = own_r * (mr - own_r) >= -EPS_OPT
        last = (mr > 0) & ~cert_r
        if last.any():
            li = np.flatnonzero(last)
            vl = None if vr is None else vr[li]
            mf, uf = _fallback(G[ri[li]], vl, tab_r, sup, li, allowed)
            better = mf > margin[ri[li]]
            margin[ri[li][better]], u[ri[li][better]] = mf[better], uf[better]
    t = np.maximum(margin, 0.0)
    u[t <= 0.0] = 0.0
    return t, u


def maxmin_exact(G, valid=None):
    """max t s.t. G[n] u >= t, ||u|| <= 1, for a batch: G (N, m, 3), valid (N, m) bool.

    Rows with valid False (padding, dropped constraints) are ignored. Returns t (N,) >= 0
    and u (N, 3): u = p*/||p*|| when t > 0; t = 0 and u = 0 when the origin lies in the
    hull of the valid rows (no strictly feasible direction) or no row is valid.
    """
    G = np.asarray(G, float)
    if G.ndim == 2:
        G = G[None]
    N, m, _ = G.shape
    if valid is not None:
        valid = np.broadcast_to(np.asarray(valid, bool), (N, m))
        if valid.all():
            valid = None
    t = np.zeros(N)
    u = np.zeros((N, 3))
    if m == 0:
        return t, u
    sup = supports_of(m)
    # thresholds are absolute: solve at unit scale (largest valid row of length 1)
    norms = np.linalg.norm(G, axis=2)
    if valid is not None:
        norms = np.where(valid, norms, 0.0)
    scale = norms.max(axis=1)
    scale[~(scale > 0)] = 1.0
    unit = np.allclose(scale, 1.0, rtol=UNIT_RTOL, atol=0)
    for a in range(0, N, CHUNK):
        b = min(N, a + CHUNK)
        Gb = G[a:b] if unit else G[a:b] / scale[a:b, None, None]
        vb = None if valid is None else np.ascontiguousarray(valid[a:b])
        t[a:b], u[a:b] = solve_block(Gb, vb, support_table(Gb, vb, sup), sup)
    return (t if unit else t * scale), u


