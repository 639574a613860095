"""Differential test of the state search (issue 13): an independent dense sampler against
compiler/model/states.py on random planar tasks.

The tasks are peg-in-hole-like layouts drawn by hypothesis: a peg (convex, with random
chamfers, or concave with a wider head, sometimes with a second, separate polygon) and a
fixture (a plate, or a block with a hole: random clearance per side down to 0.02 mm, a
counterbore step, mouth chamfers, sometimes a separate floating obstacle), written as task
YAML and read by the loader.

The sampler shares nothing with states.py, and not even the contact model's arithmetic: it
derives the candidate pairs from the polygons, evaluates h (the vertex's signed distance to
the surface's line), the contact point's fraction t along the segment and the cone margin
itself, and measures overlap itself (the deepest vertex of one body inside the other, and
edges crossing away from their ends). For every candidate set of up to three pairs that
distance bounds do not rule out, it solves h_k(q) = 0 by Gauss-Newton (minimum-norm steps in
x, y, l alpha) from random starts in the compile region; one-pair formations are sampled
directly (a vertex at a random point of a surface, at a random angle). Angles are drawn
uniformly and, as often, a log-uniform hair (1e-7 .. 0.1 rad) from an angle where an edge
of one body is parallel to an edge of the other (tight fits live there). Every solution in
the region, free of overlap, whose classification is unambiguous (no pair within a factor
100 of a tolerance) gives a formation: the set of ALL its active pairs. Each must be one of
deca's markings; a miss is reported with the configuration as the counterexample.
"""
from __future__ import annotations

import math
from itertools import count

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from compiler.model.analysis import analyse
from compiler.task.load import load_task, parse_task

# --- random tasks -------------------------------------------------------------------------


def _letters():
    for n in count():
        s, k = "", n
        while True:
            s = chr(97 + k % 26) + s
            k = k // 26 - 1
            if k < 0:
                break
        if s not in ("y", "n", "no", "on", "off", "yes"):
            yield s


def _outline(pts, vlab, slab):
    return {"outline": [{"vertex": next(vlab), "at": [float(x), float(y)],
                         "surface": next(slab)} for x, y in pts]}


@st.composite
def tasks(draw):
    """A task file's text, and a description for the failure message (y up, mm, deg)."""
    f = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))  # noqa: E731
    w = round(f(4.0, 16.0), 3)                      # peg width
    H = round(f(8.0, 30.0), 3)                      # peg (shaft) length; frame b at its bottom middle
    plate = draw(st.integers(0, 5)) == 0            # a flat plate instead of a hole
    cl = draw(st.sampled_from([0.02, 0.03, 0.05, 0.1, 0.25, 0.6, 1.5]))   # clearance per side
    cr = draw(st.sampled_from([0.02, 0.03, 0.05, 0.1, 0.25, 0.6, 1.5]))
    depth = round(f(3.0, 25.0), 3)
    ch_l = draw(st.sampled_from([0.0, 0.0, round(f(0.1, 1.5), 3)]))  # peg chamfers
    ch_r = draw(st.sampled_from([0.0, 0.0, round(f(0.1, 1.5), 3)]))
    head = draw(st.integers(0, 3)) == 0             # concave peg: a wider head on the shaft
    tab = draw(st.integers(0, 5)) == 0              # a second, separate workpiece polygon
    mouth = draw(st.sampled_from([0.0, 0.0, round(f(0.2, 2.0), 3)]))  # mouth chamfer
    step = draw(st.sampled_from([None, None, (round(f(0.3, 3.0), 3), round(f(0.3, 0.6), 3))]))
    obstacle = draw(st.integers(0, 4)) == 0         # a floating fixture polygon
    alo = -round(f(2.0, 25.0), 2)
    ahi = round(f(2.0, 25.0), 2)
    seat = draw(st.sampled_from(["middle", "left", "right"]))
    start_contact = draw(st.booleans())
    xs = round(f(-3.0, 3.0), 3)                     # the initial pose's x offset
    if head and (plate or abs(H - depth) < 0.5):
        head = False
    hw = w / 2 + max(cl, cr) + mouth + (step[0] if step else 0) + round(f(0.5, 3.0), 3)
    hh = round(f(1.0, 4.0), 3)

    wl = wn = _letters()            # vertices and surfaces share one set of labels
    # workpiece outline (CCW in x-y, y up): bottom, right side, top, left side
    bottom = []
    bottom += [(-w / 2, ch_l), (-w / 2 + ch_l, 0.0)] if ch_l else [(-w / 2, 0.0)]
    bottom += [(w / 2 - ch_r, 0.0), (w / 2, ch_r)] if ch_r else [(w / 2, 0.0)]
    if head:
        top = [(w / 2, H), (hw, H), (hw, H + hh), (-hw, H + hh), (-hw, H), (-w / 2, H)]
    else:
        top = [(w / 2, H), (-w / 2, H)]
    polys = [_outline(bottom + top, wl, wn)]
    if tab:
        y0 = H + (hh if head else 0) + 1.0
        polys.append(_outline([(-1.5, y0), (1.5, y0), (0.0, y0 + 2.0)], wl, wn))
    work = {"mass": 0.1, "polygons": polys}

    fl = fn = (str(i) for i in count(1))
    big = 40.0
    if plate:
        fpts = [(-big, -10.0), (big, -10.0), (big, 0.0), (-big, 0.0)]
        floor = 0.0
    else:
        L, R = -w / 2 - cl, w / 2 + cr                # the hole's bottom section
        floor = -depth
        right = [(R, floor)]
        if step:
            sw, sd = step
            sd = min(sd * depth, depth - 0.5)
            right += [(R, -sd), (R + sw, -sd)]
            Lt, Rt = L - sw, R + sw
        else:
            Lt, Rt = L, R
        if mouth:
            right += [(Rt, -mouth * 0.5), (Rt + mouth, 0.0)]
        else:
            right += [(Rt, 0.0)]
        left = [(Lt - mouth, 0.0), (Lt, -mouth * 0.5)] if mouth else [(Lt, 0.0)]
        if step:
            left += [(L - step[0], -sd), (L, -sd)]
        left += [(L, floor)]
        # CCW: along the bottom, up the right outer side, left along the top to the hole,
        # down its right wall (right[::-1]), across the floor, up its left wall
        # (left[::-1]), left along the top
        fpts = ([(-big, floor - 10.0), (big, floor - 10.0), (big, 0.0)] + right[::-1]
                + left[::-1] + [(-big, 0.0)])
    fpolys = [_outline(fpts, fl, fn)]
    if obstacle:
        ox = (w / 2 + max(cl, cr) + 6.0) * (1 if xs >= 0 else -1)
        fpolys.append(_outline([(ox - 1.0, 6.0), (ox + 1.0, 6.0), (ox + 1.0, 8.0),
                                (ox - 1.0, 8.0)], fl, fn))
    fixture = {"polygons": fpolys}

    # goal: seated (shaft on the floor, or the head on the top surface)
    if plate:
        gx = xs
    else:
        gx = {"middle": (cr - cl) / 2, "left": -cl, "right": cr}[seat]
    if head and H < depth:
        gy = -H                    # the shaft is shorter than the hole: the head rests on top
    else:
        gy = floor                 # the shaft on the floor (the plate's top for a plate)
    gy = float(gy)
    goal = [float(gx), gy, 0.0]
    # initial: tilted above the opening, free or resting on its lowest corner
    a0 = round(f(0.5, min(ahi, 10.0)), 2)
    init = [xs, 3.0, a0]
    verts = np.array([v["at"] for p in polys for v in p["outline"]])
    ca, sa = math.cos(math.radians(a0)), math.sin(math.radians(a0))
    rot = verts @ np.array([[ca, sa], [-sa, ca]])
    low = int(np.argmin(rot[:, 1]))
    if start_contact and not plate:
        # the lowest corner on the top surface right of the opening
        edge = Rt + mouth
        xc = edge + 0.5 + round(f(0.0, 2.0), 3)
        init = [float(xc - rot[low, 0]), float(-rot[low, 1]), a0]
    y_top = max(init[1], 2.0) + round(f(0.5, 4.0), 3)
    x_half = max(abs(init[0]), abs(gx)) + round(f(1.0, 4.0), 3)
    y_lo = min(gy, init[1]) - round(f(0.2, 2.0), 3)
    doc = {
        "deca_task": 1, "name": "random", "units": {"length": "mm", "angle": "deg"},
        "workpiece": work, "fixture": fixture,
        "contact": {"friction": 0.2, "damage_force": 50},
        "initial": {"pose": init, "uncertainty": [0.1, 0.1, 1.0]},
        "goal": {"marking": [], "pose": goal, "tolerance": [0.01, 0.01, 0.5]},
        "compile": {"region": {"x": [-x_half, x_half], "y": [y_lo, y_top],
                               "alpha": [alo, ahi]}, "grid": [4, 4, 4]},
    }
    seed = draw(st.integers(0, 2 ** 31 - 1))
    return doc, seed


def _load(doc):
    """(task, text) with the goal marking filled in by the independent classifier, or
    (None, reason) when the loader refuses the layout (an overlap at a pose)."""
    from compiler.task.load import TaskError
    geo = Geometry.from_doc(doc)
    act, amb = geo.classify(np.array([geo.goal]))
    if amb[0]:
        return None, "ambiguous goal"
    doc = dict(doc, goal=dict(doc["goal"], marking=[geo.labels[i]
                                                    for i in np.flatnonzero(act[0])]))
    text = yaml.safe_dump(doc, sort_keys=False)
    try:
        return parse_task(text, "random.yaml"), text
    except TaskError as exc:
        if "overlaps" in str(exc):
            return None, str(exc)
        raise


# --- the independent model ----------------------------------------------------------------


def _rot(c, s, v):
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
        RV = _rot(c, s, V)
        Vw = np.where(W, p + RV, V)
        Aw = np.where(W, A, p + _rot(c, s, A))
        Uw = np.where(W, U, _rot(c, s, U))
        Nw = np.where(W, N, _rot(c, s, N))
        rel = Vw - Aw
        h = (rel * Nw).sum(-1)
        if not grad:
            t = (rel * Uw).sum(-1) / self.L[idx]
            Ew = np.where(W[..., None], np.stack([_rot(c, s, E[..., 0, :]),
                                                  _rot(c, s, E[..., 1, :])], -2), E)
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
        par = _parallel_angles(self)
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
        wp_world = [p + _rot(c, s, P[None]) for P in self.wp]       # (M, n, 2)
        fx_b = [_rot(c, -s, P[None] - p) for P in self.fx]          # fixture in frame b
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


# --- the sampler --------------------------------------------------------------------------


def _parallel_angles(geo):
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
    special = _parallel_angles(geo)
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
    pw = pt - _rot(c, s, geo.V[idx])                      # p + R v = surface point
    pf = geo.V[idx] - _rot(c, s, pt)                      # w = p + R x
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


# --- the tests ----------------------------------------------------------------------------


def _check(task, seed, text=""):
    an = analyse(task)
    geo = Geometry.from_task(task)
    assert set(geo.labels) == set(an.model.labels)
    markings = set(an.space.markings)
    # the initial and goal markings, at their poses
    for name, pose in (("initial", task.initial_pose), ("goal", task.goal_pose)):
        act, amb = geo.classify(np.array([pose]))
        m = frozenset(geo.labels[i] for i in np.flatnonzero(act[0]))
        assert amb[0] or m in markings, f"{name} marking {sorted(m)} at {pose} not found"
    assert an.initial in markings and task.goal_marking in markings
    found, stats = sample_formations(geo, np.random.default_rng(seed))
    missed = {m: q for m, q in found.items() if m not in markings}
    if missed:
        import os
        if os.environ.get("DECA_DIFF_DUMP"):
            with open(os.environ["DECA_DIFF_DUMP"], "w") as fh:
                fh.write(text)
        lines = [f"{sorted(m)} at q = ({q[0]!r}, {q[1]!r}, {q[2]!r}) "
                 f"[{math.degrees(q[2]):.6f} deg]" for m, q in sorted(
                     missed.items(), key=lambda mq: (len(mq[0]), sorted(mq[0])))]
        raise AssertionError(f"{len(missed)} formations the state search missed "
                             f"({len(found)} sampled, {len(markings)} found; {stats}):\n  "
                             + "\n  ".join(lines) + f"\ntask:\n{text}")
    return found, markings, stats


@settings(max_examples=10, deadline=None, derandomize=True, database=None,
          phases=[Phase.explicit, Phase.generate],   # no shrinking: the message has the task
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(tasks())
def test_every_sampled_formation_is_a_marking(example):
    from hypothesis import assume
    doc, seed = example
    task, text = _load(doc)
    assume(task is not None)
    _check(task, seed, text)


@pytest.mark.parametrize("name", ["tight_peg", "single_peg"])
def test_bundled_tasks(name):
    from pathlib import Path
    task = load_task(Path(__file__).resolve().parents[1] / "tasks" / f"{name}.yaml")
    _check(task, 1)
