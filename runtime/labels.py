"""Labelling one contact point of a pymunk arbiter as a contact pair, and the geometric truth.

A mixin of runtime/world.py's World: the methods read the world's per-substep state (the
vertex tables of each convex piece, the surface memo, the contact model) as attributes, so
splitting them out costs nothing in the hottest loop of a run (see world.py's docstring for
the rule: a point coincides with a vertex; the surface is the labelled edge whose outward
normal matches the contact normal; a corner on a corner asks the geometry).
"""
from __future__ import annotations

import math

import numpy as np

from compiler.model.contact import ContactModel


class ArbiterLabels:
    """World's labelling of contact points (needs: _vtol, _labels, _memo, _cos, settings,
    model, q)."""

    def _label_point(self, wp, fp, pa, pb, nx, ny, c, s, px, py):
        """Labels for one contact point between workpiece piece wp and fixture piece fp;
        pa on the workpiece, pb on the fixture, normal (nx, ny) from the workpiece."""
        tol = self._vtol
        wv = fv = None
        # workpiece vertex? (pa, in frame b)
        dx, dy = pa[0] - px, pa[1] - py
        bx, by = c * dx + s * dy, -s * dx + c * dy
        for lab, vx, vy in wp[0]:
            if abs(vx - bx) <= tol and abs(vy - by) <= tol:
                wv = lab
                break
        for lab, vx, vy in fp[0]:
            if abs(vx - pb[0]) <= tol and abs(vy - pb[1]) <= tol:
                fv = lab
                break
        if wv is not None and fv is not None:          # corner on corner: ask the geometry
            return self._corner_labels(wv, fv)
        out = []
        if wv is not None:   # on a fixture surface whose outward normal is -n
            lab = self._surface(fp[1], pa[0], pa[1], -nx, -ny)
            if lab is not None and f"{wv}-{lab}" in self._labels:
                out.append(f"{wv}-{lab}")
        elif fv is not None:  # on a workpiece surface whose outward normal is +n (in frame b)
            mx, my = c * nx + s * ny, -s * nx + c * ny
            qx, qy = pb[0] - px, pb[1] - py
            lab = self._surface(wp[1], c * qx + s * qy, -s * qx + c * qy, mx, my)
            if lab is not None and f"{fv}-{lab}" in self._labels:
                out.append(f"{fv}-{lab}")
        return out

    def _surface(self, surfs, x, y, nx, ny):
        """The labelled edge of a piece with outward normal (nx, ny) through (x, y). A convex
        piece has one edge per normal direction, so the match is memoised on the normal."""
        key = (id(surfs), nx, ny)
        cands = self._memo.get(key)
        if cands is None:
            cands = [e for e in surfs if e[5] * nx + e[6] * ny >= self._cos]
            if len(self._memo) > 50000:
                self._memo.clear()
            self._memo[key] = cands
        if len(cands) == 1:
            return cands[0][0]
        best, bd = None, self.settings.merge + 0.05
        for lab, ax, ay, bx, by, sx, sy in cands:
            ux, uy = bx - ax, by - ay
            L2 = ux * ux + uy * uy
            t = ((x - ax) * ux + (y - ay) * uy) / L2
            t = min(1.0, max(0.0, t))
            d = math.hypot(ax + t * ux - x, ay + t * uy - y)
            if d < bd:
                best, bd = lab, d
        return best

    def _corner_labels(self, wv, fv):
        cands = [lab for lab in self.model.labels
                 if lab.split("-", 1)[0] in (wv, fv)]
        idx = [self.model.index[lab] for lab in cands]
        st = self.settings
        act = _loose_active(self.model, self.q, st.truth_tol, idx, st.truth_gap)
        return [lab for lab, a in zip(cands, act) if a]


CONE_SLACK = 1e-3     # cone margin always accepted (a vertex exactly on its cone's edge)
CONE_DIP = 0.1        # cone margins down to -CONE_DIP (an edge dipping ~6 deg into the
#                       surface) count when the bodies overlap by no more than tol_h: see below


def _loose_active(model: ContactModel, q, tol_h, idx=None, gap=None):
    """ContactModel.active with tolerances sized for a simulation: -tol_h <= h <= gap (mm).

    The cone test is held to the same overlap: a vertex whose edge dips into the surface by
    a margin c overlaps it along that edge by c times the edge's run over the surface. In a
    flush contact (the single peg's side against the hole's wall between the corner and the
    wall's top) that run is short, and a tilt of 0.06 deg (c = -1.05e-3) overlaps by 2 um,
    inside tol_h. Such a vertex is in contact as much as its h says: it counts when the
    bodies' deepest overlap (ContactModel.separation) is within tol_h."""
    gap = tol_h if gap is None else gap
    q = np.asarray(q, float)
    ev = model.evaluate(q[None], None if idx is None else np.asarray(idx))
    h, t, cone = ev.h[0], ev.t[0], ev.cone[0]
    lengths = np.concatenate([model.w_len, model.f_len])
    L = lengths if idx is None else lengths[np.asarray(idx)]
    tt = tol_h / L
    near = (h >= -tol_h) & (h <= gap) & (t >= -tt) & (t <= 1 + tt)
    act = near & (cone >= -CONE_SLACK)
    dipping = near & ~act & (cone >= -CONE_DIP)
    if dipping.any() and float(model.separation(q[None])[0]) >= -tol_h:
        act |= dipping
    return act


def truth_marking(model: ContactModel, q, tol_h: float, gap: float | None = None) -> frozenset:
    act = _loose_active(model, q, tol_h, None, gap)
    return frozenset(model.labels[i] for i in np.flatnonzero(act))
