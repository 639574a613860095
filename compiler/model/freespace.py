"""Connected components of free configuration space within the compile region.

"No contact" is one place of the net, but free space may be several regions that no motion
joins without passing through the fixture (a bar across a hole's mouth that the part cannot
pass under): the net must only join what a motion can join. This module labels free
configurations with their component.

At a fixed angle alpha the free space in (x, y) is exact and polygonal: the region's x-y box
minus the C-obstacles, one convex polygon conv{a_i - R(alpha) b_j} per pair of convex pieces
(a fixture piece, b a workpiece piece). A vertical decomposition gives its connected parts:
the x-axis is cut at every obstacle vertex and at every crossing of two obstacle boundaries
(or of one with the box), and within each slab the free set is a stack of gaps between
obstacles; gaps of neighbouring slabs that overlap on their common line are joined. A tight
fit's 0.04 mm channel is one gap of its slab: the decomposition needs no resolution.

Slices are joined across alpha by a certificate: a point p of slice alpha_k whose clearance
(the separation function, a lower bound of the distance between the bodies) exceeds
r dalpha, r the workpiece's largest vertex radius, stays free while the part turns to
alpha_k+1, so p's gaps in both slices are one component. Where a part of one slice meets
free space of the next without such a point, the interval is bisected, down to turns of
RESOLUTION mm at radius r (a fraction of the smallest clearance supported, 0.02 mm); below
that, gaps are joined when p is free at five angles across the interval.
"""
from __future__ import annotations

import numpy as np

from compiler.model import geometry

RESOLUTION = 0.005          # mm: the finest turn r dalpha the slices are refined to
_TOL = 1e-9                 # mm: a gap narrower than this is closed


def _hull(pts):
    """Andrew's monotone chain: (lower, upper) chains, each with increasing x."""
    pts = np.unique(np.round(pts, 12), axis=0)
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    pts = pts[order]

    def chain(seq):
        out = []
        for p in seq:
            while len(out) >= 2:
                o, a = out[-2], out[-1]
                if (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) <= 0:
                    out.pop()
                else:
                    break
            out.append(p)
        return np.array(out)

    lower = chain(pts)
    upper = chain(pts[::-1])[::-1]
    return lower, upper


class _UF:
    def __init__(self):
        self.parent = []

    def add(self, n):
        start = len(self.parent)
        self.parent.extend(range(start, start + n))
        return start

    def find(self, i):
        p = self.parent
        while p[i] != i:
            p[i] = p[p[i]]
            i = p[i]
        return i

    def union(self, i, j):
        ri, rj = self.find(i), self.find(j)
        if ri != rj:
            self.parent[max(ri, rj)] = min(ri, rj)


class Slice:
    """The free x-y set at one angle, decomposed into gaps (see the module docstring)."""

    def __init__(self, model, alpha, box, uf: _UF):
        self.alpha = float(alpha)
        (xlo, xhi), (ylo, yhi) = box
        c, s = np.cos(alpha), np.sin(alpha)
        R = np.array([[c, -s], [s, c]])
        chains = []
        for pb in model.pieces_b:
            rb = pb @ R.T
            for pa in model.pieces_a:
                lower, upper = _hull((pa[:, None, :] - rb[None, :, :]).reshape(-1, 2))
                if len(lower) < 2 or lower[-1, 0] - lower[0, 0] <= _TOL:
                    continue
                if upper[:, 1].max() <= ylo or lower[:, 1].min() >= yhi:
                    continue
                if lower[-1, 0] <= xlo or lower[0, 0] >= xhi:
                    continue
                chains.append((lower, upper))
        self.chains = chains
        events = [xlo, xhi]
        segs = []
        for lower, upper in chains:
            events.extend(lower[:, 0])
            events.extend(upper[:, 0])
            for ch in (lower, upper):
                segs.append(np.stack([ch[:-1], ch[1:]], 1))
        if segs:
            S = np.concatenate(segs)                         # (n, 2, 2)
            box_lines = np.array([[[xlo, ylo], [xhi, ylo]], [[xlo, yhi], [xhi, yhi]]])
            S2 = np.concatenate([S, box_lines])
            events.extend(_crossings(S2))
        ev = np.unique(np.clip(np.array(events, float), xlo, xhi))
        ev = ev[(ev >= xlo) & (ev <= xhi)]
        keep = np.concatenate([[True], np.diff(ev) > 1e-12])
        self.events = ev[keep]
        self.box = box
        self.gaps = []            # per slab: (g, 6) lo0, hi0, lo1, hi1, lom, him
        self._pad = None
        self.first = []           # per slab: global id of its first gap
        self._build(uf)

    def _bounds(self, x):
        """lo, hi of every chain at x (array of x), (C, len(x))."""
        lo = np.array([np.interp(x, lw[:, 0], lw[:, 1]) for lw, _ in self.chains])
        hi = np.array([np.interp(x, up[:, 0], up[:, 1]) for _, up in self.chains])
        return lo.reshape(len(self.chains), -1), hi.reshape(len(self.chains), -1)

    def _build(self, uf):
        (xlo, xhi), (ylo, yhi) = self.box
        ev = self.events
        x0, x1 = ev[:-1], ev[1:]
        xa, xm, xb = x0 + 0.25 * (x1 - x0), 0.5 * (x0 + x1), x0 + 0.75 * (x1 - x0)
        if self.chains:
            minx = np.array([lw[0, 0] for lw, _ in self.chains])
            maxx = np.array([lw[-1, 0] for lw, _ in self.chains])
            LOa, HIa = self._bounds(xa)
            LOm, HIm = self._bounds(xm)
            LOb, HIb = self._bounds(xb)
        prev = None
        for s in range(len(x0)):
            if self.chains:
                present = np.flatnonzero((minx < xm[s]) & (maxx > xm[s]))
            else:
                present = np.zeros(0, int)
            # merged blocks of overlapping obstacles at xm: (bottom chain, top chain)
            order = present[np.argsort(LOm[present, s])] if len(present) else present
            blocks = []
            for k in order:
                if blocks and LOm[k, s] < HIm[blocks[-1][1], s] + _TOL:
                    if HIm[k, s] > HIm[blocks[-1][1], s]:
                        blocks[-1][1] = k
                else:
                    blocks.append([k, k])
            # gaps: below each block, above the last; bounds as (a, m, b) triples
            rows = []
            below = None                      # the chain under the current gap (None: ylo)
            for bot, top in blocks + [[None, None]]:
                lo = (np.array([ylo] * 3) if below is None else
                      np.maximum(ylo, [HIa[below, s], HIm[below, s], HIb[below, s]]))
                hi = (np.array([yhi] * 3) if bot is None else
                      np.minimum(yhi, [LOa[bot, s], LOm[bot, s], LOb[bot, s]]))
                if hi[1] - lo[1] > _TOL:
                    rows.append([1.5 * lo[0] - 0.5 * lo[2], 1.5 * hi[0] - 0.5 * hi[2],
                                 1.5 * lo[2] - 0.5 * lo[0], 1.5 * hi[2] - 0.5 * hi[0],
                                 lo[1], hi[1]])
                below = top
            g = np.array(rows, float).reshape(-1, 6)
            first = uf.add(len(g))
            self.gaps.append(g)
            self.first.append(first)
            if prev is not None and len(g) and len(prev[0]):
                pg, pfirst = prev
                lo = np.maximum(pg[:, None, 2], g[None, :, 0])
                hi = np.minimum(pg[:, None, 3], g[None, :, 1])
                for i, j in zip(*np.nonzero(hi - lo > _TOL)):
                    uf.union(pfirst + int(i), first + int(j))
            prev = (g, first)

    def _padded(self):
        """The gaps of every slab in one array (S, G, 6), NaN where a slab has fewer (no
        comparison with NaN holds), and each slab's first gap id (S,)."""
        if self._pad is None:
            G = max([len(g) for g in self.gaps] + [1])
            pad = np.full((len(self.gaps), G, 6), np.nan)
            for k, g in enumerate(self.gaps):
                pad[k, :len(g)] = g
            self._pad = pad, np.array(self.first, int).reshape(-1)
        return self._pad

    def locate(self, x, y):
        """Global gap id of the free point (x, y) at this slice's angle, or None."""
        k = self.locate_many(np.array([x], float), np.array([y], float))[0]
        return None if k < 0 else int(k)

    def locate_many(self, x, y) -> np.ndarray:
        """locate for arrays of points: gap ids, -1 for None (the same tests, point by
        point: the slab of x, then its neighbours, the first gap holding y)."""
        ev = self.events
        out = np.full(len(x), -1)
        if not len(self.gaps) or not len(x):
            return out
        gaps, first = self._padded()
        inside = (ev[0] <= x) & (x <= ev[-1])
        s = np.clip(np.searchsorted(ev, x, side="right") - 1, 0, len(ev) - 2)
        for off in (0, -1, 1):
            slab = s + off
            todo = (out < 0) & inside & (slab >= 0) & (slab < len(self.gaps))
            sl = np.where(todo, slab, 0)
            x0, x1 = ev[sl], ev[sl + 1]
            todo &= (x0 - 1e-12 <= x) & (x <= x1 + 1e-12)
            with np.errstate(divide="ignore", invalid="ignore"):
                f = np.where(x1 > x0, (x - x0) / (x1 - x0), 0.5)[:, None]
            g = gaps[sl]                                              # (n, G, 6)
            lo = g[..., 0] + f * (g[..., 2] - g[..., 0])
            hi = g[..., 1] + f * (g[..., 3] - g[..., 1])
            hit = (lo < y[:, None]) & (y[:, None] < hi) & todo[:, None]
            found = hit.any(1)
            out[found] = first[sl[found]] + hit[found].argmax(1)
        return out

    def points(self):
        """Three points per gap, at a quarter, half and three quarters of its slab, each
        midway between the gaps' bounds: (n, 2), and the gaps' ids (slab by slab, a
        quarter, half and three quarters, gap by gap)."""
        ev = self.events
        if not any(len(g) for g in self.gaps):
            return np.zeros((0, 2)), np.zeros(0, int)
        gaps, first = self._padded()
        f = np.array([0.25, 0.5, 0.75])[None, :, None]                   # (1, 3, 1)
        x0, x1 = ev[:-1, None, None], ev[1:, None, None]
        x = np.broadcast_to(x0 + f * (x1 - x0), (len(gaps), 3, gaps.shape[1]))
        g = gaps[:, None]                                                # (S, 1, G, 6)
        lo = g[..., 0] + f * (g[..., 2] - g[..., 0])
        hi = g[..., 1] + f * (g[..., 3] - g[..., 1])
        real = np.broadcast_to(~np.isnan(gaps[:, None, :, 0]), x.shape)
        ids = np.broadcast_to(first[:, None, None] + np.arange(gaps.shape[1]), x.shape)
        return np.stack([x[real], (0.5 * (lo + hi))[real]], 1), ids[real]


def _crossings(S):
    """x of every proper crossing between segments S (n, 2, 2)."""
    p, r = S[:, 0], S[:, 1] - S[:, 0]
    i, j = np.triu_indices(len(S), 1)
    den = r[i, 0] * r[j, 1] - r[i, 1] * r[j, 0]
    ok = np.abs(den) > 1e-15
    i, j, den = i[ok], j[ok], den[ok]
    d = p[j] - p[i]
    t = (d[:, 0] * r[j, 1] - d[:, 1] * r[j, 0]) / den
    u = (d[:, 0] * r[i, 1] - d[:, 1] * r[i, 0]) / den
    hit = (t > 0) & (t < 1) & (u > 0) & (u < 1)
    return (p[i, 0] + t * r[i, 0])[hit]


class FreeSpace:
    """Components of free configuration space within a region, from slices at the given
    angles (refined where needed); component(q) labels a free configuration."""

    def __init__(self, model, region, alphas, resolution: float = RESOLUTION,
                 max_depth: int = 10):
        self.model = model
        (xlo, xhi), (ylo, yhi), (alo, ahi) = region
        self.box = ((xlo, xhi), (ylo, yhi))
        self.radius = float(max(np.linalg.norm(pb, axis=1).max() for pb in model.pieces_b))
        self.resolution = resolution
        self.uf = _UF()
        alphas = np.unique(np.clip(np.asarray(alphas, float), alo, ahi))
        self.slices = {float(a): Slice(model, a, self.box, self.uf) for a in alphas}
        self.stats = {"slices": len(alphas), "refined": 0}
        keys = sorted(self.slices)
        for a, b in zip(keys, keys[1:]):
            self._link(self.slices[a], self.slices[b], max_depth)
        self.stats["slices"] = len(self.slices)

    def _slice(self, alpha):
        alpha = float(alpha)
        if alpha not in self.slices:
            self.slices[alpha] = Slice(self.model, alpha, self.box, self.uf)
        return self.slices[alpha]

    def _link(self, A: Slice, B: Slice, depth: int) -> None:
        d_alpha = B.alpha - A.alpha
        turn = self.radius * abs(d_alpha)
        pending = []                # (gap in one, gap in other, point, alpha of the point)
        for src, dst in ((A, B), (B, A)):
            pts, ids = src.points()
            if not len(pts):
                continue
            q = np.concatenate([pts, np.full((len(pts), 1), src.alpha)], 1)
            sep = separation(self.model, q)
            others = dst.locate_many(pts[:, 0], pts[:, 1])
            for (x, y), gid, c, other in zip(pts.tolist(), ids.tolist(), sep.tolist(),
                                             others.tolist()):
                if c <= _TOL or other < 0:
                    continue
                if c > turn + _TOL:
                    self.uf.union(int(gid), other)
                else:
                    pending.append((int(gid), other, x, y))
        if not pending:
            return
        # a pending pair whose two gaps are already one component needs nothing more
        pending = [p for p in pending if self.uf.find(p[0]) != self.uf.find(p[1])]
        if not pending:
            return
        if depth > 0 and turn > self.resolution:
            mid = self._slice(0.5 * (A.alpha + B.alpha))
            self.stats["refined"] += 1
            self._link(A, mid, depth - 1)
            self._link(mid, B, depth - 1)
            return
        for g1, g2, x, y in pending:
            ang = A.alpha + d_alpha * np.linspace(0.0, 1.0, 5)
            q = np.stack([np.full(5, x), np.full(5, y), ang], 1)
            if (separation(self.model, q) > 0).all():
                self.uf.union(g1, g2)

    def component(self, q):
        """Component id of free configuration q (mm, mm, rad), or None when it cannot be
        told (q not free, or no slice reached from it with a certificate)."""
        x, y, a = (float(v) for v in q)
        return self._component(x, y, a, separation(self.model, np.array([[x, y, a]]))[0])

    def component_many(self, Q) -> list:
        """component(q) for each row of Q (one overlap check for all of them)."""
        Q = np.asarray(Q, float)
        if not len(Q):
            return []
        sep = separation(self.model, Q)
        # _component's tests point by point, its slice lookups batched per slice (locate
        # is row-wise): each point's slices to try, in _component's order
        keys = np.array(sorted(self.slices))
        tries = []
        for (x, y, a), c in zip(Q, sep):
            a = float(a)
            if c <= 0:
                tries.append(())
            elif a in self.slices:
                tries.append((a,))
            else:
                k = int(np.searchsorted(keys, a))
                tries.append(tuple(float(keys[j]) for j in (k - 1, k) if 0 <= j < len(keys)
                                   and c > self.radius * abs(keys[j] - a) + _TOL))
        out = [None] * len(Q)
        for r in range(2):
            groups: dict = {}
            for i, t in enumerate(tries):
                if out[i] is None and len(t) > r:
                    groups.setdefault(t[r], []).append(i)
            for a, rows in groups.items():
                for i, g in zip(rows, self.slices[a].locate_many(Q[rows, 0], Q[rows, 1])):
                    if g >= 0:
                        out[i] = self.uf.find(int(g))
        return out

    def _component(self, x, y, a, clearance):
        if clearance <= 0:
            return None
        sl = self.slices.get(a)
        if sl is not None:
            g = sl.locate(x, y)
            return None if g is None else self.uf.find(g)
        keys = np.array(sorted(self.slices))
        k = int(np.searchsorted(keys, a))
        for j in (k - 1, k):
            if 0 <= j < len(keys) and clearance > self.radius * abs(keys[j] - a) + _TOL:
                g = self.slices[float(keys[j])].locate(x, y)
                if g is not None:
                    return self.uf.find(g)
        return None

    def components(self) -> int:
        return len({self.uf.find(i) for i in range(len(self.uf.parent))})


PUSH = (1e-4, 1e-3, 1e-2)   # mm: steps off a contact configuration into free space


def neighbour_component(model, space: FreeSpace, marking, q):
    """The component of the free configurations next to configuration q of `marking`: q
    moved in x-y away from every contact of the marking (PUSH), or None."""
    q = np.asarray(q, float)
    if not marking:
        return space.component(q)
    idx = [model.index[p] for p in sorted(marking)]
    N = model.gradients(q[None], idx)[0][:, :2]
    d = np.linalg.lstsq(N, np.ones(len(idx)), rcond=None)[0]
    if not np.all(N @ d > 0):
        return None
    d = d / np.linalg.norm(d)
    for step in PUSH:
        p = q.copy()
        p[:2] += step * d
        k = space.component(p)
        if k is not None:
            return k
    return None


def push_directions(model, marking, Q):
    """(dirs (n, 2), rows): the unit direction in x, y that opens every pair of `marking`
    at each configuration of Q (n, 3), for the rows where one does."""
    idx = [model.index[p] for p in sorted(marking)]
    grads = model.gradients(Q, idx)[:, :, :2]
    dirs = np.zeros((len(Q), 2))
    todo = []
    for r, N in enumerate(grads):
        d = np.linalg.lstsq(N, np.ones(len(idx)), rcond=None)[0]
        if np.all(N @ d > 0):
            dirs[r] = d / np.linalg.norm(d)
            todo.append(r)
    return dirs, todo


def neighbour_components(model, space: FreeSpace, marking, Q) -> list:
    """neighbour_component for every configuration of Q (n, 3), with the gradients and
    the overlap checks of each push done for all of them at once (the same values)."""
    Q = np.asarray(Q, float)
    if not marking:
        return space.component_many(Q)
    dirs, todo = push_directions(model, marking, Q)
    out = [None] * len(Q)
    for step in PUSH:
        if not todo:
            break
        P = Q[todo].copy()
        P[:, :2] += step * dirs[todo]
        left = []
        for r, k in zip(todo, space.component_many(P)):
            if k is None:
                left.append(r)
            else:
                out[r] = k
        todo = left
    return out


class Separation(geometry.Separation):
    """geometry.Separation for one contact model's pieces."""

    def __init__(self, model):
        super().__init__(model.pieces_b, model.pieces_a)


def separation(model, q) -> np.ndarray:
    """model.separation(q) (its pieces' normals computed once)."""
    return model.separation(q)
