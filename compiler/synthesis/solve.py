"""Velocity synthesis: the max-min problem (20) with the magnitude condition (21).

With the unit rows g_k of compiler.synthesis.controls (u = W q-dot, W = diag(1, 1, l)):

    maximize t  subject to  g_k . u >= t  (k = 1..m),   ||u|| <= 1.

u = 0, t = 0 is always feasible, so t* >= 0. By duality (Gilbert, Wolfe)

    t* = dist(0, conv{g_k}) = ||p*||,   u* = p* / ||p*||      when 0 is not in the hull,
    t* = 0, u* = 0                                             when it is.

The problem equals the paper's (20)-(21) whenever t* > 0 (the optimum then lies on the
sphere ||u|| = 1). The command is strictly feasible -- the chosen transition enabled (17),
every other disabled (18, 19), with a margin -- exactly when t* > tol; t <= tol is
infeasible (never "t < 0": the SOCP cannot return a negative optimum).

Two independent solvers:

* maxmin_exact: the min-norm point of the hull, by enumerating supports. In R^3 a nonzero
  p* lies on a face of dimension <= 2, so it is the min-norm point of the convex hull of
  one, two or three rows, and t* = min over supports S of dist(0, conv S). Every quantity
  comes from the Gram matrix K = G G^T, so the enumeration is a few elementwise array
  operations on (N, #supports), vectorised over a whole batch. The winner is then checked
  in coordinates: u = p/||p||, margin = min_k g_k . u; the optimality condition
  p . (g_k - p) >= -eps for all k certifies it. Uncertified instances with margin > -eps
  (near-degenerate, t ~ 0) fall back to the max over every support's direction of
  min_k g_k . u, which is exact because the optimal direction is among them.
* ClarabelMaxMin: the SOCP in cvxpy, solved by Clarabel, with G a DPP Parameter so a
  re-solve skips canonicalisation: the reference for the differential tests and the
  online baseline.

Relaxation (the paper drops inequality (35) in §4.2 and t11 in §5.1 by hand): when the full
set is infeasible, drop the fewest *disabling* rows (never the enabling row) that make it
strictly feasible; among drops of equal size prefer those whose dropped transitions all
lead to `recoverable` markings (fewest non-recoverable first), then the largest margin t.
The dropped transitions are no longer guaranteed not to fire.

What is returned when no direction is strictly feasible:
* the enabling row is a zero vector (a_i W^-1 = 0: q-dot has no first-order effect on the
  pair to change): nothing can enable the transition; u = q-dot = 0, t = 0,
  feasible = False, dropped = () -- dropping rows cannot help;
* a disabling row is a zero vector: the first-order test cannot guarantee that transition
  either way; it is reported as dropped (not guaranteed) and left out of the max-min;
* otherwise the enabling row alone is always strictly feasible (u = g_enabling, t = 1), so
  relaxation always ends with feasible = True; with relaxation switched off
  (maxmin_exact / ClarabelMaxMin directly) an infeasible instance returns t = 0, u = 0,
  the SOCP's own optimum.
"""
from __future__ import annotations

import functools
import itertools
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from compiler.synthesis.controls import ENABLING, ZERO_ROW, DiscreteControl, row_vectors, w_inverse

CHUNK = 1024          # instances per vectorised block (keeps the (n, #supports) arrays in cache)
EPS_OPT = 1e-12       # optimality condition p . (g_k - p) >= -EPS_OPT (rows have unit length)
EPS_DEGEN = 1e-14     # relative squared edge length below which an edge is degenerate
EPS_THIN = 1e-8       # sin^2 of a triangle's angle below which its Gram solve is not trusted
                      # (its plane normal still enters the fallback, computed stably)
EPS_ZERO = 1e-15      # ||p|| below this: the origin lies on the hull
ZERO_T = 1e-10        # tests: below this t is 0 to rounding
SLACK = 1e-9         # near-tie re-ranking: feet this far outside their simplex still count
TIE = 1e-9           # near-tie re-ranking: squared distances within this of the smallest
CERT = 1e-11         # relaxation: a row set this close to 0 certifies infeasibility
TIES = 8             # near-tie re-ranking: at most this many candidates per instance
NEAR_ZERO = 1e-8      # squared distances below this are re-ranked in coordinates
BIG = 1e300           # added to a support's squared distance to rule it out


# --- exact solver ----------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _supports(m: int):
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


def _table(G, valid, sup, slack=0.0):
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


def _pick(G, valid, tab, sup, allowed=None):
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
    return margin, u, certified, none, dmin, own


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
        tab = _table(G, valid, sup, slack=SLACK)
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


def _solve_block(G, valid, tab, sup, allowed=None, tab_slack=None):
    """(t, u) of one block given its support table; t >= 0, u = 0 where t = 0.

    tab_slack: the same block's table built with slack=SLACK, when the caller re-solves
    the block many times (relaxation); built on demand otherwise.
    """
    margin, u, certified, none, dmin, own = _pick(G, valid, tab, sup, allowed)
    redo = ~certified & ~none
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
    sup = _supports(m)
    # thresholds are absolute: solve at unit scale (largest valid row of length 1)
    norms = np.linalg.norm(G, axis=2)
    if valid is not None:
        norms = np.where(valid, norms, 0.0)
    scale = norms.max(axis=1)
    scale[~(scale > 0)] = 1.0
    unit = np.allclose(scale, 1.0, rtol=1e-12, atol=0)
    for a in range(0, N, CHUNK):
        b = min(N, a + CHUNK)
        Gb = G[a:b] if unit else G[a:b] / scale[a:b, None, None]
        vb = None if valid is None else np.ascontiguousarray(valid[a:b])
        t[a:b], u[a:b] = _solve_block(Gb, vb, _table(Gb, vb, sup), sup)
    return (t if unit else t * scale), u


# --- reference solver: cvxpy + Clarabel -------------------------------------------------
class ClarabelMaxMin:
    """The same SOCP through cvxpy and Clarabel; G is a DPP Parameter (one instance per m).

    The first solve canonicalises; every later solve only substitutes G. Settings are
    passed to Clarabel unchanged (e.g. tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12).
    """

    def __init__(self, m: int, **clarabel_settings):
        import cvxpy as cp  # imported here: the table executor must not need cvxpy

        self.m = m
        self.settings = dict(clarabel_settings)
        self._G = cp.Parameter((m, 3), name="G")
        self._u = cp.Variable(3, name="u")
        self._t = cp.Variable(name="t")
        cons = [self._G @ self._u >= self._t, cp.norm(self._u, 2) <= 1]
        self.problem = cp.Problem(cp.Maximize(self._t), cons)
        assert self.problem.is_dcp(dpp=True)
        self._cp = cp

    def solve(self, G):
        """(t, u, seconds) for one instance G (m, 3); t is clipped at 0 (never negative)."""
        G = np.asarray(G, float).reshape(self.m, 3)
        self._G.value = G
        t0 = time.perf_counter()
        with warnings.catch_warnings():   # "may be inaccurate": the status says so
            warnings.simplefilter("ignore")
            self.problem.solve(solver=self._cp.CLARABEL, **self.settings)
        seconds = time.perf_counter() - t0
        status = self.status = self.problem.status
        if status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(f"Clarabel returned status {status!r}")
        u = np.asarray(self._u.value, float)
        t = float(self._t.value)
        return max(t, 0.0), u, seconds


TIGHT = dict(tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-10,
             max_iter=200)


@functools.lru_cache(maxsize=None)
def _clarabel(m: int, settings: tuple = ()) -> ClarabelMaxMin:
    return ClarabelMaxMin(m, **dict(settings))


# --- results -----------------------------------------------------------------------------
@dataclass(frozen=True)
class VelocityResult:
    """The optimal command for one (marking, next transition) at one configuration."""

    u: np.ndarray        # (3,) unit direction in u-space (mm/s per mm/s of speed); 0 if none
    qdot: np.ndarray     # (3,) W^-1 u: (mm/s, mm/s, rad/s) at unit speed ||(x', y', l a')|| = 1 mm/s
    t: float             # margin: smallest distance of u to a kept hyperplane (dimensionless)
    feasible: bool       # t > tol after relaxation
    dropped: tuple       # names of the disabling transitions given up (not guaranteed)
    solver: str          # "exact" or "clarabel"
    seconds: float       # wall time of the solve, relaxation included
    control: DiscreteControl  # the discrete control (B and its labelled rows)
    A: np.ndarray        # (m, 3) raw a_k(q), rows in control.rows order
    G: np.ndarray        # (m, 3) unit rows in u-space, same order


@dataclass(frozen=True)
class BatchVelocity:
    """synthesize over many configurations at once (rows in `rows` order)."""

    u: np.ndarray        # (N, 3) unit directions in u-space; 0 where infeasible
    qdot: np.ndarray     # (N, 3) W^-1 u (mm/s, mm/s, rad/s at unit speed)
    t: np.ndarray        # (N,) margins
    feasible: np.ndarray  # (N,) bool
    dropped: np.ndarray  # (N, m) bool: row k given up at configuration n
    rows: tuple          # the ControlRows, rows[0] enabling


def _drop_sets(m: int, k: int):
    """Every set of k disabling rows (indices 1..m-1), as a (D, k) array."""
    return np.array(list(itertools.combinations(range(1, m), k)), dtype=np.intp).reshape(-1, k)


@functools.lru_cache(maxsize=None)
def _conflict_index(m: int):
    """Pairs, triples and quadruples of m rows, with their row bitmasks."""
    sets = [c for k in (2, 3, 4) for c in itertools.combinations(range(m), k)]
    masks = np.array([sum(1 << r for r in c) for c in sets], dtype=np.int64)
    trip = {c: i for i, c in enumerate(itertools.combinations(range(m), 3))}
    return sets, masks, trip


def _conflicts(G, valid):
    """Row sets that certify infeasibility: 0 lies in (or within CERT of) their hull.

    A drop set that keeps every row of some conflict leaves t* <= CERT + rounding < tol, so
    the relaxation need not solve it. Conflicts: segments and triangles at distance
    <= CERT from the origin with the foot inside (to 1e-12), computed in coordinates, and
    tetrahedra whose four barycentric signs agree (0 strictly inside, or within rounding
    of a face -- then t* is at rounding level too). Returns (masks (F,) int64, conf (n, F)).
    """
    n, m, _ = G.shape
    sets, masks, trip = _conflict_index(m)
    if m < 2:
        return masks, np.zeros((n, 0), bool)
    pairs = list(itertools.combinations(range(m), 2))
    i2, j2 = (np.array(v) for v in zip(*pairs))
    X = np.cross(G[:, i2], G[:, j2])                                 # (n, C2, 3)
    d = G[:, j2] - G[:, i2]
    dd = np.einsum("npd,npd->np", d, d)
    with np.errstate(all="ignore"):
        lam = -np.einsum("npd,npd->np", G[:, i2], d) / dd
        dist_e = np.sqrt(np.einsum("npd,npd->np", X, X) / dd)
    conf_e = (dd > 0) & (lam >= -1e-12) & (lam <= 1 + 1e-12) & (dist_e <= CERT)
    parts = [conf_e]
    if m >= 3:
        triples = list(itertools.combinations(range(m), 3))
        i3, j3, k3 = (np.array(v) for v in zip(*triples))
        pidx = {p: q for q, p in enumerate(pairs)}
        x_jk = X[:, [pidx[(j, k)] for _, j, k in triples]]
        x_ik = X[:, [pidx[(i, k)] for i, _, k in triples]]
        x_ij = X[:, [pidx[(i, j)] for i, j, _ in triples]]
        nrm = x_ij + x_jk - x_ik                                     # (g_j-g_i) x (g_k-g_i)
        nn = np.einsum("ntd,ntd->nt", nrm, nrm)
        det = np.einsum("ntd,ntd->nt", G[:, i3], x_jk)                # [g_i, g_j, g_k]
        with np.errstate(all="ignore"):
            li = np.einsum("ntd,ntd->nt", nrm, x_jk) / nn
            lj = -np.einsum("ntd,ntd->nt", nrm, x_ik) / nn
            lk = np.einsum("ntd,ntd->nt", nrm, x_ij) / nn
            dist_t = np.abs(det) / np.sqrt(nn)
        conf_t = ((nn > 1e-24) & (li >= -1e-12) & (lj >= -1e-12) & (lk >= -1e-12)
                  & (dist_t <= CERT))
        parts.append(conf_t)
        if m >= 4:
            quads = list(itertools.combinations(range(m), 4))
            sg = []
            for drop, sign in ((0, 1), (1, -1), (2, 1), (3, -1)):
                cols = [trip[tuple(q[r] for r in range(4) if r != drop)] for q in quads]
                sg.append(sign * det[:, cols])
            sg = np.stack(sg)                                        # (4, n, C4)
            conf_q = (sg > 0).all(0) | (sg < 0).all(0)
            parts.append(conf_q)
    conf = np.concatenate(parts, axis=1)
    if valid is not None and not valid.all():
        bad_rows = (~valid).astype(np.int64) @ (1 << np.arange(m, dtype=np.int64))
        conf &= (masks[None, :] & bad_rows[:, None]) == 0
    return masks, conf


def _relax_batch(G, valid, nonrec, tol):
    """Fewest dropped disabling rows, then fewest non-recoverable, then largest t (exact)."""
    n, m, _ = G.shape
    sup = _supports(m)
    tab = _table(G, valid, sup)
    tab_slack = _table(G, valid, sup, slack=SLACK)
    masks, conf = _conflicts(G, valid)
    best_t = np.zeros(n)
    best_u = np.zeros((n, 3))
    best_drop = np.zeros((n, m), bool)
    open_ = np.ones(n, bool)
    for k in range(1, m):
        if not open_.any():
            break
        idx = np.flatnonzero(open_)
        Gs, vs = G[idx], valid[idx]
        tabs = tuple(None if a is None else a[:, idx] for a in tab)
        tabs_slack = tuple(None if a is None else a[:, idx] for a in tab_slack)
        key_best = np.full(len(idx), np.inf)       # nonrec count, ties by -t
        t_k = np.zeros(len(idx))
        u_k = np.zeros((len(idx), 3))
        d_k = np.zeros((len(idx), m), bool)
        conf_s = conf[idx]
        for D in _drop_sets(m, k):
            # certified infeasible: some conflict keeps all its rows
            bD = int(sum(1 << int(r) for r in D))
            live = (masks & bD) == 0
            todo = ~(conf_s[:, live].any(axis=1))
            if not todo.any():
                continue
            ti = np.flatnonzero(todo)
            allowed = ~sup["member"][:, D].any(axis=1)
            vD = vs[ti].copy()
            vD[:, D] = False
            t = np.zeros(len(idx))
            u = np.zeros((len(idx), 3))
            t[ti], u[ti] = _solve_block(Gs[ti], vD, tuple(None if a is None else a[:, ti]
                                                          for a in tabs), sup, allowed,
                                        tuple(None if a is None else a[:, ti]
                                              for a in tabs_slack))
            ok = t > tol
            key = nonrec[idx][:, D].sum(axis=1) - t / 4.0    # t <= 1, so counts dominate
            take = ok & (key < key_best)
            key_best[take], t_k[take], u_k[take] = key[take], t[take], u[take]
            if take.any():
                mask = np.zeros(m, bool)
                mask[D] = True
                d_k[take] = mask
        done = np.isfinite(key_best)
        gi = idx[done]
        best_t[gi], best_u[gi], best_drop[gi] = t_k[done], u_k[done], d_k[done]
        open_[gi] = False
    return best_t, best_u, best_drop


def _prepare(control, G, recoverable):
    """Validity, forced drops (zero disabling rows), dead instances (zero enabling row)."""
    norms = np.linalg.norm(G, axis=-1)
    zero = norms <= ZERO_ROW
    dead = zero[:, 0]
    forced = zero.copy()
    forced[:, 0] = False
    valid = ~zero
    nonrec = np.array([r.kind != ENABLING and r.target not in recoverable
                       for r in control.rows], bool)
    return valid, forced, dead, np.broadcast_to(nonrec, G.shape[:2])


def synthesize_from_rows(control: DiscreteControl, G, lever, recoverable=frozenset(),
                         tol=1e-9) -> BatchVelocity:
    """synthesize_batch from rows already built: G (N, m, 3) in control.rows order."""
    G = np.asarray(G, float)
    N, m, _ = G.shape
    valid, forced, dead, nonrec = _prepare(control, G, frozenset(recoverable))
    t, u = maxmin_exact(G, valid)
    dropped = forced.copy()
    bad = (t <= tol) & ~dead
    if bad.any():
        idx = np.flatnonzero(bad)
        tr, ur, dr = _relax_batch(G[idx], valid[idx], nonrec[idx], tol)
        t[idx], u[idx] = tr, ur
        dropped[idx] |= dr
    t[dead], u[dead] = 0.0, 0.0
    dropped[dead] = False
    feasible = t > tol
    return BatchVelocity(u=u, qdot=u * w_inverse(lever), t=t, feasible=feasible,
                         dropped=dropped, rows=control.rows)


# --- keeping the current contacts: eq. (12) --------------------------------------------
# The disabling rows of (19) for *losing* a contact that should be kept ask for a large
# margin a_k qdot << 0: pushing into the contact. A velocity-controlled robot behind a
# compliant wrist cannot move into a rigid constraint; the push only winds up the wrist and
# the contact force grows as long as the state lasts (past the damage limit at low speed).
# With contacts="keep" (the default) deca imposes eq. (12), Gamma A qdot = 0, for every
# contact the chosen transition keeps: the max-min is solved in the tangent space of those
# constraints (rows projected onto it and renormalised), their loss rows are replaced by the
# equality, and a small preload `press` (a fraction of the speed) is added along the inward
# normals so the contacts are not lost to compliance. contacts="rows" is (17)-(20) as written.
PRESS = 0.1


def keeping_contacts(control: DiscreteControl) -> DiscreteControl:
    """The control without the loss rows of the contacts the chosen transition keeps."""
    kept = kept_pairs(control)
    rows = tuple(r for r in control.rows
                 if not (r.kind != ENABLING and r.delta < 0 and r.pair in kept))
    return DiscreteControl(control.marking, control.chosen, control.B, rows)


def kept_pairs(control: DiscreteControl) -> tuple:
    lost = control.chosen.pair if control.chosen.delta < 0 else None
    return tuple(sorted(p for p in control.marking if p != lost))


def _tangent(model, control, Q, lever):
    """Projector onto the tangent space of the kept contacts in u-space (N, 3, 3) and the
    unit inward direction (N, 3) along their normals (zeros without kept contacts)."""
    N = len(Q)
    kept = kept_pairs(control)
    if not kept:
        return None, None
    idx = [model.index[p] for p in kept]
    a = model.gradients(Q, which=idx) * w_inverse(lever)          # (N, k, 3): a W^-1
    n = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-300)
    _, sv, vt = np.linalg.svd(n, full_matrices=True)
    rank = (sv > 1e-9).sum(-1)
    P = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    for r in range(1, 4):
        sel = rank == r
        if sel.any():
            V = vt[sel, :r, :]                                      # row space basis
            P[sel] -= np.einsum("nki,nkj->nij", V, V)
    inward = -n.sum(1)
    inward = np.einsum("nij,nj->ni", np.eye(3) - P, inward)        # normal part only
    norm = np.linalg.norm(inward, axis=-1, keepdims=True)
    inward = np.where(norm > 1e-12, inward / np.maximum(norm, 1e-300), 0.0)
    return P, inward


def _keep(model, control, Q, lever, orientation, press):
    kc = keeping_contacts(control)
    _, G = row_vectors(model, kc, Q, lever, orientation=orientation)
    P, inward = _tangent(model, control, Q, lever)
    if P is not None:
        G = np.einsum("nij,nmj->nmi", P, G)
        norm = np.linalg.norm(G, axis=-1, keepdims=True)
        G = np.where(norm > 1e-9, G / np.maximum(norm, 1e-300), 0.0)
    return kc, G, inward, P


def _add_press(u, t, inward, press):
    if inward is None or press <= 0:
        return u, t
    on = np.linalg.norm(u, axis=-1) > 0
    v = u + press * inward * on[:, None]
    norm = np.linalg.norm(v, axis=-1)
    scale = np.where(norm > 0, 1.0 / np.maximum(norm, 1e-300), 0.0)
    return v * scale[:, None], t * np.where(on, scale, 1.0)


def _progress(G, dropped, t, solver="exact"):
    """Replace the max-min directions by progress-first ones (compiler/synthesis/progress.py)."""
    from compiler.synthesis.progress import progress_direction
    valid = (np.linalg.norm(G, axis=-1) > ZERO_ROW) & ~dropped
    if solver == "exact":
        return progress_direction(G, valid, t)[0]
    return np.array([_progress_clarabel(G[n], valid[n], t[n]) for n in range(len(G))])


def _progress_clarabel(G, valid, t_star):
    """The same problem through cvxpy + Clarabel (for the online baseline)."""
    import cvxpy as cp

    from compiler.synthesis.progress import DELTA
    if t_star <= 0:
        return np.zeros(3)
    d = min(DELTA, 0.5 * t_star)
    rows = [k for k in range(1, len(G)) if valid[k]]
    u = cp.Variable(3)
    cons = [cp.norm(u, 2) <= 1] + [G[k] @ u >= d for k in rows]
    cp.Problem(cp.Maximize(G[0] @ u), cons).solve(solver=cp.CLARABEL)
    v = np.zeros(3) if u.value is None else np.asarray(u.value, float)
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


# --- the posture objective ------------------------------------------------------------
# The max-min of eq. (20) is local: it picks, among the commands that enable the wanted
# transition and disable the others, the one farthest from every hyperplane, and says
# nothing about the orientation the part will have when the next state is entered. On the
# dual peg that orientation decides everything: a leg 2.28 cm wide passes the 2.36 cm hole's
# far corner only below 15 deg of tilt, and the max-min keeps turning the casing away from
# upright (docs/experiments.md). The posture objective is lexicographic: first t*, the
# max-min margin; then, among the commands that keep every kept row at margin >=
# POSTURE_RHO * t*, the one that best follows the max-min direction plus a rotation toward
# the goal orientation (weight POSTURE_WEIGHT, faded in over POSTURE_BAND of remaining
# tilt). The paper's own commands do this by hand: (39) adds a counter-clockwise rotation
# to the slide, (40) is dominated by rotation.
POSTURE_RHO = 0.5
POSTURE_WEIGHT = 1.0
POSTURE_BAND = np.radians(5.0)


def _posture_target(u_star, Q, alpha_goal, P):
    """The objective c = u* + w e_alpha toward alpha_goal, in the kept contacts' tangent space."""
    rot = np.clip((alpha_goal - Q[:, 2]) / POSTURE_BAND, -1.0, 1.0) * POSTURE_WEIGHT
    c = u_star + rot[:, None] * np.array([0.0, 0.0, 1.0])
    return c if P is None else np.einsum("nij,nj->ni", P, c)


def _posture(G, dropped, t, c, solver="exact"):
    """Replace the max-min directions by the posture-first ones (see above)."""
    from compiler.synthesis.progress import best_direction
    valid = (np.linalg.norm(G, axis=-1) > ZERO_ROW) & ~dropped
    d = POSTURE_RHO * np.maximum(np.asarray(t, float), 0.0)
    if solver == "exact":
        u = best_direction(c, G, valid, d)
    else:
        u = np.array([_posture_clarabel(c[n], G[n][valid[n]], d[n]) for n in range(len(G))])
    u[np.asarray(t) <= 0] = 0.0
    return u


class ClarabelPosture:
    """maximise c . u s.t. G u >= d, ||u|| <= 1 through cvxpy + Clarabel, c, G, d DPP
    Parameters (one instance per row count m): canonicalised once, like ClarabelMaxMin."""

    def __init__(self, m: int):
        import cvxpy as cp  # imported here: the table executor must not need cvxpy

        self._c = cp.Parameter(3, name="c")
        self._u = cp.Variable(3, name="u")
        cons = [cp.norm(self._u, 2) <= 1]
        if m:
            self._G = cp.Parameter((m, 3), name="G")
            self._d = cp.Parameter(nonneg=True, name="d")
            cons.append(self._G @ self._u >= self._d)
        self.m = m
        self.problem = cp.Problem(cp.Maximize(self._c @ self._u), cons)
        self._cp = cp

    def solve(self, c, G, d):
        self._c.value = np.asarray(c, float)
        if self.m:
            self._G.value = np.asarray(G, float).reshape(self.m, 3)
            self._d.value = float(max(d, 0.0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.problem.solve(solver=self._cp.CLARABEL)
        v = self._u.value
        v = np.zeros(3) if v is None else np.asarray(v, float).ravel()
        n = np.linalg.norm(v)
        return v / n if n > 0 else v


@functools.lru_cache(maxsize=None)
def _clarabel_posture(m: int) -> ClarabelPosture:
    return ClarabelPosture(m)


def warm_up_clarabel(max_rows: int, settings: dict | None = None) -> None:
    """Canonicalise every cvxpy problem an online decision may build (max-min, its
    relaxation's smaller ones, the posture step) for up to max_rows rows, once, before a
    run: the first solve of each is 10-100x slower than the rest, and a real controller
    would not pay that inside its loop."""
    key = tuple(sorted((settings or TIGHT).items()))
    rng = np.random.default_rng(0)
    for m in range(1, max_rows + 1):
        G = rng.normal(size=(m, 3))
        G /= np.linalg.norm(G, axis=1, keepdims=True)
        _clarabel(m, key).solve(G)
    for m in range(0, max_rows + 1):
        _clarabel_posture(m).solve(np.array([1.0, 0.0, 0.0]), np.tile([1.0, 0.0, 0.0], (m, 1)),
                                   0.1)


def _posture_clarabel(c, G, d):
    """The same problem through cvxpy + Clarabel (for the online baseline)."""
    return _clarabel_posture(len(G)).solve(c, G, d)


# --- the time-to-event guard ----------------------------------------------------------
# The disabling condition (18) excludes an unwanted gain to first order, whatever its
# distance. Along the command, an unwanted contact whose distance closes no sooner than the
# wanted one's (time d_k / rate_k >= (1 - GUARD_SLACK) d_0 / rate_0) cannot happen first: at
# the moment both would close, the contact geometry (the corner rule of contact.py) decides.
# A sliding peg's bottom face nears the hole's corner exactly as fast as the peg's corner
# does; its row would otherwise force ever faster rotation. Such rows are set aside (not
# reported as dropped: they are not relaxed, they are not at risk) and the problem re-solved.
GUARD_SLACK = 0.05
GUARD_PASSES = 2


def _not_first(model, control, Q, lever, u):
    """(N, m) bool: disabling gain rows whose contact cannot close before the enabling one."""
    rows = control.rows
    gains = [k for k, r in enumerate(rows) if k > 0 and r.delta > 0]
    out = np.zeros((len(Q), len(rows)), bool)
    if not gains:
        return out
    qdot = u * w_inverse(lever)
    if rows[0].delta < 0:        # a loss happens at once: no gain at a distance comes first
        tau0 = np.zeros(len(Q))
    else:
        d0, g0 = model.segment_gradients(Q, which=[model.index[rows[0].pair]])
        rate0 = -np.einsum("ni,ni->n", g0[:, 0], qdot)
        tau0 = np.where(rate0 > 0, d0[:, 0] / np.maximum(rate0, 1e-300), np.inf)
    idx = [model.index[rows[k].pair] for k in gains]
    dk, gk = model.segment_gradients(Q, which=idx)
    rate = -np.einsum("nki,ni->nk", gk, qdot)
    tau = np.where(rate > 0, np.maximum(dk, 0.0) / np.maximum(rate, 1e-300), np.inf)
    late = (tau >= (1 - GUARD_SLACK) * tau0[:, None]) & np.isfinite(tau0)[:, None] & (dk > 0)
    late &= (np.linalg.norm(u, axis=-1) > 0)[:, None]
    out[:, gains] = late
    return out


def synthesize_batch(model, control: DiscreteControl, Q, lever, recoverable=frozenset(),
                     tol=1e-9, *, orientation="segment", contacts="keep",
                     press=PRESS, objective="posture", guard=True) -> BatchVelocity:
    """The exact max-min command, with relaxation, at every configuration of Q (N, 3).

    orientation: see compiler.synthesis.controls.row_vectors ("paper" is (17)-(19) as written).
    contacts: "keep" imposes eq. (12) on the kept contacts (see above); "rows" does not.
    objective: "posture" (default) is the lexicographic step above (t* first, then toward
    the goal orientation among commands at margin >= POSTURE_RHO t*); "maxmin" commands
    the max-min direction of eq. (20) itself; "progress" (an earlier experiment) the
    fastest approach to the wanted transition keeping every kept disabling row at margin
    >= min(0.1, t*/2) (compiler/synthesis/progress.py). guard=True (default) sets aside the
    disabling gains that cannot close before the wanted contact along the command (see
    _not_first). The planner costs edges with objective="maxmin", guard=False: eq. (20)'s
    margins. `t` is always t*, the max-min margin of the rows used. The result's `rows`
    are the rows actually used (its `dropped` columns follow them).
    """
    Q = np.atleast_2d(np.asarray(Q, float))
    if contacts == "rows":
        _, G = row_vectors(model, control, Q, lever, orientation=orientation)
        return synthesize_from_rows(control, G, lever, recoverable, tol)
    if contacts != "keep":
        raise ValueError(f"contacts must be 'keep' or 'rows', got {contacts!r}")
    kc, G, inward, P = _keep(model, control, Q, lever, orientation, press)
    b = synthesize_from_rows(kc, G, lever, recoverable, tol)
    if guard:                    # rows set aside accumulate over the passes
        aside = np.zeros(G.shape[:2], bool)
        for _ in range(GUARD_PASSES):
            late = _not_first(model, kc, Q, lever, b.u) & ~aside
            if not late.any():
                break
            aside |= late
            b2 = synthesize_from_rows(kc, np.where(aside[..., None], 0.0, G), lever,
                                      recoverable, tol)
            b = BatchVelocity(u=b2.u, qdot=b2.qdot, t=b2.t, feasible=b2.feasible,
                              dropped=b2.dropped & ~aside, rows=b2.rows)
        G = np.where(aside[..., None], 0.0, G)
    if objective == "maxmin":
        u0 = b.u
    elif objective == "progress":
        u0 = _progress(G, b.dropped, b.t)
    elif objective == "posture":
        c = _posture_target(b.u, Q, model.task.goal_pose[2], P)
        u0 = _posture(G, b.dropped, b.t, c)
    else:
        raise ValueError(f"objective must be 'posture', 'maxmin' or 'progress', got {objective!r}")
    u, t = _add_press(u0, b.t, inward, press)
    return BatchVelocity(u=u, qdot=u * w_inverse(lever), t=t, feasible=b.feasible,
                         dropped=b.dropped, rows=kc.rows)


def _relax_clarabel(G, nonrec, valid, tol, settings):
    """The same relaxation rule, one instance, every sub-problem re-solved by Clarabel."""
    m = len(G)
    for k in range(1, m):
        best = None
        for D in itertools.combinations(range(1, m), k):
            keep = valid.copy()
            keep[list(D)] = False
            t, u, _ = _clarabel(int(keep.sum()), settings).solve(G[keep])
            if t > tol:
                key = (int(nonrec[list(D)].sum()), -t)
                if best is None or key < best[0]:
                    best = (key, t, u, D)
        if best is not None:
            return best[1], best[2], set(best[3])
    return 0.0, np.zeros(3), set()


def synthesize(model, control: DiscreteControl, q, lever, solver="exact",
               recoverable=frozenset(), tol=1e-9, clarabel_settings=None, *,
               orientation="segment", contacts="keep", press=PRESS,
               objective="posture", guard=True) -> VelocityResult:
    """The optimal command at one configuration q (mm, mm, rad); lever l in mm.

    solver "exact" (vectorised min-norm enumeration) or "clarabel" (cvxpy + Clarabel, at
    the TIGHT settings unless clarabel_settings is given). Both apply the same relaxation,
    the same guard and objective (see synthesize_batch; Clarabel solves the posture step
    too, through ClarabelPosture). orientation: see compiler.synthesis.controls.row_vectors.
    """
    Q = np.asarray(q, float).reshape(1, 3)
    if contacts == "rows":
        A, G = row_vectors(model, control, Q, lever, orientation=orientation)
        return solve_rows(control, A[0], G[0], lever, solver, recoverable, tol, clarabel_settings)
    if contacts != "keep":
        raise ValueError(f"contacts must be 'keep' or 'rows', got {contacts!r}")
    kc, G, inward, P = _keep(model, control, Q, lever, orientation, press)
    A, _ = row_vectors(model, kc, Q, lever, orientation=orientation)
    res = solve_rows(kc, A[0], G[0], lever, solver, recoverable, tol, clarabel_settings)
    if guard:                    # rows set aside accumulate over the passes
        aside = np.zeros(len(kc.rows), bool)
        for _ in range(GUARD_PASSES):
            late = _not_first(model, kc, Q, lever, res.u[None])[0] & ~aside
            if not late.any():
                break
            aside |= late
            res = solve_rows(kc, A[0], np.where(aside[:, None], 0.0, G[0]), lever, solver,
                             recoverable, tol, clarabel_settings)
            names = {kc.rows[k].transition for k in np.flatnonzero(aside)}
            res = replace(res, dropped=tuple(n for n in res.dropped if n not in names))
        G = np.where(aside[:, None], 0.0, G[0])[None]
    u0 = res.u[None]
    dropped = np.array([[r.transition in res.dropped for r in kc.rows]])
    if objective == "progress":
        u0 = _progress(G, dropped, np.array([res.t]), solver)
    elif objective == "posture":
        c = _posture_target(u0, Q, model.task.goal_pose[2], P)
        u0 = _posture(G, dropped, np.array([res.t]), c, solver)
    elif objective != "maxmin":
        raise ValueError(f"objective must be 'posture', 'maxmin' or 'progress', got {objective!r}")
    u, t = _add_press(u0, np.array([res.t]), inward, press)
    return VelocityResult(u=u[0], qdot=u[0] * w_inverse(lever), t=float(t[0]),
                          feasible=res.feasible, dropped=res.dropped, solver=res.solver,
                          seconds=res.seconds, control=kc, A=res.A, G=res.G)


def solve_rows(control: DiscreteControl, A, G, lever, solver="exact", recoverable=frozenset(),
               tol=1e-9, clarabel_settings=None) -> VelocityResult:
    """synthesize from rows already built: A, G (m, 3) in control.rows order."""
    A, G = np.asarray(A, float), np.asarray(G, float)
    if solver == "exact":
        t0 = time.perf_counter()
        b = synthesize_from_rows(control, G[None], lever, recoverable, tol)
        seconds = time.perf_counter() - t0
        t, u, dropped = float(b.t[0]), b.u[0], b.dropped[0]
    elif solver == "clarabel":
        settings = tuple(sorted((clarabel_settings or TIGHT).items()))
        valid, forced, dead, nonrec = _prepare(control, G[None], frozenset(recoverable))
        valid, forced, dead, nonrec = valid[0], forced[0], bool(dead[0]), nonrec[0]
        t0 = time.perf_counter()
        dropped = forced.copy()
        if dead:
            t, u = 0.0, np.zeros(3)
        else:
            t, u, _ = _clarabel(int(valid.sum()), settings).solve(G[valid])
            if t <= tol:
                t, u, D = _relax_clarabel(G, nonrec, valid, tol, settings)
                dropped[list(D)] = True
        seconds = time.perf_counter() - t0
        if t <= 0.0:
            u = np.zeros(3)
    else:
        raise ValueError(f"unknown solver {solver!r} (use 'exact' or 'clarabel')")
    names = tuple(r.transition for r, d in zip(control.rows, dropped) if d)
    u = np.asarray(u, float)
    return VelocityResult(u=u, qdot=u * w_inverse(lever), t=float(t), feasible=bool(t > tol),
                          dropped=names, solver=solver, seconds=seconds, control=control,
                          A=A, G=G)
