"""Planar polygon geometry: checks, convex decomposition, rigid motion, overlap depth.

Pure numpy. Polygons are (n, 2) arrays listed with positive signed area.
"""
from __future__ import annotations

import numpy as np


def rotation(alpha):
    """R(alpha) for a scalar or an array of angles: shape (..., 2, 2)."""
    c, s = np.cos(alpha), np.sin(alpha)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def transform(points, q):
    """Points of frame b expressed in frame a for configurations q (..., 3) -> (..., n, 2)."""
    q = np.asarray(q, float)
    c, s = np.cos(q[..., 2])[..., None], np.sin(q[..., 2])[..., None]
    px, py = points[:, 0], points[:, 1]
    return np.stack([q[..., 0:1] + c * px - s * py, q[..., 1:2] + s * px + c * py], -1)


def signed_area(pts) -> float:
    pts = np.asarray(pts, float)
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_intersect(p1, p2, p3, p4) -> bool:
    d1, d2 = _cross(p3, p4, p1), _cross(p3, p4, p2)
    d3, d4 = _cross(p1, p2, p3), _cross(p1, p2, p4)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 * d2 < 0 and d3 * d4 < 0:
        return True

    def on(p, q, r):  # r collinear with p-q and within its box
        return (min(p[0], q[0]) - 1e-12 <= r[0] <= max(p[0], q[0]) + 1e-12
                and min(p[1], q[1]) - 1e-12 <= r[1] <= max(p[1], q[1]) + 1e-12)

    eps = 1e-12
    return ((abs(d1) < eps and on(p3, p4, p1)) or (abs(d2) < eps and on(p3, p4, p2))
            or (abs(d3) < eps and on(p1, p2, p3)) or (abs(d4) < eps and on(p1, p2, p4)))


def self_intersection(pts):
    """(i, j) of two non-adjacent edges that touch or cross, or None if the polygon is simple."""
    pts = [tuple(p) for p in np.asarray(pts, float)]
    n = len(pts)
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            if _segments_intersect(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]):
                return i, j
    return None


def convex_flags(pts) -> np.ndarray:
    """True where the interior angle at a vertex is below 180 degrees."""
    pts = np.asarray(pts, float)
    prev, nxt = np.roll(pts, 1, 0), np.roll(pts, -1, 0)
    e1, e2 = pts - prev, nxt - pts
    return (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > 1e-12


def outward_normals(pts) -> np.ndarray:
    """Unit outward normal of each edge i (from vertex i to i+1) of a CCW polygon."""
    pts = np.asarray(pts, float)
    d = np.roll(pts, -1, 0) - pts
    n = np.stack([d[:, 1], -d[:, 0]], -1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _is_convex(poly) -> bool:
    return bool(np.all(convex_flags(poly) | _collinear(poly)))


def _collinear(pts) -> np.ndarray:
    pts = np.asarray(pts, float)
    prev, nxt = np.roll(pts, 1, 0), np.roll(pts, -1, 0)
    e1, e2 = pts - prev, nxt - pts
    return np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) <= 1e-12


def convex_decomposition(pts) -> list:
    """Split a simple CCW polygon into convex pieces (lists of vertex indices).

    Ear clipping, then Hertel-Mehlhorn: drop diagonals while the merged piece stays convex.
    At most four times the optimal number of pieces; for assembly parts (a few notches) it
    is the obvious decomposition.
    """
    pts = np.asarray(pts, float)
    idx = list(range(len(pts)))
    if _is_convex(pts):
        return [idx]
    tris = []
    while len(idx) > 3:
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = pts[i0], pts[i1], pts[i2]
            if _cross(a, b, c) <= 1e-12:
                continue
            inside = False
            for j in idx:
                if j in (i0, i1, i2):
                    continue
                p = pts[j]
                if _cross(a, b, p) >= -1e-12 and _cross(b, c, p) >= -1e-12 and _cross(c, a, p) >= -1e-12:
                    inside = True
                    break
            if not inside:
                tris.append([i0, i1, i2])
                idx.pop(k)
                break
        else:  # numerically degenerate remainder
            break
    tris.append(idx)
    pieces = tris
    merged = True
    while merged:
        merged = False
        for a in range(len(pieces)):
            for b in range(a + 1, len(pieces)):
                m = _merge(pieces[a], pieces[b])
                if m is not None and _is_convex(pts[m]):
                    pieces[a] = m
                    pieces.pop(b)
                    merged = True
                    break
            if merged:
                break
    return pieces


def _merge(p, q):
    """Merge two index cycles sharing exactly one edge, or None."""
    for i in range(len(p)):
        u, v = p[i], p[(i + 1) % len(p)]
        for j in range(len(q)):
            if q[j] == v and q[(j + 1) % len(q)] == u:
                rest_q = [q[(j + 2 + k) % len(q)] for k in range(len(q) - 2)]
                return p[: i + 1] + rest_q + p[i + 1:]
    return None


class Separation:
    """separation() for fixed pieces: the fixture pieces padded to a common size (by
    repeating their first vertex and normal, which changes no minimum or maximum) and
    handled in one array operation per workpiece piece, their normals computed once.

    The 2-vector dot products are written out (x * x' + y * y': the sum einsum makes, to
    the bit, several times faster on a last axis of length 2)."""

    CHUNK = 4096          # configurations per block (arrays of (CHUNK, F, k, m))

    def __init__(self, pieces_b, pieces_a):
        self.pieces_b = [np.asarray(p, float) for p in pieces_b]
        pa = [np.asarray(p, float) for p in pieces_a]
        m = max(len(p) for p in pa)
        A = np.stack([np.concatenate([p, np.repeat(p[:1], m - len(p), 0)]) for p in pa])
        NA = np.stack([np.concatenate([n, np.repeat(n[:1], m - len(n), 0)])
                       for n in (outward_normals(p) for p in pa)])
        self.ax, self.ay = A[..., 0], A[..., 1]                     # (F, m)
        self.nax, self.nay = NA[..., 0], NA[..., 1]
        # bounding circles (centre: the vertices' mean) for no_overlap
        self._ca = np.array([p.mean(0) for p in pa])
        self._ra = np.array([np.linalg.norm(p - p.mean(0), axis=1).max() for p in pa])
        self._cb = [p.mean(0) for p in self.pieces_b]
        self._rb = [float(np.linalg.norm(p - p.mean(0), axis=1).max()) for p in self.pieces_b]

    def __call__(self, q) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, float))
        if len(q) <= self.CHUNK:
            return self._block(q)
        return np.concatenate([self._block(q[s:s + self.CHUNK])
                               for s in range(0, len(q), self.CHUNK)])

    def _block(self, q):
        worst = np.full(len(q), np.inf)
        for pb in self.pieces_b:
            worst = np.minimum(worst, self._piece(pb, q).min(0))
        return worst

    def _piece(self, pb, q):
        """(F, N): the separating-axis value of workpiece piece pb against every fixture
        piece at configurations q; configurations on the last axis (contiguous: numpy's
        fast inner loops), pieces, edges and vertices on the leading ones."""
        ax, ay = self.ax[:, None, :, None], self.ay[:, None, :, None]       # (F, 1, m, 1)
        bx, by = self.ax[:, :, None, None], self.ay[:, :, None, None]       # (F, m, 1, 1)
        nax, nay = self.nax[:, :, None, None], self.nay[:, :, None, None]
        wb = transform(pb, q)                                       # (N, k, 2)
        wx, wy = np.ascontiguousarray(wb[..., 0].T), np.ascontiguousarray(wb[..., 1].T)
        ex, ey = np.roll(wx, -1, 0) - wx, np.roll(wy, -1, 0) - wy    # (k, N) edges
        norm = np.sqrt(ey * ey + ex * ex)
        nx, ny = ey / norm, -ex / norm                              # outward normals
        # axes of the workpiece piece: min over fixture vertices of (f - w_i) . n_i
        s1 = ((ax - wx[None, :, None]) * nx[None, :, None]
              + (ay - wy[None, :, None]) * ny[None, :, None]).min(2).max(1)   # (F, N)
        # axes of the fixture piece: min over workpiece vertices of (w - a_j) . n_j
        s2 = ((wx - bx) * nax + (wy - by) * nay).min(2).max(1)      # (F, N)
        return np.maximum(s1, s2)

    def no_overlap(self, q, tol: float) -> np.ndarray:
        """(N,) bool: self(q) >= -tol, evaluating only the workpiece pieces whose bounding
        circle comes near some fixture piece's. Two convex pieces with disjoint circles are
        disjoint, so an edge normal separates them and their value is > 0: leaving them
        out changes no answer (the state search classifies candidates with this)."""
        q = np.atleast_2d(np.asarray(q, float))
        ok = np.ones(len(q), bool)
        for pb, cb, rb in zip(self.pieces_b, self._cb, self._rb):
            c = transform(cb[None], q)[:, 0]                        # (N, 2) circle centres
            gap = np.hypot(c[:, None, 0] - self._ca[:, 0], c[:, None, 1] - self._ca[:, 1])
            rows = np.flatnonzero(ok & (gap <= rb + self._ra + CIRCLE_MARGIN).any(1))
            for s in range(0, len(rows), self.CHUNK):
                r = rows[s:s + self.CHUNK]
                ok[r] = self._piece(pb, q[r]).min(0) >= -tol
        return ok


CIRCLE_MARGIN = 1e-3      # mm: bounding circles nearer than this count as touching


def separation(pieces_b, pieces_a, q) -> np.ndarray:
    """Signed separation of the workpiece from the fixture at configurations q (N, 3).

    Separating-axis theorem over every pair of convex pieces: positive = apart by at least
    that much, zero = touching, negative = overlapping by at least that depth (the true
    penetration depth for the deepest piece pair). Returns shape (N,).
    """
    return Separation(pieces_b, pieces_a)(q)


def polygon_inertia(pts, density=1.0):
    """Area, centroid and second moment about the origin of a CCW polygon."""
    pts = np.asarray(pts, float)
    x0, y0 = pts[:, 0], pts[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    cr = x0 * y1 - x1 * y0
    area = 0.5 * cr.sum()
    cx = ((x0 + x1) * cr).sum() / (6 * area)
    cy = ((y0 + y1) * cr).sum() / (6 * area)
    j = ((x0 * x0 + x0 * x1 + x1 * x1 + y0 * y0 + y0 * y1 + y1 * y1) * cr).sum() / 12.0
    return area, (cx, cy), density * j
