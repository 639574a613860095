"""The contact model of §3: every candidate pair, h(q) of eq. (6), a_i(q) of eq. (10).

A pair is a vertex phi of one body on a surface psi of the other. With q = (x, y, alpha),
p = (x, y), R = R(alpha), J = [[0, -1], [1, 0]] (so dR/dalpha = J R):

  workpiece vertex v (frame b) on fixture surface (d, n in frame a):
      h = (p + R v - d) . n                         a = [n_x, n_y, (J R v) . n]
  fixture vertex w (frame a) on workpiece surface (d, m in frame b):
      h = (w - p - R d) . (R m)                     a = [-(R m)_x, -(R m)_y, (w - p) . (J R m)]

(the alpha-derivative of the second collapses because (J R d).(R m) + (R d).(J R m) = 0).
n and m are outward normals, so h > 0 is separation and h = 0 is contact (eq. 7).

A pair is *active* at q when h = 0, the contact point lies on the closed surface segment,
and the body carrying the vertex lies locally on the outer side of the surface's line (both
edges at the vertex point away from the surface). The last condition decides corner-on-
corner contacts: when vertex b reaches the corner 1 that ends surface 5, the active pairs
are b-5 and the 1-on-face pair of the face about to slide over the corner, as in the
paper's {b-5, 1-e}, not every pair whose h happens to vanish there.
"""
from __future__ import annotations

import numpy as np

from compiler.model import geometry
from compiler.task.records import Pair, Task

_J = np.array([[0.0, -1.0], [1.0, 0.0]])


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
    def evaluate(self, q, which=None):
        """h, a, contact-point fraction t and cone margin for configurations q (N, 3).

        Returns a dict of arrays: h (N, P), a (N, P, 3), t (N, P), cone (N, P).
        `which` restricts to a subset of pair indices (array), in that order.
        """
        q = np.atleast_2d(np.asarray(q, float))
        p, alpha = q[:, :2], q[:, 2]
        R = geometry.rotation(alpha)                                  # (N, 2, 2)
        JR = _J @ R
        iw, jf = self._split(which)
        out = {}
        # workpiece vertex on fixture surface
        v, d, u, n, L = self.w_v[iw], self.w_d[iw], self.w_u[iw], self.w_n[iw], self.w_len[iw]
        Rv = np.einsum("nij,pj->npi", R, v)                           # (N, Pw, 2)
        rel = p[:, None, :] + Rv - d[None]
        h_w = np.einsum("npi,pi->np", rel, n)
        t_w = np.einsum("npi,pi->np", rel, u) / L
        JRv = np.einsum("nij,pj->npi", JR, v)
        a_w = np.concatenate([np.broadcast_to(n, rel.shape), np.einsum("npi,pi->np", JRv, n)[..., None]], -1)
        e = np.einsum("nij,pkj->npki", R, self.w_edges[iw])          # (N, Pw, 2, 2)
        cone_w = np.einsum("npki,pi->npk", e, n).min(-1)
        # fixture vertex on workpiece surface
        w, d, u, m, L = self.f_w[jf], self.f_d[jf], self.f_u[jf], self.f_m[jf], self.f_len[jf]
        Rm = np.einsum("nij,pj->npi", R, m)
        Rd = np.einsum("nij,pj->npi", R, d)
        Ru = np.einsum("nij,pj->npi", R, u)
        wp = w[None] - p[:, None, :]
        rel = wp - Rd
        h_f = np.einsum("npi,npi->np", rel, Rm)
        t_f = np.einsum("npi,npi->np", rel, Ru) / L
        JRm = np.einsum("nij,pj->npi", JR, m)
        a_f = np.concatenate([-Rm, np.einsum("npi,npi->np", wp, JRm)[..., None]], -1)
        cone_f = np.einsum("pki,npi->npk", self.f_edges[jf], Rm).min(-1)
        out["h"] = np.concatenate([h_w, h_f], 1)
        out["a"] = np.concatenate([a_w, a_f], 1)
        out["t"] = np.concatenate([t_w, t_f], 1)
        out["cone"] = np.concatenate([cone_w, cone_f], 1)
        if which is not None:  # restore the caller's order
            inv = self._caller_order(which)
            out = {k: val[:, inv] for k, val in out.items()}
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
        ev = self.evaluate(q, which)
        h, a, t = ev["h"], ev["a"].copy(), ev["t"]
        idx = np.arange(len(self.labels)) if which is None else np.asarray(which)
        out = (t < 0) | (t > 1)
        if not out.any():
            return h, a
        dist = h.copy()
        p, alpha = q[:, :2], q[:, 2]
        R = geometry.rotation(alpha)
        JR = _J @ R
        n_i, k_j = np.nonzero(out)
        pair = idx[k_j]
        tc = np.clip(t[n_i, k_j], 0.0, 1.0)
        w = pair < self.n_w
        if w.any():
            i = pair[w]
            end = self.w_d[i] + tc[w, None] * self.w_len[i, None] * self.w_u[i]
            Rv = np.einsum("nij,nj->ni", R[n_i[w]], self.w_v[i])
            r = p[n_i[w]] + Rv - end
            d = np.linalg.norm(r, axis=1)
            rh = r / np.maximum(d, 1e-300)[:, None]
            JRv = np.einsum("nij,nj->ni", JR[n_i[w]], self.w_v[i])
            dist[n_i[w], k_j[w]] = d
            a[n_i[w], k_j[w]] = np.concatenate([rh, np.einsum("ni,ni->n", rh, JRv)[:, None]], 1)
        f = ~w
        if f.any():
            j = pair[f] - self.n_w
            end_b = self.f_d[j] + tc[f, None] * self.f_len[j, None] * self.f_u[j]
            Re = np.einsum("nij,nj->ni", R[n_i[f]], end_b)
            r = self.f_w[j] - p[n_i[f]] - Re
            d = np.linalg.norm(r, axis=1)
            rh = r / np.maximum(d, 1e-300)[:, None]
            JRe = np.einsum("nij,nj->ni", JR[n_i[f]], end_b)
            dist[n_i[f], k_j[f]] = d
            a[n_i[f], k_j[f]] = np.concatenate([-rh, -np.einsum("ni,ni->n", rh, JRe)[:, None]], 1)
        return dist, a

    def project(self, marking, q, iters: int = 8):
        """Configurations q (N, 3) moved onto the contact manifold of `marking` (every pair's
        h = 0), by Gauss-Newton steps in x and y (alpha kept) for one or two pairs, and
        minimum-norm steps in (x, y, l alpha) for three or more (the state is then a point
        or a curve in q). Used to evaluate a state's command where the state can occur: a
        grid node off the manifold gets the command of the nearest configuration on it."""
        q = np.atleast_2d(np.asarray(q, float)).copy()
        if not marking:
            return q
        idx = [self.index[p] for p in sorted(marking)]
        xy_only = len(idx) <= 2
        scale = np.array([1.0, 1.0, self.task.lever])
        for _ in range(iters):
            ev = self.evaluate(q, idx)
            h, a = ev["h"], ev["a"]                              # (N, k), (N, k, 3)
            if np.abs(h).max() < self.tol_h:
                break
            if xy_only and len(idx) == 1:                         # closed form: a h / |a|^2
                g = a[:, 0, :2]
                q[:, :2] -= g * (h[:, :1] / np.maximum((g * g).sum(1, keepdims=True), 1e-300))
            elif xy_only:
                q[:, :2] -= _solve_2x2(a[..., :2], h)
            else:
                aw = a / scale                                    # in u = W q coordinates
                step = np.linalg.pinv(aw) @ h[..., None]
                q -= step[..., 0] / scale
        return q

    def closing(self, q, qdot, which=None):
        """Segment distance (as segment_gradients) and its closing rate -d(dist)/dt along
        qdot (N, 3; mm/s, mm/s, rad/s), for configurations q (N, 3): (dist, rate), (N, P).

        The same quantity as -segment_gradients(q)[1] . qdot, computed directly from the
        points' velocities (a few times faster: no (N, P, 3) gradient), for the
        approach-speed cap that is evaluated for every pair at every table node.
        """
        q = np.atleast_2d(np.asarray(q, float))
        qdot = np.atleast_2d(np.asarray(qdot, float))
        p, pd, ad = q[:, None, :2], qdot[:, None, :2], qdot[:, 2, None, None]
        R = geometry.rotation(q[:, 2])
        iw, jf = self._split(which)
        # workpiece vertex P on a fixed fixture segment: closing = -r_hat . P'
        v, d, u, n, L = self.w_v[iw], self.w_d[iw], self.w_u[iw], self.w_n[iw], self.w_len[iw]
        Rv = np.einsum("nij,pj->npi", R, v)
        P = p + Rv
        Pd = pd + ad * (Rv @ _J.T)
        dist_w, rate_w = _segment_closing(P - d, u, n, L, -Pd)
        # fixed fixture vertex W on a workpiece segment: closing = r_hat . C', C the body
        # point at the foot of the perpendicular (or the segment's end)
        w, d, u, m, L = self.f_w[jf], self.f_d[jf], self.f_u[jf], self.f_m[jf], self.f_len[jf]
        D = p + np.einsum("nij,pj->npi", R, d)
        U = np.einsum("nij,pj->npi", R, u)
        M = np.einsum("nij,pj->npi", R, m)
        rel = w[None] - D
        s = np.clip(np.einsum("npi,npi->np", rel, U) / L, 0.0, 1.0)
        C = D + (s * L)[..., None] * U
        Cd = pd + ad * ((C - p) @ _J.T)
        dist_f, rate_f = _segment_closing(rel, U, M, L, Cd)
        dist = np.concatenate([dist_w, dist_f], 1)
        rate = np.concatenate([rate_w, rate_f], 1)
        if which is not None:
            inv = self._caller_order(which)
            dist, rate = dist[:, inv], rate[:, inv]
        return dist, rate

    def _caller_order(self, which):
        """Column permutation from (workpiece-vertex pairs, fixture-vertex pairs), the order
        _split evaluates them in, back to the order of `which`."""
        which = np.asarray(which)
        order = np.concatenate([np.flatnonzero(which < self.n_w), np.flatnonzero(which >= self.n_w)])
        inv = np.empty_like(order)
        inv[order] = np.arange(len(order))
        return inv

    def _split(self, which):
        if which is None:
            return slice(None), slice(None)
        which = np.asarray(which)
        return which[which < self.n_w], which[which >= self.n_w] - self.n_w

    def h(self, q, which=None):
        return self.evaluate(q, which)["h"]

    def gradients(self, q, which=None):
        """a_i(q) = dh_i/dq (eq. 10), shape (N, P, 3)."""
        return self.evaluate(q, which)["a"]

    def active(self, q, which=None, tol_h=None):
        """Boolean (N, P): the pair is in contact at q (see the module docstring)."""
        ev = self.evaluate(q, which)
        tol = self.tol_h if tol_h is None else tol_h
        return ((np.abs(ev["h"]) <= tol) & (ev["t"] >= -self.tol_t)
                & (ev["t"] <= 1 + self.tol_t) & (ev["cone"] >= -self.tol_cone))

    def separation(self, q):
        """Signed workpiece-fixture separation (mm): negative is overlap (N,)."""
        return geometry.separation(self.pieces_b, self.pieces_a, q)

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

def _segment_closing(rel, u, n, L, vel):
    """Distance of points rel (relative to segment starts; (N, P, 2)) to segments along u
    with normal n and length L, and the rate vel . r_hat (vel (N, P, 2)): r_hat is n while
    the point projects inside the segment (the signed h), the unit vector from the nearest
    end beyond it."""
    t = (rel * u).sum(-1) / L
    h = (rel * n).sum(-1)
    tc = np.clip(t, 0.0, 1.0)
    r = rel - (tc * L)[..., None] * u
    norm = np.sqrt(np.einsum("npi,npi->np", r, r))
    inside = (t >= 0) & (t <= 1)
    rhat = np.where(inside[..., None], np.broadcast_to(n, r.shape),
                    r / np.maximum(norm, 1e-300)[..., None])
    return np.where(inside, h, norm), np.einsum("npi,npi->np", vel, rhat)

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
    idx = np.asarray(idx)
    p, alpha = q[:, :2], q[:, 2]
    R = geometry.rotation(alpha)
    h = np.empty(len(q))
    t = np.empty(len(q))
    cone = np.empty(len(q))
    w = idx < model.n_w
    if w.any():
        i = idx[w]
        Rw = R[w]
        Rv = np.einsum("nij,nj->ni", Rw, model.w_v[i])
        rel = p[w] + Rv - model.w_d[i]
        h[w] = np.einsum("ni,ni->n", rel, model.w_n[i])
        t[w] = np.einsum("ni,ni->n", rel, model.w_u[i]) / model.w_len[i]
        e = np.einsum("nij,nkj->nki", Rw, model.w_edges[i])
        cone[w] = np.einsum("nki,ni->nk", e, model.w_n[i]).min(-1)
    f = ~w
    if f.any():
        j = idx[f] - model.n_w
        Rf = R[f]
        Rm = np.einsum("nij,nj->ni", Rf, model.f_m[j])
        rel = model.f_w[j] - p[f] - np.einsum("nij,nj->ni", Rf, model.f_d[j])
        h[f] = np.einsum("ni,ni->n", rel, Rm)
        t[f] = np.einsum("ni,ni->n", rel, np.einsum("nij,nj->ni", Rf, model.f_u[j])) / model.f_len[j]
        cone[f] = np.einsum("nki,ni->nk", model.f_edges[j], Rm).min(-1)
    return h, t, cone
