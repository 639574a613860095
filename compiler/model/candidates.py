"""The candidate configurations of the contact-state search (compiler/model/states.py):
where one, two and three contacts can hold at an angle, in closed form for the affine
pair distances h_i = N_i(alpha) . p + k_i(alpha).

  one contact     the vertex at fractions t of its surface (T_SAMPLES; t = 0, 1 are the
                  corner-on-corner contacts), or over the whole interval a slide covers;
  two contacts    the intersection of the two lines h_i = 0, h_j = 0;
  three contacts  along a two-contact curve, where a third h_k changes sign between
                  neighbouring angles, bisected on alpha;
  wedge angles    where two pairs on parallel surfaces coincide (the angles the grid
                  must add).
numpy only; the classification of candidates by their active set stays in states.py.
"""
from __future__ import annotations

import numpy as np

from compiler.model import geometry
from compiler.model.contact import ContactModel, evaluate_pairs
from compiler.model.pairs import PairGeometry

T_SAMPLES = (0.0, 0.02, 0.15, 0.35, 0.5, 0.65, 0.85, 0.98, 1.0)


def wedge_angles(model: ContactModel, alphas, ks, flush) -> np.ndarray:
    """Angles at which the lines h = 0 of two pairs on parallel surfaces coincide (both
    surfaces of one body; their vertices on the other): where k_j(alpha) = s k_i(alpha),
    N_j = s N_i, changes sign between neighbouring grid angles, bisected. Flush angles
    (the same condition at a flush angle) are left out: they are searched already. Only
    coincidences where both vertices can lie on their segments at once are kept."""
    nw = model.n_w
    rows = []
    for lo, normals in ((0, model.w_n), (nw, model.f_m)):
        n = len(normals)
        if n < 2:
            continue
        i, j = np.triu_indices(n, 1)
        cr = normals[i, 0] * normals[j, 1] - normals[i, 1] * normals[j, 0]
        par = np.abs(cr) < 1e-12
        dot = (normals[i] * normals[j]).sum(1)
        rows.append(np.stack([i[par] + lo, j[par] + lo, np.sign(dot[par])], 1))
    if not rows:
        return np.zeros(0)
    rows = np.concatenate(rows)
    i, j, sg = rows[:, 0].astype(int), rows[:, 1].astype(int), rows[:, 2]
    g = ks[:, j] - sg * ks[:, i]                                   # (A, R)
    a_idx, r_idx = np.nonzero(g[:-1] * g[1:] < 0)
    if not len(a_idx):
        return np.zeros(0)
    i, j, sg = i[r_idx], j[r_idx], sg[r_idx]
    lo, hi = alphas[a_idx].astype(float), alphas[a_idx + 1].astype(float)
    s_lo = np.sign(g[a_idx, r_idx])

    def gap(al):
        q0 = np.stack([np.zeros_like(al), np.zeros_like(al), al], 1)
        return _h_pairs(model, q0, j) - sg * _h_pairs(model, q0, i)

    for _ in range(60):
        mid = 0.5 * (lo + hi)
        same = np.sign(gap(mid)) == s_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    alpha = 0.5 * (lo + hi)
    if len(flush):
        near = np.abs(alpha[:, None] - np.asarray(flush)[None, :]).min(1) < 1e-9
        alpha, i, j = alpha[~near], i[~near], j[~near]
    # both vertices on their segments somewhere along the common line
    p0 = np.stack([_singles_at(model, a, [r], 0.0)[0] for a, r in zip(alpha, i)]) if len(i) else np.zeros((0, 2))
    p1 = np.stack([_singles_at(model, a, [r], 1.0)[0] for a, r in zip(alpha, i)]) if len(i) else np.zeros((0, 2))
    # pair j's contact fraction at both ends (one row per end and coincidence)
    ends = np.concatenate([np.concatenate([p0, alpha[:, None]], 1),
                           np.concatenate([p1, alpha[:, None]], 1)])
    t = evaluate_pairs(model, ends, np.concatenate([j, j]).astype(int))[1]
    t0, t1 = t[:len(alpha)], t[len(alpha):]
    ok = (np.minimum(t0, t1) <= 1 + 1e-9) & (np.maximum(t0, t1) >= -1e-9)
    return np.unique(np.round(alpha[ok], 15))


def _window_angles(alphas, critical, alo, ahi) -> np.ndarray:
    """An angle midway between every two neighbouring critical angles (flush, wedge) with
    no grid angle between them: the states of a tight fit live in such windows."""
    crit = np.unique(np.asarray(critical, float))
    if len(crit) < 1:
        return np.zeros(0)
    merged = np.unique(np.concatenate([alphas, crit]))
    # a grid angle a rounding error from a critical one is that angle
    is_crit = np.abs(merged[:, None] - crit[None, :]).min(1) <= 1e-12
    both = is_crit[:-1] & is_crit[1:] & (np.diff(merged) > 1e-12)
    mids = 0.5 * (merged[:-1] + merged[1:])[both]
    return mids[(mids >= alo) & (mids <= ahi)]


def _interval_singles(model, alpha, N, k, region) -> np.ndarray:
    """One-contact candidates at angle alpha that miss no one-contact marking there: for
    each pair, the vertex slides along its surface (p affine in the fraction t, clipped
    to the region's x-y box); the active set and the overlap can only change where the
    slide meets another pair *on its segment* (h_j = 0 with 0 <= t_j <= 1: a vertex
    crossing an edge), so one candidate midway between neighbouring such cuts, and one at
    each end, cover every one-contact state of that slide. (T_SAMPLES alone miss a state
    that a fit allows on a sliver of the surface, or a surface longer than the region.)"""
    (xlo, xhi), (ylo, yhi) = region[0], region[1]
    P = len(model.labels)
    rows = np.arange(P)
    p0 = _singles_at(model, alpha, rows, 0.0)
    dp = _singles_at(model, alpha, rows, 1.0) - p0
    t0, t1 = np.zeros(P), np.ones(P)
    for ax, lo, hi in ((0, xlo, xhi), (1, ylo, yhi)):
        d = dp[:, ax]
        flat = np.abs(d) < 1e-300
        with np.errstate(divide="ignore", invalid="ignore"):
            u0, u1 = (lo - p0[:, ax]) / d, (hi - p0[:, ax]) / d
        t0 = np.where(flat, t0, np.maximum(t0, np.minimum(u0, u1)))
        t1 = np.where(flat, t1, np.minimum(t1, np.maximum(u0, u1)))
        t1 = np.where(flat & ((p0[:, ax] < lo) | (p0[:, ax] > hi)), -1.0, t1)
    ok = t1 >= t0
    if not ok.any():
        return np.zeros((0, 3))
    rows, p0, dp, t0, t1 = rows[ok], p0[ok], dp[ok], t0[ok], t1[ok]
    # every pair j's fraction t_j is affine in p at this angle: c_j + g_j . p
    e = model.evaluate(np.array([[0.0, 0.0, alpha], [1.0, 0.0, alpha], [0.0, 1.0, alpha]]))
    c = e.t[0]
    g = np.stack([e.t[1] - c, e.t[2] - c], 1)                        # (P, 2)
    den = dp @ N.T                                                   # (R, P)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        tc = -(p0 @ N.T + k[None, :]) / den
        pc = p0[:, None, :] + tc[..., None] * dp[:, None, :]        # (R, P, 2)
        tj = c[None, :] + np.einsum("rpi,pi->rp", pc, g)
    real = ((np.abs(den) > 1e-12) & (tc > t0[:, None]) & (tc < t1[:, None])
            & (tj >= -1e-9) & (tj <= 1 + 1e-9))
    tc = np.where(real, tc, np.nan)
    tc = np.sort(np.concatenate([t0[:, None], tc, t1[:, None]], 1), 1)
    mids = 0.5 * (tc[:, 1:] + tc[:, :-1])
    cand = np.concatenate([t0[:, None], t1[:, None], mids], 1)
    r_idx, c_idx = np.nonzero(np.isfinite(cand))
    tt = cand[r_idx, c_idx]
    p = p0[r_idx] + tt[:, None] * dp[r_idx]
    return np.concatenate([p, np.full((len(p), 1), alpha)], 1)


def _singles(model: ContactModel, alpha: float) -> np.ndarray:
    """Configurations putting each pair's vertex at fractions t along its surface."""
    c, s = np.cos(alpha), np.sin(alpha)
    R = np.array([[c, -s], [s, c]])
    t = np.array(T_SAMPLES)[:, None, None]
    # workpiece vertex v at fixture surface point d + t L u
    pw = (model.w_d + t * model.w_len[:, None] * model.w_u) - model.w_v @ R.T
    # fixture vertex w at workpiece surface point R (d + t L u) + p
    pf = model.f_w - (model.f_d + t * model.f_len[:, None] * model.f_u) @ R.T
    p = np.concatenate([pw.reshape(-1, 2), pf.reshape(-1, 2)])
    return np.concatenate([p, np.full((len(p), 1), alpha)], 1)


def _solve_double(model: ContactModel, i, j, alpha):
    """q on the two-contact curve of pairs (i, j) at angles alpha (arrays)."""
    q0 = np.stack([np.zeros_like(alpha), np.zeros_like(alpha), alpha], 1)
    h = _h_pairs(model, np.concatenate([q0, q0]), np.concatenate([i, j]))
    hi, hj = h[:len(i)], h[len(i):]
    ni = _normals(model, i, alpha)
    nj = _normals(model, j, alpha)
    det = ni[:, 0] * nj[:, 1] - ni[:, 1] * nj[:, 0]
    px = (-hi * nj[:, 1] + hj * ni[:, 1]) / det
    py = (-ni[:, 0] * hj + nj[:, 0] * hi) / det
    return np.stack([px, py, alpha], 1)


def _h_pairs(model: ContactModel, q, idx) -> np.ndarray:
    """h of pair idx[k] at configuration q[k]: evaluate_pairs's h without its t and cone
    (the same arithmetic)."""
    q = np.atleast_2d(np.asarray(q, float))
    h = np.empty(len(q))
    for rows, g in PairGeometry.gathered(model, geometry.rotation(q[:, 2]), q[:, :2], idx):
        h[rows] = g.h()
    return h


def _h_all(model: ContactModel, q) -> np.ndarray:
    """model.h(q) for every pair without the gradients (the same arithmetic)."""
    wv, fv = model._kinds(np.atleast_2d(np.asarray(q, float)))
    return np.concatenate([wv.h(), fv.h()], 1)


def _normals(model: ContactModel, idx, alpha):
    """dh/dp of pair idx[k] at angle alpha[k]."""
    out = np.empty((len(idx), 2))
    w = idx < model.n_w
    out[w] = model.w_n[idx[w]]
    f = ~w
    if f.any():
        c, s = np.cos(alpha[f]), np.sin(alpha[f])
        m = model.f_m[idx[f] - model.n_w]
        out[f] = -np.stack([c * m[:, 0] - s * m[:, 1], s * m[:, 0] + c * m[:, 1]], 1)
    return out


def _triples(model: ContactModel, doubles: list, alphas, flush) -> list:
    """Three-contact candidates between every two neighbouring angles: where a third pair's
    h changes sign along a two-contact curve (doubles[k]: pair indices -> q at alphas[k]),
    bisected on alpha, all intervals in one batch. One (n, 3) array per interval."""
    setups = []
    for before, after, a0, a1 in zip(doubles, doubles[1:], alphas, alphas[1:]):
        common = [key for key in before if key in after]
        rows, ks = np.zeros(0, int), np.zeros(0, int)
        if common:
            q0 = np.array([before[key] for key in common])
            q1 = np.array([after[key] for key in common])
            h0 = _h_all(model, q0)
            h1 = _h_all(model, q1)
            rows, ks = np.nonzero((h0 * h1 < 0)
                                  & (np.abs(h0 - h1) < 0.5 * model.tol_overlap / 1e-8))
        if len(rows):
            ij = np.array(common)[rows]
            setups.append((ij[:, 0], ij[:, 1], ks, np.full(len(rows), a0),
                           np.full(len(rows), a1), np.sign(h0[rows, ks])))
        else:
            setups.append(None)
    counts = [0 if st is None else len(st[0]) for st in setups]
    if not sum(counts):
        return [np.zeros((0, 3)) for _ in setups]
    i, j, ks, lo, hi, s_lo = (np.concatenate(c) for c in
                              zip(*(st for st in setups if st is not None)))
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        qm = _solve_double(model, i, j, mid)
        hm = _h_pairs(model, qm, ks)
        same = np.sign(hm) == s_lo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    alpha = 0.5 * (lo + hi)
    # A third contact found a hair away from a flush angle is the flush coincidence itself
    # (e.g. both legs against their walls at alpha = 0); bisection cannot land on it exactly.
    if len(flush):
        near = flush[np.abs(alpha[:, None] - flush[None, :]).argmin(1)]
        alpha = np.where(np.abs(alpha - near) < 1e-5, near, alpha)
    q = _solve_double(model, i, j, alpha)
    out = np.split(q, np.cumsum(counts)[:-1])
    return [o if n else np.zeros((0, 3)) for o, n in zip(out, counts)]


def _singles_at(model: ContactModel, alpha: float, rows, t: float) -> np.ndarray:
    """p = (x, y) putting pair rows[k]'s vertex at fraction t of its surface, at alpha."""
    c, s = np.cos(alpha), np.sin(alpha)
    R = np.array([[c, -s], [s, c]])
    rows = np.asarray(rows)
    out = np.empty((len(rows), 2))
    w = rows < model.n_w
    iw = rows[w]
    out[w] = (model.w_d[iw] + t * model.w_len[iw, None] * model.w_u[iw]) - model.w_v[iw] @ R.T
    jf = rows[~w] - model.n_w
    out[~w] = model.f_w[jf] - (model.f_d[jf] + t * model.f_len[jf, None] * model.f_u[jf]) @ R.T
    return out
