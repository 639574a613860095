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
    return np.stack([R[..., 0, 0] * x0 + R[..., 0, 1] * x1,
                     R[..., 1, 0] * x0 + R[..., 1, 1] * x1], -1)


def _dot(x, y):
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1]


def _perp(x):
    """J x: (J R) x = J (R x) to the bit (J's entries are 0 and +-1)."""
    return np.stack([-x[..., 1], x[..., 0]], -1)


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
