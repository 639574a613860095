"""The dense sampler of tests/test_state_search_differential.py: formations found
independently of the state search, on the model of tests/_state_search_geometry.py.

For every candidate set of up to three pairs that distance bounds do not rule out, it
solves h_k(q) = 0 by Gauss-Newton (minimum-norm steps in x, y, l alpha) from random starts
in the compile region; one-pair formations are sampled directly (a vertex at a random point
of a surface, at a random angle). Angles are drawn uniformly and, as often, a log-uniform
hair (1e-7 .. 0.1 rad) from an angle where an edge of one body is parallel to an edge of
the other (tight fits live there). Every solution in the region, free of overlap, whose
classification is unambiguous gives a formation: the set of ALL its active pairs.
"""
from __future__ import annotations

import math

import numpy as np

from _state_search_geometry import parallel_angles, rot


def _angles(rng, geo, n, special):
    alo, ahi = geo.region[2]
    a = rng.uniform(alo, ahi, n)
    if len(special):
        pick = rng.random(n) < 0.5
        base = special[rng.integers(0, len(special), n)]
        off = np.sign(rng.random(n) - 0.5) * 10.0 ** rng.uniform(-7, -1, n)
        off[rng.random(n) < 0.1] = 0.0
        a = np.where(pick, base + off, a)
    return a


def _reach_ok(geo):
    """Per pair: can the vertex reach its surface at some q in the region (a bound)."""
    (xlo, xhi), (ylo, yhi), (alo, ahi) = geo.region
    al = np.linspace(alo, ahi, 400)
    c, s = np.cos(al), np.sin(al)
    pad = 1e-4 * geo.lever + 1e-6
    ok = np.zeros(len(geo.labels), bool)
    for k in range(len(geo.labels)):
        if geo.W[k]:      # p + R v on the fixture segment
            v = geo.V[k]
            X = c * v[0] - s * v[1]
            Y = s * v[0] + c * v[1]
            box = (xlo + X.min() - pad, xhi + X.max() + pad, ylo + Y.min() - pad, yhi + Y.max() + pad)
            a, b = geo.A[k], geo.B[k]
        else:             # w - p = R x for x on the workpiece segment: |w - p| bounds
            a, b = geo.A[k], geo.B[k]
            dmin, dmax = _point_segment_range(np.zeros(2), a, b)
            w = geo.V[k]
            # nearest and farthest distance from w to the p-box
            nx = np.clip(w[0], xlo, xhi) - w[0]
            ny = np.clip(w[1], ylo, yhi) - w[1]
            near = math.hypot(nx, ny)
            far = max(math.hypot(w[0] - x, w[1] - y) for x in (xlo, xhi) for y in (ylo, yhi))
            ok[k] = near <= dmax + pad and far >= dmin - pad
            continue
        ok[k] = _segment_meets_box(a, b, box)
    return ok


def _segment_meets_box(a, b, box):
    xlo, xhi, ylo, yhi = box
    t0, t1 = 0.0, 1.0
    d = b - a
    for p0, dd, lo, hi in ((a[0], d[0], xlo, xhi), (a[1], d[1], ylo, yhi)):
        if abs(dd) < 1e-300:
            if not lo <= p0 <= hi:
                return False
            continue
        u0, u1 = (lo - p0) / dd, (hi - p0) / dd
        t0, t1 = max(t0, min(u0, u1)), min(t1, max(u0, u1))
    return t0 <= t1


def _point_segment_range(x, a, b):
    d = b - a
    t = np.clip(np.dot(x - a, d) / np.dot(d, d), 0, 1)
    return (float(np.linalg.norm(x - (a + t * d))),
            float(max(np.linalg.norm(x - a), np.linalg.norm(x - b))))


def _segment_segment_range(a0, a1, b0, b1):
    dmax = max(np.linalg.norm(p - r) for p in (a0, a1) for r in (b0, b1))
    if _segments_cross(a0, a1, b0, b1):
        return 0.0, float(dmax)
    dmin = min(_point_segment_range(a0, b0, b1)[0], _point_segment_range(a1, b0, b1)[0],
               _point_segment_range(b0, a0, a1)[0], _point_segment_range(b1, a0, a1)[0])
    return dmin, float(dmax)


def _segments_cross(a0, a1, b0, b1):
    def cr(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    d1, d2, d3, d4 = cr(b0, b1, a0), cr(b0, b1, a1), cr(a0, a1, b0), cr(a0, a1, b1)
    return (d1 * d2 <= 0) and (d3 * d4 <= 0)


def _compatible(geo, keep):
    """(K, K) bool: pairs keep[i], keep[j] can hold at once, by distance bounds."""
    K = len(keep)
    ok = np.ones((K, K), bool)
    pad = 1e-6 * geo.lever + 1e-9
    for a in range(K):
        i = keep[a]
        for b in range(a + 1, K):
            j = keep[b]
            Vi, Vj = geo.V[i], geo.V[j]
            si, sj = (geo.A[i], geo.B[i]), (geo.A[j], geo.B[j])
            if geo.W[i] == geo.W[j]:
                # both vertices in one body, both surfaces in the other
                D = float(np.linalg.norm(Vi - Vj))
                lo, hi = _segment_segment_range(*si, *sj)
                good = lo - pad <= D <= hi + pad
            else:
                if not geo.W[i]:
                    i, j = j, i
                    Vi, Vj, si, sj = Vj, Vi, sj, si
                # i: workpiece vertex on fixture segment si; j: fixture vertex on workpiece sj
                r1 = _point_segment_range(Vi, *sj)          # in frame b
                r2 = _point_segment_range(Vj, *si)          # in frame a
                good = max(r1[0], r2[0]) <= min(r1[1], r2[1]) + pad
            ok[a, b] = ok[b, a] = good
    return ok


def _solve(geo, sets, q, iters=40):
    """Gauss-Newton with minimum-norm steps in (x, y, l alpha) for every row's pair set."""
    w = np.array([1.0, 1.0, geo.lever])
    k = sets.shape[1]
    span = np.array([*(geo.region[:2, 1] - geo.region[:2, 0]), 1.0])
    for _ in range(iters):
        h, a = geo.evaluate(q, sets, grad=True)
        au = a / w
        G = au @ np.swapaxes(au, 1, 2)
        G = G + (1e-13 * np.trace(G, axis1=1, axis2=2) + 1e-300)[:, None, None] * np.eye(k)
        y = np.linalg.solve(G, h[..., None])
        step = (np.swapaxes(au, 1, 2) @ y)[..., 0] / w
        step = np.clip(step, -span, span)
        q = q - step
    h, _, _ = geo.evaluate(q, sets)
    good = np.all(np.abs(h) < 1e-3 * geo.tol_h, 1) & np.all(np.isfinite(q), 1)
    return q[good]


def sample_formations(geo, rng, n_single=300, n_double=16, n_triple=6):
    """{formation (frozenset of labels): a configuration} found by the sampler."""
    (xlo, xhi), (ylo, yhi), (alo, ahi) = geo.region
    special = parallel_angles(geo)
    P = len(geo.labels)
    reach = np.flatnonzero(_reach_ok(geo))
    comp = _compatible(geo, reach)
    qs = []
    # one pair: the vertex at a random point of the surface (ends included)
    idx = np.repeat(reach, n_single)
    m = len(idx)
    al = _angles(rng, geo, m, special)
    t = rng.random(m)
    r = rng.random(m)
    t = np.where(r < 0.15, 10.0 ** rng.uniform(-10, -1, m), t)
    t = np.where((r >= 0.15) & (r < 0.3), 1 - 10.0 ** rng.uniform(-10, -1, m), t)
    t = np.where((r >= 0.3) & (r < 0.35), 0.0, t)
    t = np.where((r >= 0.35) & (r < 0.4), 1.0, t)
    c, s = np.cos(al), np.sin(al)
    pt = geo.A[idx] + (t * geo.L[idx])[:, None] * geo.U[idx]
    Wm = geo.W[idx][:, None]
    pw = pt - rot(c, s, geo.V[idx])                      # p + R v = surface point
    pf = geo.V[idx] - rot(c, s, pt)                      # w = p + R x
    qs.append(np.concatenate([np.where(Wm, pw, pf), al[:, None]], 1))
    # two and three pairs: Gauss-Newton from random starts
    ii, jj = np.nonzero(np.triu(comp, 1))
    doubles = np.stack([reach[ii], reach[jj]], 1)
    triples = []
    for a, b in zip(ii, jj):
        cs = np.flatnonzero(comp[a] & comp[b])
        cs = cs[cs > b]
        if len(cs):
            triples.append(np.stack([np.full(len(cs), reach[a]), np.full(len(cs), reach[b]),
                                     reach[cs]], 1))
    triples = np.concatenate(triples) if triples else np.zeros((0, 3), int)
    for sets, n in ((doubles, n_double), (triples, n_triple)):
        if not len(sets):
            continue
        sets = np.repeat(sets, n, 0)
        m = len(sets)
        q0 = np.stack([rng.uniform(xlo, xhi, m), rng.uniform(ylo, yhi, m),
                       _angles(rng, geo, m, special)], 1)
        for lo in range(0, m, 40000):
            qs.append(_solve(geo, sets[lo:lo + 40000], q0[lo:lo + 40000]))
    q = np.concatenate(qs)
    eps = 1e-7
    q = q[(q[:, 0] >= xlo + eps) & (q[:, 0] <= xhi - eps) & (q[:, 1] >= ylo + eps)
          & (q[:, 1] <= yhi - eps) & (q[:, 2] >= alo + eps) & (q[:, 2] <= ahi - eps)]
    act, amb = geo.classify(q)
    keep = ~amb & act.any(1)
    q, act = q[keep], act[keep]
    ov = geo.overlap(q)
    clear = ov <= 0.01 * geo.tol_overlap
    q, act = q[clear], act[clear]
    keys, first = np.unique(np.packbits(act, axis=1), axis=0, return_index=True)
    out = {}
    for k in first:
        out[frozenset(geo.labels[i] for i in np.flatnonzero(act[k]))] = q[k]
    return out, {"pairs": P, "reachable": int(len(reach)), "doubles": int(len(doubles)),
                 "triples": int(len(triples)), "solutions": int(len(q))}

