"""The contact model of §3: every candidate pair, h(q) of eq. (6), a_i(q) of eq. (10).

A pair is a vertex phi of one body on a surface psi of the other: a workpiece vertex on a
fixture surface, or a fixture vertex on a workpiece surface. Their h and a_i are stated
once, in compiler/model/pairs.py; n and m are outward normals, so h > 0 is separation and
h = 0 is contact (eq. 7).

A pair is *active* at q when h = 0, the contact point lies on the closed surface segment,
and the body carrying the vertex lies locally on the outer side of the surface's line (both
edges at the vertex point away from the surface). The last condition decides corner-on-
corner contacts: when vertex b reaches the corner 1 that ends surface 5, the active pairs
are b-5 and the 1-on-face pair of the face about to slide over the corner, as in the
paper's {b-5, 1-e}, not every pair whose h happens to vanish there.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from compiler.model import geometry
from compiler.model.pairs import (FixtureVertex, PairGeometry, WorkpieceVertex,
                                  segment_gradient_rows)
from compiler.task.records import Pair, Task

@dataclass(frozen=True, eq=False)
class ContactEval:
    """ContactModel.evaluate: every asked pair (P columns, in the order asked) at N
    configurations q (mm, mm, rad)."""

    h: np.ndarray        # (N, P) mm: eq. (6), the vertex's signed distance to the surface's
                         #   line; > 0 apart, 0 in contact
    a: np.ndarray        # (N, P, 3) eq. (10), dh/dq: 1 (mm/mm) in x and y, mm/rad in alpha
    t: np.ndarray        # (N, P) 1: where the vertex projects along the surface segment,
                         #   as a fraction of its length (0..1 on the segment)
    cone: np.ndarray     # (N, P) 1: the smaller cosine between the vertex's two edges and
                         #   the surface's outward normal (>= 0: the body lies outside)

    def __getitem__(self, name: str) -> np.ndarray:
        # the dict this record replaced: compiler/synthesis/controls.py (not the contact
        # model's to edit) still reads ev["a"] and ev["h"]; new code uses the attributes
        return getattr(self, name)


class ContactModel:
    """All candidate contact pairs of a task, evaluated in closed form for many q at once."""

    def __init__(self, task: Task):
        self.task = task
        scale = max(max(abs(c) for p in b.polygons for v in p.vertices for c in v)
                    for b in (task.workpiece, task.fixture))
        self.tol_h = 1e-9 * scale          # mm: |h| below this is contact
        self.tol_overlap = 1e-8 * scale    # mm: overlap below this is touching
        self.tol_t = 1e-9                  # fraction of a surface's length
        self.tol_cone = 1e-9
        self.pieces_b = _pieces(task.workpiece)
        self.pieces_a = _pieces(task.fixture)
        self._separation = geometry.Separation(self.pieces_b, self.pieces_a)
        wv = _vertices(task.workpiece)
        fv = _vertices(task.fixture)
        ws = _surfaces(task.workpiece)
        fs = _surfaces(task.fixture)
        pairs, rows_w, rows_f = [], [], []
        for v in wv:
            for s in fs:
                pairs.append(Pair(v["label"], s["label"], True))
                rows_w.append((v, s))
        for v in fv:
            for s in ws:
                pairs.append(Pair(v["label"], s["label"], False))
                rows_f.append((v, s))
        self.pairs = pairs
        self.labels = [p.label for p in pairs]
        self.index = {lab: i for i, lab in enumerate(self.labels)}
        self.n_w = len(rows_w)

        def stack(rows, key, part):
            return np.array([r[part][key] for r in rows], float).reshape(len(rows), -1)

        # workpiece-vertex pairs: vertex in b, surface in a
        self.w_v = stack(rows_w, "p", 0)
        self.w_edges = stack(rows_w, "edges", 0).reshape(-1, 2, 2)
        self.w_d, self.w_u = stack(rows_w, "d", 1), stack(rows_w, "u", 1)
        self.w_n, self.w_len = stack(rows_w, "n", 1), stack(rows_w, "len", 1)[:, 0]
        # fixture-vertex pairs: vertex in a, surface in b
        self.f_w = stack(rows_f, "p", 0)
        self.f_edges = stack(rows_f, "edges", 0).reshape(-1, 2, 2)
        self.f_d, self.f_u = stack(rows_f, "d", 1), stack(rows_f, "u", 1)
        self.f_m, self.f_len = stack(rows_f, "n", 1), stack(rows_f, "len", 1)[:, 0]

    # --- closed-form evaluation -------------------------------------------------------
    def _kinds(self, q, which=None):
        """The two kinds of pair at configurations q (N, 3), every q with every pair of
        `which` (both kinds' columns in _split order): (workpiece-vertex, fixture-vertex)."""
        p, R = q[:, :2], geometry.rotation(q[:, 2])
        iw, jf = self._split(which)
        return (WorkpieceVertex(self, iw, R[:, None], p[:, None]),
                FixtureVertex(self, jf, R[:, None], p[:, None]))

    def evaluate(self, q, which=None) -> "ContactEval":
        """h, a, contact-point fraction t and cone margin for configurations q (N, 3).

        `which` restricts to a subset of pair indices (array), in that order.
        """
        return ContactEval(*self._fields(q, which, ("h", "a", "t", "cone")))

    def _fields(self, q, which, names):
        """The named ContactEval arrays only (the same values: each is computed on its own;
        the cone margin, which rotates every vertex's edges, costs the most)."""
        q = np.atleast_2d(np.asarray(q, float))
        parts = [[getattr(g, name)() for name in names] for g in self._kinds(q, which)]
        out = [np.concatenate([w, f], 1) for w, f in zip(*parts)]
        if which is not None:  # restore the caller's order
            inv = self._caller_order(which)
            out = [x[:, inv] for x in out]
        return out

    def segment_gradients(self, q, which=None):
        """Distance of each pair's vertex to its surface *segment* and its gradient.

        Equal to (h, a_i) while the vertex projects inside the segment (0 <= t <= 1). Beyond
        an end, the distance that must shrink for the contact to be gained is the distance
        to that end, |r|, with gradient r_hat . d r / dq: the paper's h, the distance to the
        surface's line, is then negative without any overlap (a corner approaching a
        corner) and eq. (17) on it would push the wrong way. Returns (dist (N, P),
        grad (N, P, 3)).
        """
        q = np.atleast_2d(np.asarray(q, float))
        h, a, t = self._fields(q, which, ("h", "a", "t"))       # a: a new array
        idx = np.arange(len(self.labels)) if which is None else np.asarray(which, int)
        out = (t < 0) | (t > 1)
        if not out.any():
            return h, a
        dist = h.copy()
        n_i, k_j = np.nonzero(out)
        R = geometry.rotation(q[:, 2])[n_i]
        # every such entry is beyond its segment's end (the same t): its end distance
        dist[n_i, k_j], a[n_i, k_j] = segment_gradient_rows(self, R, q[n_i, :2], idx[k_j],
                                                            with_dist=True)
        return dist, a

    def pair_gradients(self, q, idx, R=None):
        """segment_gradients' gradient of pair idx[k] at configuration q[k] only (one pair
        per row, the same arithmetic to the bit), (N, 3); R: rotation(q[:, 2]) if at hand.
        The approach cap's force bound needs a few landing pairs per configuration, not
        every pair at each."""
        q = np.atleast_2d(np.asarray(q, float))
        idx = np.asarray(idx, int)
        R = geometry.rotation(q[:, 2]) if R is None else R
        return segment_gradient_rows(self, R, q[:, :2], idx)

    def project(self, marking, q, iters: int = 8, rowwise: bool = False):
        """Configurations q (N, 3) moved onto the contact manifold of `marking` (every pair's
        h = 0), by Gauss-Newton steps in x and y (alpha kept) for one or two pairs, and
        minimum-norm steps in (x, y, l alpha) for three or more (the state is then a point
        or a curve in q). Used to evaluate a state's command where the state can occur: a
        grid node off the manifold gets the command of the nearest configuration on it.

        The steps stop when every row is within tol_h; rowwise: each row stops on its own
        (every row as if projected alone)."""
        q = np.atleast_2d(np.asarray(q, float)).copy()
        if not marking:
            return q
        idx = [self.index[p] for p in sorted(marking)]
        xy_only = len(idx) <= 2
        scale = np.array([1.0, 1.0, self.task.lever])
        rows = np.arange(len(q)) if rowwise else slice(None)     # the rows still moving
        for _ in range(iters):
            h, a = self._fields(q[rows], idx, ("h", "a"))        # (n, k), (n, k, 3)
            if rowwise:
                moving = ~(np.abs(h).max(1) < self.tol_h)
                rows, h, a = rows[moving], h[moving], a[moving]
                if not len(rows):
                    break
            elif np.abs(h).max() < self.tol_h:
                break
            if xy_only and len(idx) == 1:                         # closed form: a h / |a|^2
                g = a[:, 0, :2]
                q[rows, :2] -= g * (h[:, :1] / np.maximum((g * g).sum(1, keepdims=True), 1e-300))
            elif xy_only:
                q[rows, :2] -= _solve_2x2(a[..., :2], h)
            else:
                aw = a / scale                                    # in u = W q coordinates
                step = np.linalg.pinv(aw) @ h[..., None]
                q[rows] -= step[..., 0] / scale
        return q

    def closing(self, q, qdot, which=None):
        """Segment distance (as segment_gradients) and its closing rate -d(dist)/dt along
        qdot (N, 3; mm/s, mm/s, rad/s), for configurations q (N, 3): (dist, rate), (N, P).

        The same quantity as -segment_gradients(q)[1] . qdot, computed directly from the
        points' velocities (a few times faster: no (N, P, 3) gradient), for the
        approach-speed cap that is evaluated for every pair at every table node. In two
        steps: closing_geometry (q only) and closing_rate (the velocities)."""
        geom = self.closing_geometry(q, which)
        return geom.dist.T, closing_rate(geom, qdot).T

    def closing_geometry(self, q, which=None) -> "ClosingGeometry":
        """What closing needs of configurations q (N, 3) before any velocity."""
        # Written per coordinate on (P, N) arrays (R = [[c, -s], [s, c]] as
        # geometry.rotation; configurations on the last axis, numpy's fast inner loops):
        # the arithmetic of the vector form, operation for operation (scalar.Geometry.closing
        # is the same for one pair), without its (N, P, 2) stacks.
        q = np.atleast_2d(np.asarray(q, float))
        iw, jf = self._split(which)
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        x, y = q[:, 0], q[:, 1]
        col = lambda a: a[:, None]                                  # pair data: (P, 1)
        # workpiece vertex P on a fixed fixture segment: closing = -r_hat . P', with
        # P' = p' + alpha' J R v
        v0, v1 = col(self.w_v[iw, 0]), col(self.w_v[iw, 1])
        Rv0, Rv1 = c * v0 - s * v1, s * v0 + c * v1
        d, u, n = self.w_d[iw], self.w_u[iw], self.w_n[iw]
        dist_w, h0_w, h1_w, line_w = _segment_closing(
            (x + Rv0) - col(d[:, 0]), (y + Rv1) - col(d[:, 1]), col(u[:, 0]), col(u[:, 1]),
            col(n[:, 0]), col(n[:, 1]), col(self.w_len[iw]))
        # fixed fixture vertex W on a workpiece segment: closing = r_hat . C', C the body
        # point at the foot of the perpendicular (or the segment's end), C' = p' + alpha'
        # J (C - p). Measured from the world origin (W - D, not the segment's start) as
        # the tables were compiled.
        d, u, m, L = self.f_d[jf], self.f_u[jf], self.f_m[jf], col(self.f_len[jf])
        U0, U1 = c * col(u[:, 0]) - s * col(u[:, 1]), s * col(u[:, 0]) + c * col(u[:, 1])
        N0, N1 = c * col(m[:, 0]) - s * col(m[:, 1]), s * col(m[:, 0]) + c * col(m[:, 1])
        D0 = x + (c * col(d[:, 0]) - s * col(d[:, 1]))
        D1 = y + (s * col(d[:, 0]) + c * col(d[:, 1]))
        e0, e1 = col(self.f_w[jf, 0]) - D0, col(self.f_w[jf, 1]) - D1
        f = np.clip((e0 * U0 + e1 * U1) / L, 0.0, 1.0)
        C0, C1 = D0 + f * L * U0, D1 + f * L * U1
        dist_f, h0_f, h1_f, line_f = _segment_closing(e0, e1, U0, U1, N0, N1, L)
        sign = np.concatenate([np.full((len(dist_w), 1), -1.0), np.ones((len(dist_f), 1))])
        geom = ClosingGeometry(sign, *(np.concatenate(pair, 0) for pair in (
            (dist_w, dist_f), (h0_w, h0_f), (h1_w, h1_f), (-Rv1, -(C1 - y)), (Rv0, C0 - x),
            (line_w, line_f), (np.broadcast_to(col(n[:, 0]), dist_w.shape), N0),
            (np.broadcast_to(col(n[:, 1]), dist_w.shape), N1))))
        if which is not None:
            inv = self._caller_order(which)
            if (inv != np.arange(len(inv))).any():    # sorted pairs are in order: no copy
                geom = geom.rows(inv)
        return geom

    def _caller_order(self, which):
        """Column permutation from (workpiece-vertex pairs, fixture-vertex pairs), the order
        _split evaluates them in, back to the order of `which`."""
        which = np.asarray(which, int)
        order = np.concatenate([np.flatnonzero(which < self.n_w), np.flatnonzero(which >= self.n_w)])
        inv = np.empty_like(order)
        inv[order] = np.arange(len(order))
        return inv

    def _split(self, which):
        if which is None:
            return slice(None), slice(None)
        which = np.asarray(which, int)
        return which[which < self.n_w], which[which >= self.n_w] - self.n_w

    def segment_lengths(self, which=None) -> np.ndarray:
        """(P,) mm: the surface segment's length of each pair (in the order of `which`)."""
        lengths = np.concatenate([self.w_len, self.f_len])
        return lengths if which is None else lengths[np.asarray(which, int)]

    def h(self, q, which=None):
        return self._fields(q, which, ("h",))[0]

    def gradients(self, q, which=None):
        """a_i(q) = dh_i/dq (eq. 10), shape (N, P, 3)."""
        return self._fields(q, which, ("a",))[0]

    def active(self, q, which=None, tol_h=None):
        """Boolean (N, P): the pair is in contact at q (see the module docstring)."""
        ev = self.evaluate(q, which)
        tol = self.tol_h if tol_h is None else tol_h
        return ((np.abs(ev.h) <= tol) & (ev.t >= -self.tol_t)
                & (ev.t <= 1 + self.tol_t) & (ev.cone >= -self.tol_cone))

    def separation(self, q):
        """Signed workpiece-fixture separation (mm): negative is overlap (N,)."""
        return self._separation(q)

    def marking_at(self, q) -> frozenset:
        act = self.active(np.asarray(q, float)[None])[0]
        return frozenset(self.labels[i] for i in np.flatnonzero(act))

    def constraint_matrix(self, q, places):
        """A of eq. (11): rows a_i(q) for the given place labels, shape (len(places), 3)."""
        idx = [self.index[p] for p in places]
        return self.gradients(np.asarray(q, float)[None], idx)[0]

    def gamma(self, marking, places):
        """Gamma = diag(gamma) of eq. (12) for a marking over the given place labels."""
        return np.diag([1.0 if p in marking else 0.0 for p in places])




def _solve_2x2(A, b):
    """Least-squares steps for (N, 2, 2) systems A x = b: Cramer's rule where A is well
    conditioned, the pseudo-inverse where it is not (parallel contact normals)."""
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    scale = np.maximum(np.abs(A).reshape(len(A), -1).max(1) ** 2, 1e-300)
    good = np.abs(det) > 1e-9 * scale
    x = np.empty((len(A), 2))
    d = np.where(good, det, 1.0)
    x[:, 0] = (A[:, 1, 1] * b[:, 0] - A[:, 0, 1] * b[:, 1]) / d
    x[:, 1] = (A[:, 0, 0] * b[:, 1] - A[:, 1, 0] * b[:, 0]) / d
    if not good.all():
        bad = ~good
        x[bad] = (np.linalg.pinv(A[bad]) @ b[bad, :, None])[..., 0]
    return x

class ClosingGeometry(NamedTuple):
    """ContactModel.closing_geometry: per pair (rows, P) and configuration (columns, N)."""

    sign: np.ndarray      # (P, 1): -1 for a workpiece vertex (it moves), +1 for a fixture
                          #   vertex (the surface moves under it)
    dist: np.ndarray      # (P, N) mm: the segment distance
    h0: np.ndarray        # (P, N): r_hat, the direction in which the distance grows
    h1: np.ndarray
    l0: np.ndarray        # (P, N) mm/rad: J (vertex - p) or J (C - p), the moving point's
    l1: np.ndarray        #   velocity per unit alpha-dot
    line: np.ndarray      # (P, N) mm: the signed distance to the segment's line (= dist
                          #   where the point projects inside the segment)
    n0: np.ndarray        # (P, N): the segment's outward normal
    n1: np.ndarray

    def rows(self, idx) -> "ClosingGeometry":
        """These pairs (rows idx, in that order)."""
        return ClosingGeometry(*(a[idx] for a in self))


def closing_rate(geom: ClosingGeometry, qdot) -> np.ndarray:
    """(P, N): the closing rate r_hat . (moving point's velocity) along qdot (N, 3), the
    sign as ContactModel.closing writes it: -(p' + a' l) . r_hat or (p' + a' l) . r_hat."""
    qdot = np.atleast_2d(np.asarray(qdot, float))
    px, py, ad = qdot[:, 0], qdot[:, 1], qdot[:, 2]
    w0 = px + ad * geom.l0
    w1 = py + ad * geom.l1
    w0 *= geom.sign                                    # -x is x * -1.0, exactly
    w1 *= geom.sign
    w0 *= geom.h0
    w1 *= geom.h1
    w0 += w1
    return w0


def _segment_closing(e0, e1, u0, u1, n0, n1, L):
    """Distance of points e (relative to segment starts; coordinate arrays) to segments
    along u with normal n and length L, the unit vector r_hat along which it grows (n
    while the point projects inside the segment, the distance then the signed h; from the
    nearest end beyond it), and h, the signed distance to the segment's line. Overwrites
    e0 and e1 (the caller's temporaries): the operations of the plain expressions, in
    place, with fewer arrays to allocate."""
    t = e0 * u0
    tmp = e1 * u1
    t += tmp
    t /= L                                             # (e0 u0 + e1 u1) / L
    h = np.multiply(e0, n0)
    h += np.multiply(e1, n1, out=tmp)                  # e0 n0 + e1 n1
    inside = (t >= 0) & (t <= 1)
    np.clip(t, 0.0, 1.0, out=t)
    t *= L
    e0 -= np.multiply(t, u0, out=tmp)                  # r = e - tc L u
    e1 -= np.multiply(t, u1, out=tmp)
    norm = np.multiply(e0, e0, out=t)
    norm += np.multiply(e1, e1, out=tmp)
    np.sqrt(norm, out=norm)
    den = np.maximum(norm, 1e-300, out=tmp)
    e0 /= den
    e1 /= den
    return np.where(inside, h, norm), np.where(inside, n0, e0), np.where(inside, n1, e1), h


def _vertices(body):
    """Convex vertices of a body with their position and the two edge directions (unit)."""
    out = []
    for poly in body.polygons:
        pts = np.array(poly.vertices)
        convex = geometry.convex_flags(pts)
        for i, label in enumerate(poly.vertex_labels):
            if not convex[i]:
                continue  # a reflex corner can only touch a surface along a flush edge
            prev, nxt = pts[i - 1] - pts[i], pts[(i + 1) % len(pts)] - pts[i]
            edges = np.array([prev / np.linalg.norm(prev), nxt / np.linalg.norm(nxt)])
            out.append({"label": label, "p": pts[i], "edges": edges})
    return out


def _surfaces(body):
    out = []
    for poly in body.polygons:
        pts = np.array(poly.vertices)
        normals = geometry.outward_normals(pts)
        for i, label in enumerate(poly.surface_labels):
            a, b = pts[i], pts[(i + 1) % len(pts)]
            length = float(np.linalg.norm(b - a))
            out.append({"label": label, "d": a, "u": (b - a) / length, "n": normals[i],
                        "len": [length]})
    return out


def _pieces(body):
    pieces = []
    for poly in body.polygons:
        pts = np.array(poly.vertices)
        for idx in geometry.convex_decomposition(pts):
            pieces.append(pts[idx])
    return pieces


def evaluate_pairs(model: ContactModel, q, idx):
    """h, t and cone margin of pair idx[k] at configuration q[k] (one pair per row).

    The gathered form of ContactModel.evaluate, for candidates that each constrain their
    own pairs. Returns three arrays of shape (N,).
    """
    q = np.atleast_2d(np.asarray(q, float))
    h, t, cone = np.empty(len(q)), np.empty(len(q)), np.empty(len(q))
    for rows, g in PairGeometry.gathered(model, geometry.rotation(q[:, 2]), q[:, :2], idx):
        h[rows], t[rows], cone[rows] = g.h(), g.t(), g.cone()
    return h, t, cone
