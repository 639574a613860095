"""The independent contact model of tests/test_state_search_differential.py.

It shares nothing with compiler/model/states.py, and not even the contact model's
arithmetic: from the polygons alone it derives the candidate pairs, evaluates h (the
vertex's signed distance to the surface's line), the contact point's fraction t along the
segment and the cone margin, with their gradients; it classifies configurations into
active sets (ambiguous when some pair is within a factor 100 of a tolerance) and measures
overlap (the deepest vertex of one body inside the other, and edges crossing away from
their ends).
"""
from __future__ import annotations

import math

import numpy as np


def rot(c, s, v):
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


class Geometry:
    """Candidate pairs, h / t / cone, their gradients and overlap, from the polygons."""

    def __init__(self, work, fix, region, goal=None):
        """work, fix: [(points (n, 2) mm, vertex labels, surface labels)] per polygon;
        region ((xlo, xhi), (ylo, yhi), (alo, ahi)) in mm and rad."""
        self.wp = [np.array(p[0], float) for p in work]
        self.fx = [np.array(p[0], float) for p in fix]
        self.goal = goal
        scale = max(np.abs(np.concatenate(self.wp + self.fx)).max(), 1e-300)
        self.tol_h, self.tol_overlap = 1e-9 * scale, 1e-8 * scale
        self.tol_t = self.tol_cone = 1e-9
        self.region = np.array(region, float)
        rows = []                   # (label, workpiece vertex?, vertex, e1, e2, start, end)
        for wpv, vb, sb in ((True, work, fix), (False, fix, work)):
            for pts, vlab, _ in vb:
                pts = np.asarray(pts, float)
                n = len(pts)
                for i in range(n):
                    e1, e2 = pts[i - 1] - pts[i], pts[(i + 1) % n] - pts[i]
                    if -e1[0] * e2[1] + e1[1] * e2[0] <= 1e-12:      # reflex or straight
                        continue
                    for spts, _, slab in sb:
                        spts = np.asarray(spts, float)
                        m = len(spts)
                        for j in range(m):
                            rows.append((f"{vlab[i]}-{slab[j]}", wpv, pts[i],
                                         e1 / np.linalg.norm(e1), e2 / np.linalg.norm(e2),
                                         spts[j], spts[(j + 1) % m]))
        self.labels = [r[0] for r in rows]
        self.W = np.array([r[1] for r in rows])
        self.V = np.array([r[2] for r in rows])
        self.E = np.array([[r[3], r[4]] for r in rows])
        self.A = np.array([r[5] for r in rows])
        B = np.array([r[6] for r in rows])
        self.L = np.linalg.norm(B - self.A, axis=1)
        self.U = (B - self.A) / self.L[:, None]
        self.N = np.stack([self.U[:, 1], -self.U[:, 0]], 1)        # outward for CCW
        self.B = B
        self.lever = max(np.linalg.norm(np.concatenate(self.wp), axis=1).max(), 1.0)

    @classmethod
    def from_task(cls, task):
        def polys(body):
            return [(p.vertices, p.vertex_labels, p.surface_labels) for p in body.polygons]
        return cls(polys(task.workpiece), polys(task.fixture), task.region, task.goal_pose)

    @classmethod
    def from_doc(cls, doc):
        """From a task document in mm and degrees (the strategy's)."""
        def polys(body):
            return [([e["at"] for e in p["outline"]], [str(e["vertex"]) for e in p["outline"]],
                     [str(e["surface"]) for e in p["outline"]]) for p in body["polygons"]]
        r = doc["compile"]["region"]
        region = (r["x"], r["y"], [math.radians(a) for a in r["alpha"]])
        g = doc["goal"]["pose"]
        return cls(polys(doc["workpiece"]), polys(doc["fixture"]), region,
                   (g[0], g[1], math.radians(g[2])))

    # h, t, cone (and gradients) of pairs idx at configurations q: q (M, 3), idx (M, k) or (k,)
    def evaluate(self, q, idx, grad=False):
        idx = np.asarray(idx)
        if idx.ndim == 1:
            idx = np.broadcast_to(idx, (len(q), len(idx)))
        c = np.cos(q[:, 2])[:, None]
        s = np.sin(q[:, 2])[:, None]
        p = q[:, None, :2]
        W = self.W[idx][..., None]
        V, A, U, N = self.V[idx], self.A[idx], self.U[idx], self.N[idx]
        E = self.E[idx]
        RV = rot(c, s, V)
        Vw = np.where(W, p + RV, V)
        Aw = np.where(W, A, p + rot(c, s, A))
        Uw = np.where(W, U, rot(c, s, U))
        Nw = np.where(W, N, rot(c, s, N))
        rel = Vw - Aw
        h = (rel * Nw).sum(-1)
        if not grad:
            t = (rel * Uw).sum(-1) / self.L[idx]
            Ew = np.where(W[..., None], np.stack([rot(c, s, E[..., 0, :]),
                                                  rot(c, s, E[..., 1, :])], -2), E)
            cone = np.einsum("...ki,...i->...k", Ew, Nw).min(-1)
            return h, t, cone
        # W: h = (p + R v - d).n; F: h = (w - p - R d).(R m), dh/dalpha = (w - p).(J R m)
        JRV = np.stack([-RV[..., 1], RV[..., 0]], -1)
        JNw = np.stack([-Nw[..., 1], Nw[..., 0]], -1)
        gp = np.where(W, Nw, -Nw)
        ga = np.where(W[..., 0], (JRV * Nw).sum(-1), ((V - p) * JNw).sum(-1))
        return h, np.concatenate([gp, ga[..., None]], -1)

    def classify(self, q):
        """(active (M, P), ambiguous (M,)): the active set of every configuration, and
        whether it is ambiguous: some pair within a factor 100 of a tolerance, or two
        active pairs that are the same constraint to first order (rows of dh/dq in
        (x, y, alpha / l) within 1e-5 of each other, up to sign) away from an angle where
        edges are parallel. The latter is a tangency: near it two contacts hold at once
        only because |h| <= tol_h absorbs an error of order alpha^2 (both legs of the dual
        peg on both hole corners at a tilt of 1e-7 rad), a formation of the tolerance,
        not of the geometry."""
        act = np.zeros((len(q), len(self.labels)), bool)
        amb = np.zeros(len(q), bool)
        par = parallel_angles(self)
        w = np.array([1.0, 1.0, self.lever])
        for lo in range(0, len(q), 2000):
            sl = slice(lo, lo + 2000)
            every = np.arange(len(self.labels))
            h, t, cone = self.evaluate(q[sl], every)
            ah = np.abs(h)
            yes = ((ah <= 0.01 * self.tol_h) & (t >= -0.01 * self.tol_t)
                   & (t <= 1 + 0.01 * self.tol_t) & (cone >= -0.01 * self.tol_cone))
            no = ((ah > 100 * self.tol_h) | (t < -100 * self.tol_t)
                  | (t > 1 + 100 * self.tol_t) | (cone < -100 * self.tol_cone))
            act[sl] = yes
            amb[sl] = (~yes & ~no).any(1)
            multi = np.flatnonzero(yes.sum(1) >= 2)
            if len(multi):
                _, g = self.evaluate(q[sl][multi], every, grad=True)
                g = g / w
                for r, row in zip(multi, g):
                    a = row[yes[r]]
                    d = np.minimum(np.abs(a[:, None] - a[None]).max(-1),
                                   np.abs(a[:, None] + a[None]).max(-1))
                    np.fill_diagonal(d, 1.0)
                    if (d < 1e-5).any() and (not len(par) or
                                             np.abs(par - q[sl][r, 2]).min() > 1e-12):
                        amb[lo + r] = True
        return act, amb

    def overlap(self, q):
        """A measure of overlap (mm; 0 when the bodies only touch) at configurations q:
        the deepest vertex of one body inside a polygon of the other, and for edges that
        cross, the distance of the crossing from the nearest end times the sine between
        them (the depth of that end below the other edge's line)."""
        c = np.cos(q[:, 2])[:, None]
        s = np.sin(q[:, 2])[:, None]
        p = q[:, None, :2]
        wp_world = [p + rot(c, s, P[None]) for P in self.wp]       # (M, n, 2)
        fx_b = [rot(c, -s, P[None] - p) for P in self.fx]          # fixture in frame b
        depth = np.zeros(len(q))
        for pts_set, polys in ((wp_world, self.fx), (fx_b, self.wp)):
            for pts in pts_set:
                for poly in polys:
                    depth = np.maximum(depth, _inside_depth(pts, poly))
        # edge crossings, in the world frame
        fe = [(P, np.roll(P, -1, 0)) for P in self.fx]
        for P in wp_world:
            a0, a1 = P, np.roll(P, -1, 1)
            for b0, b1 in fe:
                depth = np.maximum(depth, _crossing_depth(a0, a1, b0[None], b1[None]))
        return depth


def _inside_depth(pts, poly):
    """Points pts (M, n, 2) inside polygon poly (m, 2): their distance to its boundary
    (0 for points outside), max over the n points: (M,)."""
    a = poly[None, None, :, :]
    b = np.roll(poly, -1, 0)[None, None, :, :]
    x = pts[:, :, None, :]
    # even-odd ray casting to +x
    ya, yb = a[..., 1], b[..., 1]
    cond = (ya > x[..., 1]) != (yb > x[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[..., 0] + (x[..., 1] - ya) * (b[..., 0] - a[..., 0]) / (yb - ya)
    inside = (cond & (x[..., 0] < xc)).sum(-1) % 2 == 1
    d = b - a
    tt = np.clip(((x - a) * d).sum(-1) / (d * d).sum(-1), 0, 1)
    dist = np.linalg.norm(x - (a + tt[..., None] * d), axis=-1).min(-1)
    return np.where(inside, dist, 0.0).max(-1)


def _crossing_depth(a0, a1, b0, b1):
    """Edges a (M, n, 2) against edges b (1, m, 2): for proper crossings, the distance
    from the crossing to the nearest of the four ends times |sin| of the angle; max (M,)."""
    a0, a1 = a0[:, :, None], a1[:, :, None]
    b0, b1 = b0[:, None], b1[:, None]
    r, sv = a1 - a0, b1 - b0
    den = r[..., 0] * sv[..., 1] - r[..., 1] * sv[..., 0]
    d = b0 - a0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (d[..., 0] * sv[..., 1] - d[..., 1] * sv[..., 0]) / den
        u = (d[..., 0] * r[..., 1] - d[..., 1] * r[..., 0]) / den
        lr, ls = np.linalg.norm(r, axis=-1), np.linalg.norm(sv, axis=-1)
        sin = np.abs(den) / np.maximum(lr * ls, 1e-300)
        ok = (np.abs(den) > 1e-300) & (t > 0) & (t < 1) & (u > 0) & (u < 1)
        near = np.minimum(np.minimum(t, 1 - t) * lr, np.minimum(u, 1 - u) * ls)
        val = np.where(ok, near * sin, 0.0)
    return val.reshape(len(val), -1).max(-1)



def parallel_angles(geo):
    """Angles in the region at which an edge of the workpiece is parallel to one of the
    fixture."""
    def dirs(polys):
        out = []
        for P in polys:
            d = np.roll(P, -1, 0) - P
            out.extend(np.arctan2(d[:, 1], d[:, 0]))
        return np.array(out)
    aw, af = dirs(geo.wp), dirs(geo.fx)
    a = (af[:, None] - aw[None, :]).ravel()
    alo, ahi = geo.region[2]
    k = np.arange(-4, 5) * np.pi
    a = (a[:, None] + k[None]).ravel()
    return np.unique(np.round(a[(a >= alo) & (a <= ahi)], 12))
