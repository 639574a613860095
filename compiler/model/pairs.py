"""The geometry of a contact pair, stated once (compiler/model/contact.py evaluates it).

A pair is a vertex of one body on a surface of the other; with q = (x, y, alpha),
p = (x, y), R = R(alpha) and J = [[0, -1], [1, 0]] (dR/dalpha = J R):

  WorkpieceVertex: vertex v (frame b) on fixture surface (d, u, n in frame a)
      h = (p + R v - d) . n                         a = [n_x, n_y, (J R v) . n]
  FixtureVertex: vertex w (frame a) on workpiece surface (d, u, m in frame b)
      h = (w - p - R d) . (R m)                     a = [-(R m)_x, -(R m)_y, (w - p) . (J R m)]

Every use of the model (ContactModel.evaluate, segment_gradients, closing and the gathered
evaluate_pairs) takes these quantities from here; the arithmetic is the one the compiled
tables were computed with, operation for operation (the tables stay bit-identical).
"""
from __future__ import annotations

import numpy as np


# 2-vectors and 2x2 matrices written out: the sums einsum makes, to the bit, several times
# faster on axes of length 2 (tests/test_compile_speed_equivalence.py)
def _rot(R, x):
    """R x for R (..., 2, 2) and x (..., 2), broadcast."""
    x0, x1 = x[..., 0], x[..., 1]
    return _pair(R[..., 0, 0] * x0 + R[..., 0, 1] * x1, R[..., 1, 0] * x0 + R[..., 1, 1] * x1)


def _pair(a, b):
    """np.stack([a, b], -1) for two arrays of one shape, without stack's overhead (these
    run millions of times in a compile)."""
    out = np.empty(a.shape + (2,), np.result_type(a, b))
    out[..., 0] = a
    out[..., 1] = b
    return out


def _dot(x, y):
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1]


def _perp(x):
    """J x: (J R) x = J (R x) to the bit (J's entries are 0 and +-1)."""
    return _pair(-x[..., 1], x[..., 0])


class PairGeometry:
    """The one statement of a pair's geometry: the pairs of one kind at configurations
    (R, p), in world axes with the origin at the reference point of the body carrying the
    surface (the fixture's origin for a workpiece vertex, the workpiece's p for a fixture
    vertex), so that the vertex relative to a surface point is vertex - point.

    Arrays broadcast: every configuration with every pair (R (N, 1, 2, 2), p (N, 1, 2), pair
    data (P, ...)), or one pair per configuration (R (N, 2, 2), p (N, 2), pair data (N, ...)).
    Both kinds have the same attributes:
        R (..., 2, 2)          R(alpha)
        vertex (..., 2) mm     the vertex
        u, n (..., 2)          the surface's unit direction and outward normal
        L (...) mm             the surface's length
        d, d_u (..., 2)        the surface's start (mm) and direction in its own body's frame
        edges (..., 2, 2)      the vertex's two edge directions (unit)
    and methods point, rel, h, t, a, cone, end_distance (below).
    """

    _rel = None

    @staticmethod
    def gathered(model, R, p, idx):
        """(rows, geometry) for each kind present among pair indices idx, one per row of
        R (N, 2, 2) and p (N, 2): rows is the boolean mask of that kind's rows."""
        idx = np.asarray(idx)
        w = idx < model.n_w
        out = []
        if w.any():
            out.append((w, WorkpieceVertex(model, idx[w], R[w], p[w])))
        f = ~w
        if f.any():
            out.append((f, FixtureVertex(model, idx[f] - model.n_w, R[f], p[f])))
        return out

    def rel(self, x=None):
        """The vertex relative to surface point x (the surface's frame; default its start)."""
        if x is not None:
            return self.vertex - self.point(x)
        if self._rel is None:
            self._rel = self.vertex - self.point()
        return self._rel

    def h(self):
        """Eq. (6): the vertex's signed distance to the surface's line (mm)."""
        return _dot(self.rel(), self.n)

    def t(self):
        """Where the vertex projects along the segment, a fraction of its length."""
        return _dot(self.rel(), self.u) / self.L

    def cone(self):
        """The smaller cosine between the vertex's two edges and the surface's normal."""
        return _dot(self.edges, self.n[..., None, :]).min(-1)

    def end_distance(self, tc):
        """Distance from the vertex to the surface point at fraction tc, and its gradient in
        q (1, 1, mm/rad): the segment distance beyond the segment's ends."""
        end = self.d + tc[..., None] * self.L[..., None] * self.d_u   # the surface's frame
        r = self.rel(end)
        dist = np.linalg.norm(r, axis=-1)
        return dist, self._end_gradient(r / np.maximum(dist, 1e-300)[..., None], end)


class WorkpieceVertex(PairGeometry):
    """Workpiece vertex v (frame b) on fixture surface (d, u, n in frame a): vertex p + R v,
    surface points as they are; a = [n_x, n_y, (J R v) . n]."""

    def __init__(self, model, i, R, p):
        self.R, self.d, self.d_u = R, model.w_d[i], model.w_u[i]
        self.u, self.n, self.L = model.w_u[i], model.w_n[i], model.w_len[i]
        self.Rv = _rot(R, model.w_v[i])
        self.vertex = p + self.Rv
        self._v = model.w_v[i]
        self._edges = model.w_edges[i]

    def point(self, x=None):
        """Surface point x (frame a: world) in these coordinates; default the start."""
        return self.d if x is None else x

    @property
    def edges(self):
        return _rot(self.R[..., None, :, :], self._edges)

    def a(self):
        JRv = _perp(self.Rv)
        n = np.broadcast_to(self.n, JRv.shape)
        return np.concatenate([n, _dot(JRv, self.n)[..., None]], -1)

    def _end_gradient(self, rh, end):
        JRv = _perp(self.Rv)
        return np.concatenate([rh, _dot(rh, JRv)[..., None]], -1)


class FixtureVertex(PairGeometry):
    """Fixture vertex w (frame a) on workpiece surface (d, u, m in frame b): vertex w - p,
    surface points R x, direction R u, normal R m; a = [-(R m)_x, -(R m)_y, (w - p) . (J R m)]
    (the alpha-derivative collapses: (J R d) . (R m) + (R d) . (J R m) = 0)."""

    def __init__(self, model, j, R, p):
        self.R, self.d, self.d_u = R, model.f_d[j], model.f_u[j]
        self._m = model.f_m[j]
        self.n = _rot(R, self._m)
        self.u = _rot(R, model.f_u[j])
        self.L = model.f_len[j]
        self.w = model.f_w[j]                  # the vertex in the fixture's (world) frame
        self.vertex = self.w - p
        self.edges = model.f_edges[j]

    def point(self, x=None):
        """Surface point x (frame b) in these coordinates, R x; default the start."""
        return _rot(self.R, self.d if x is None else x)

    def a(self):
        JRm = _perp(self.n)
        return np.concatenate([-self.n, _dot(self.vertex, JRm)[..., None]], -1)

    def _end_gradient(self, rh, end):
        JRe = _perp(_rot(self.R, end))
        return np.concatenate([-rh, -_dot(rh, JRe)[..., None]], -1)


def segment_gradient_rows(model, R, p, idx, with_dist: bool = False):
    """(N, 3): the segment distance's gradient of pair idx[k] at (R[k], p[k]), one pair per
    row -- the gradient of h (PairGeometry.a) while the vertex projects on the segment,
    of the distance to the nearer end (end_distance) beyond it. The classes' arithmetic
    written out per coordinate on 1-D arrays, operation for operation (to the bit:
    tests/test_compile_speed_equivalence.py), without their (N, 2) stacks: the approach
    cap's force bound takes millions of these (ContactModel.pair_gradients). with_dist:
    (dist (N,), grad), dist the segment distance (h on the segment, beyond it |r|)."""
    out = np.empty((len(idx), 3))
    dist = np.empty(len(idx)) if with_dist else None
    r00, r01, r10, r11 = R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1]
    w = idx < model.n_w
    for rows, fixed in ((w, False), (~w, True)):
        if not rows.any():
            continue
        k = idx[rows] - (model.n_w if fixed else 0)
        a00, a01, a10, a11 = r00[rows], r01[rows], r10[rows], r11[rows]
        px, py = p[rows, 0], p[rows, 1]
        if not fixed:                 # WorkpieceVertex: vertex p + R v on a fixed surface
            d, du, L = model.w_d[k], model.w_u[k], model.w_len[k]
            v0, v1 = model.w_v[k, 0], model.w_v[k, 1]
            Rv0, Rv1 = a00 * v0 + a01 * v1, a10 * v0 + a11 * v1
            X0, X1 = px + Rv0, py + Rv1
            n0, n1, U0, U1 = model.w_n[k, 0], model.w_n[k, 1], du[:, 0], du[:, 1]
            t = ((X0 - d[:, 0]) * U0 + (X1 - d[:, 1]) * U1) / L
            g = [n0, n1, (-Rv1) * n0 + Rv0 * n1]
            h = (X0 - d[:, 0]) * n0 + (X1 - d[:, 1]) * n1 if with_dist else None
        else:                         # FixtureVertex: fixed vertex w on the part's surface
            d, du, L, m = model.f_d[k], model.f_u[k], model.f_len[k], model.f_m[k]
            N0, N1 = a00 * m[:, 0] + a01 * m[:, 1], a10 * m[:, 0] + a11 * m[:, 1]
            U0, U1 = a00 * du[:, 0] + a01 * du[:, 1], a10 * du[:, 0] + a11 * du[:, 1]
            X0, X1 = model.f_w[k, 0] - px, model.f_w[k, 1] - py
            D0, D1 = a00 * d[:, 0] + a01 * d[:, 1], a10 * d[:, 0] + a11 * d[:, 1]
            t = ((X0 - D0) * U0 + (X1 - D1) * U1) / L
            g = [-N0, -N1, X0 * (-N1) + X1 * N0]
            h = (X0 - D0) * N0 + (X1 - D1) * N1 if with_dist else None
        beyond = (t < 0) | (t > 1)
        if beyond.any():
            tL = np.clip(t, 0.0, 1.0) * L
            e0, e1 = d[:, 0] + tL * du[:, 0], d[:, 1] + tL * du[:, 1]
            if fixed:
                e0, e1 = a00 * e0 + a01 * e1, a10 * e0 + a11 * e1
            q0, q1 = X0 - e0, X1 - e1
            norm = np.sqrt(q0 * q0 + q1 * q1)
            den = np.maximum(norm, 1e-300)
            h0, h1 = q0 / den, q1 / den
            if fixed:
                end = [-h0, -h1, -(h0 * (-e1) + h1 * e0)]
            else:
                end = [h0, h1, h0 * (-Rv1) + h1 * Rv0]
            g = [np.where(beyond, b, a) for a, b in zip(g, end)]
            h = np.where(beyond, norm, h) if with_dist else None
        for c in range(3):
            out[rows, c] = g[c]
        if with_dist:
            dist[rows] = h
    return (dist, out) if with_dist else out
