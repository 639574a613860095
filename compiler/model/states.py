"""Contact states from geometry: every realizable marking, with sample configurations.

A marking (a set of contact pairs) is realizable when some q in the compile region has
exactly those pairs active (contact.py) and no overlap anywhere. One contact leaves two
degrees of freedom, two contacts one, three contacts none, so the search is:

  for alpha on a fine grid (plus every angle at which a workpiece surface lies flush
  against a fixture surface):
      h_i = N_i(alpha) . p + k_i(alpha) is affine in p = (x, y) for fixed alpha;
      one contact:  place the vertex at fractions t of the surface (t = 0, 1 included:
                    corner-on-corner contacts);
      two contacts: intersect the two lines h_i = 0, h_j = 0;
  three contacts: along each two-contact curve, where a third h_k changes sign between
                  neighbouring alphas, bisect on alpha.

Every candidate q is then classified by its full active set; flush (edge-on-edge) states
appear by themselves at the flush angles, as the pairs at both ends of the shared edge.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from compiler.model.contact import ContactModel, evaluate_pairs

T_SAMPLES = (0.0, 0.02, 0.15, 0.35, 0.5, 0.65, 0.85, 0.98, 1.0)


@dataclass(frozen=True)
class StateSpace:
    """The realizable markings of a task and where they occur."""

    markings: tuple          # (frozenset of pair labels, ...), null first if realizable
    samples: dict            # marking -> (k, 3) array of q (mm, mm, rad) where it holds
    places: tuple            # pair labels that occur in some realizable marking
    stats: dict = field(default_factory=dict)

    def transitions(self):
        """(source, target) for every single gain or loss between realizable markings."""
        known = set(self.markings)
        out = []
        for m in self.markings:
            for pair in sorted(m):
                smaller = m - {pair}
                if smaller in known:
                    out.append((smaller, m))
                    out.append((m, smaller))
        return sorted(set(out), key=lambda st: (len(st[0]), sorted(st[0]), len(st[1]),
                                                sorted(st[1])))


def flush_angles(model: ContactModel, lo: float, hi: float) -> np.ndarray:
    """Angles in [lo, hi] at which some workpiece surface faces some fixture surface flat."""
    out = []
    for m in _unique_rows(model.f_m):
        for n in _unique_rows(model.w_n):
            # R(alpha) m = -n
            alpha = np.arctan2(-n[1], -n[0]) - np.arctan2(m[1], m[0])
            for k in range(-3, 4):
                a = alpha + 2 * np.pi * k
                if lo <= a <= hi:
                    out.append(a)
    return np.unique(np.round(np.array(out, float), 12))


def natural_key(label: str):
    """Order pair labels as people do: b-5 < b-12 < c-5 < 1-e < 2-e."""
    v, _, s = label.partition("-")
    def part(x):
        return (1, int(x), "") if x.isdigit() else (0, 0, x)
    return (part(v), part(s))


def _unique_rows(a):
    return np.unique(np.round(a, 12), axis=0)


def enumerate_states(model: ContactModel, region=None, n_alpha: int = 121,
                     max_samples: int = 48, seed: int = 0, progress=None) -> StateSpace:
    """Search the region for every realizable marking (see the module docstring)."""
    region = model.task.region if region is None else region
    (xlo, xhi), (ylo, yhi), (alo, ahi) = region
    flush = flush_angles(model, alo, ahi)
    alphas = np.unique(np.concatenate([np.linspace(alo, ahi, n_alpha), flush]))
    P = len(model.labels)
    iu, ju = np.triu_indices(P, 1)
    found: dict = {}
    stats = {"alphas": int(len(alphas)), "candidates": 0, "classified": 0}
    prev_doubles = None

    def inside(q):
        return ((q[:, 0] >= xlo) & (q[:, 0] <= xhi) & (q[:, 1] >= ylo) & (q[:, 1] <= yhi))

    def valid(q, idx):
        h, t, cone = evaluate_pairs(model, q, idx)
        return ((t >= -model.tol_t) & (t <= 1 + model.tol_t) & (cone >= -model.tol_cone))

    for step, alpha in enumerate(alphas):
        ev = model.evaluate(np.array([[0.0, 0.0, alpha]]))
        N, k = ev.a[0, :, :2], ev.h[0]
        cands = [_singles(model, alpha)]
        # two contacts: N_i p = -k_i, N_j p = -k_j
        det = N[iu, 0] * N[ju, 1] - N[iu, 1] * N[ju, 0]
        ok = np.abs(det) > 1e-9
        i2, j2, d2 = iu[ok], ju[ok], det[ok]
        px = (-k[i2] * N[j2, 1] + k[j2] * N[i2, 1]) / d2
        py = (-N[i2, 0] * k[j2] + N[j2, 0] * k[i2]) / d2
        q2 = np.stack([px, py, np.full_like(px, alpha)], 1)
        keep = inside(q2)
        q2, i2, j2 = q2[keep], i2[keep], j2[keep]
        keep = valid(q2, i2) & valid(q2, j2)
        q2, i2, j2 = q2[keep], i2[keep], j2[keep]
        cands.append(q2)
        # three contacts: sign change of a third h along a two-contact curve
        doubles = {(a, b): q for a, b, q in zip(i2.tolist(), j2.tolist(), q2)}
        if prev_doubles is not None:
            cands.append(_triples(model, prev_doubles, doubles, alphas[step - 1], alpha, flush))
        prev_doubles = doubles
        q = np.concatenate([c for c in cands if len(c)]) if any(len(c) for c in cands) else np.zeros((0, 3))
        q = q[inside(q) & (q[:, 2] >= alo) & (q[:, 2] <= ahi)]
        stats["candidates"] += int(len(q))
        _classify(model, q, found, max_samples, stats)
        if progress is not None:
            progress(step + 1, len(alphas))

    _null(model, region, found, max_samples, seed, stats)
    markings = sorted(found, key=lambda m: (len(m), sorted(m)))
    samples = {m: _spread(np.array(found[m]), max_samples) for m in markings}
    places = tuple(sorted((lab for lab in model.labels if any(lab in m for m in markings)),
                          key=natural_key))
    stats["markings"] = len(markings)
    return StateSpace(tuple(markings), samples, places, stats)


def _spread(q: np.ndarray, k: int) -> np.ndarray:
    """At most k of the configurations, evenly spaced in alpha order (deterministic)."""
    if len(q) <= k:
        return q
    q = q[np.argsort(q[:, 2], kind="stable")]
    return q[np.linspace(0, len(q) - 1, k).astype(int)]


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
    hi, _, _ = evaluate_pairs(model, q0, i)
    hj, _, _ = evaluate_pairs(model, q0, j)
    ni = _normals(model, i, alpha)
    nj = _normals(model, j, alpha)
    det = ni[:, 0] * nj[:, 1] - ni[:, 1] * nj[:, 0]
    px = (-hi * nj[:, 1] + hj * ni[:, 1]) / det
    py = (-ni[:, 0] * hj + nj[:, 0] * hi) / det
    return np.stack([px, py, alpha], 1)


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


def _triples(model: ContactModel, before: dict, after: dict, a0: float, a1: float, flush):
    common = [key for key in before if key in after]
    if not common:
        return np.zeros((0, 3))
    q0 = np.array([before[key] for key in common])
    q1 = np.array([after[key] for key in common])
    h0 = model.h(q0)
    h1 = model.h(q1)
    rows, ks = np.nonzero((h0 * h1 < 0) & (np.abs(h0 - h1) < 0.5 * model.tol_overlap / 1e-8))
    if len(rows) == 0:
        return np.zeros((0, 3))
    ij = np.array(common)[rows]
    i, j = ij[:, 0], ij[:, 1]
    lo = np.full(len(rows), a0)
    hi = np.full(len(rows), a1)
    s_lo = np.sign(h0[rows, ks])
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        qm = _solve_double(model, i, j, mid)
        hm, _, _ = evaluate_pairs(model, qm, ks)
        same = np.sign(hm) == s_lo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    alpha = 0.5 * (lo + hi)
    # A third contact found a hair away from a flush angle is the flush coincidence itself
    # (e.g. both legs against their walls at alpha = 0); bisection cannot land on it exactly.
    if len(flush):
        near = flush[np.abs(alpha[:, None] - flush[None, :]).argmin(1)]
        alpha = np.where(np.abs(alpha - near) < 1e-5, near, alpha)
    return _solve_double(model, i, j, alpha)


def _classify(model: ContactModel, q, found: dict, max_samples: int, stats: dict) -> None:
    for start in range(0, len(q), 20000):
        chunk = q[start:start + 20000]
        sep = model.separation(chunk)
        ok = sep >= -model.tol_overlap
        chunk = chunk[ok]
        if not len(chunk):
            continue
        act = model.active(chunk)
        stats["classified"] += int(len(chunk))
        keys, inverse = np.unique(np.packbits(act, axis=1), axis=0, return_inverse=True)
        for u in range(len(keys)):
            rows = np.flatnonzero(inverse.ravel() == u)
            marking = frozenset(model.labels[i] for i in np.flatnonzero(act[rows[0]]))
            if not marking:
                continue
            # keep a bounded but *spread* set: candidates arrive in increasing alpha, so
            # keeping the first ones would cover only the smallest angles
            bucket = found.setdefault(marking, [])
            pick = rows[np.linspace(0, len(rows) - 1, min(4 * max_samples, len(rows))).astype(int)]
            bucket.extend(chunk[pick].tolist())


def _null(model, region, found, max_samples, seed, stats) -> None:
    rng = np.random.default_rng(seed)
    lo = np.array([r[0] for r in region])
    hi = np.array([r[1] for r in region])
    q = lo + (hi - lo) * rng.random((4000, 3))
    sep = model.separation(q)
    free = q[sep > model.tol_overlap]
    if len(free):
        found[frozenset()] = free[:max_samples].tolist()
