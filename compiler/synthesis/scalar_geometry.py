"""A contact model's pairs as Python floats, for one configuration at a time: the scalar
geometry every single-instance path shares (compiler/synthesis/scalar.py's pipeline, the
online sources, the executor's regain move and preload rule, the calibration estimator,
the C export). Geometry.evaluate and .segment are ContactModel.evaluate and
.segment_gradients for one pair, the same products in the same order; the per-control
row plans and the per-marking cap groups are built once and cached here.
"""
from __future__ import annotations

import math
import weakref


from compiler.synthesis.controls import ENABLING
from compiler.synthesis.impact import impedance
from compiler.synthesis.keep import keeping_contacts, kept_pairs

_CACHE_MAX = 4096            # per-control plans kept per model (synthesize's callers make
                             # new DiscreteControl objects; the online source reuses its own)


class Geometry:
    """A ContactModel's pairs as Python floats, and the plans built from them (per control:
    the rows; per marking and pair set: the speed cap's groups)."""

    def __init__(self, model):
        self.n_w = model.n_w
        self.index = model.index
        self.labels = list(model.labels)
        self.alpha_goal = float(model.task.goal_pose[2])
        self.pairs = []
        for i in range(len(self.labels)):
            if i < model.n_w:      # workpiece vertex v on fixture surface (d, u, n, L)
                self.pairs.append((True, *model.w_v[i].tolist(), *model.w_d[i].tolist(),
                                   *model.w_u[i].tolist(), *model.w_n[i].tolist(),
                                   float(model.w_len[i])))
            else:                  # fixture vertex w on workpiece surface (d, u, m, L)
                j = i - model.n_w
                self.pairs.append((False, *model.f_w[j].tolist(), *model.f_d[j].tolist(),
                                   *model.f_u[j].tolist(), *model.f_m[j].tolist(),
                                   float(model.f_len[j])))
        self.tol_h = float(model.tol_h)
        self.lever = float(model.task.lever)
        self.impedance = impedance(model.task) if model.task.force_bound else None
        self.mu = float(model.task.friction)      # for the wedge test (approach._wedge_cap)
        self._plans: dict = {}
        self._caps: dict = {}
        self._sorted: dict = {}

    def sorted_pairs(self, marking):
        """The pair indices of a marking in sorted-label order (ContactModel.project's)."""
        idx = self._sorted.get(marking)
        if idx is None:
            idx = self._sorted[marking] = [self.index[p] for p in sorted(marking)]
        return idx

    # --- one pair at one configuration (c, s) = (cos alpha, sin alpha), p = (x, y) ----
    def evaluate(self, i, c, s, x, y):
        """(h, a, t) of pair i: ContactModel.evaluate's h, a (3-tuple) and t."""
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = self.pairs[i]
        if w:
            r0, r1 = x + (c * v0 - s * v1), y + (s * v0 + c * v1)
            e0, e1 = r0 - d0, r1 - d1
            a2 = (-s * v0 - c * v1) * n0 + (c * v0 - s * v1) * n1
            return e0 * n0 + e1 * n1, (n0, n1, a2), (e0 * u0 + e1 * u1) / L
        m0, m1 = n0, n1             # fixture vertex w = v, workpiece surface normal m
        N0, N1 = c * m0 - s * m1, s * m0 + c * m1
        U0, U1 = c * u0 - s * u1, s * u0 + c * u1
        V0, V1 = v0 - x, v1 - y
        e0, e1 = V0 - (c * d0 - s * d1), V1 - (s * d0 + c * d1)
        a2 = V0 * (-s * m0 - c * m1) + V1 * (c * m0 - s * m1)
        return e0 * N0 + e1 * N1, (-N0, -N1, a2), (e0 * U0 + e1 * U1) / L

    def segment(self, i, c, s, x, y):
        """(dist, grad): ContactModel.segment_gradients of pair i."""
        h, a, t = self.evaluate(i, c, s, x, y)
        if 0.0 <= t <= 1.0:
            return h, a
        tc = 0.0 if t < 0.0 else 1.0
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = self.pairs[i]
        E0, E1 = d0 + tc * L * u0, d1 + tc * L * u1          # the end, its body's frame
        if w:
            Rv0, Rv1 = c * v0 - s * v1, s * v0 + c * v1
            r0, r1 = (x + Rv0) - E0, (y + Rv1) - E1
            dist = math.sqrt(r0 * r0 + r1 * r1)
            den = max(dist, 1e-300)
            h0, h1 = r0 / den, r1 / den
            return dist, (h0, h1, h0 * -Rv1 + h1 * Rv0)
        r0, r1 = (v0 - x) - (c * E0 - s * E1), (v1 - y) - (s * E0 + c * E1)
        dist = math.sqrt(r0 * r0 + r1 * r1)
        den = max(dist, 1e-300)
        h0, h1 = r0 / den, r1 / den
        return dist, (-h0, -h1, -(h0 * (-s * E0 - c * E1) + h1 * (c * E0 - s * E1)))

    def closing(self, i, c, s, x, y, qd):
        """(dist, rate): ContactModel.closing of pair i along qdot qd (3-tuple)."""
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = self.pairs[i]
        px, py, ad = qd
        if w:
            Rv0, Rv1 = c * v0 - s * v1, s * v0 + c * v1
            return _segment_closing((x + Rv0) - d0, (y + Rv1) - d1, u0, u1, n0, n1, L,
                                    -(px + ad * -Rv1), -(py + ad * Rv0))
        U0, U1 = c * u0 - s * u1, s * u0 + c * u1
        N0, N1 = c * n0 - s * n1, s * n0 + c * n1
        D0, D1 = x + (c * d0 - s * d1), y + (s * d0 + c * d1)
        e0, e1 = v0 - D0, v1 - D1
        f = (e0 * U0 + e1 * U1) / L
        f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
        C0, C1 = D0 + f * L * U0, D1 + f * L * U1
        return _segment_closing(e0, e1, U0, U1, N0, N1, L,
                                px + ad * -(C1 - y), py + ad * (C0 - x))

    # --- plans ------------------------------------------------------------------------
    def plan(self, control, recoverable):
        """The per-control constants of rows_one (cached by the control object)."""
        key = id(control)
        hit = self._plans.get(key)
        if hit is None or hit[0] is not control:
            if len(self._plans) >= _CACHE_MAX:
                self._plans.clear()
            hit = self._plans[key] = (control, _Plan(self, control), {})
        nonrec = hit[2].get(recoverable)
        if nonrec is None:
            kc = hit[1].kc
            nonrec = hit[2][recoverable] = [r.kind != ENABLING and r.target not in recoverable
                                            for r in kc.rows]
        return hit[1], nonrec

    def cap_plan(self, marking, pairs):
        key = (marking, None if pairs is None else tuple(pairs))
        hit = self._caps.get(key)
        if hit is None:
            allowed = set(self.labels if pairs is None else pairs)
            apart = [k for k, lab in enumerate(self.labels)
                     if lab not in marking and lab in allowed]
            hit = self._caps[key] = _cap_groups(self, apart)
        return hit


def _segment_closing(e0, e1, u0, u1, n0, n1, L, w0, w1):
    """contact._segment_closing for one point: (dist, rate) of the point e (relative to
    the segment's start) along velocity w."""
    t = (e0 * u0 + e1 * u1) / L
    if 0.0 <= t <= 1.0:
        return e0 * n0 + e1 * n1, w0 * n0 + w1 * n1
    tc = (0.0 if t < 0.0 else 1.0) * L
    r0, r1 = e0 - tc * u0, e1 - tc * u1
    norm = math.sqrt(r0 * r0 + r1 * r1)
    den = max(norm, 1e-300)
    return norm, w0 * (r0 / den) + w1 * (r1 / den)


_GEOMETRY: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


_LAST: list = [None, None]   # (model, its Geometry): the online loop's one model, no lookup


def geometry(model) -> Geometry:
    """The scalar Geometry of a ContactModel (built once per model)."""
    if _LAST[0] is model:
        return _LAST[1]
    g = _GEOMETRY.get(model)
    if g is None:
        g = _GEOMETRY[model] = Geometry(model)
    _LAST[0], _LAST[1] = model, g
    return g


class _Plan:
    """One control's rows for the scalar pipeline: the kept-contact control kc, its rows'
    pair indices, signs and apartness, the kept pairs, the guard's gain rows."""

    def __init__(self, geom, control):
        self.control = control
        self.kc = kc = keeping_contacts(control)
        self.idx = [geom.index[r.pair] for r in kc.rows]
        self.signs = [float(r.sign) for r in kc.rows]
        self.apart = [r.pair not in kc.marking for r in kc.rows]
        self.kept = [geom.index[p] for p in kept_pairs(control)]
        self.ne = ne = kc.n_enabling
        self.gains = [k for k, r in enumerate(kc.rows) if k >= ne and r.delta > 0]
        self.loss0 = kc.rows[0].delta < 0
        self.names = [r.transition for r in kc.rows]


def _cap_groups(geom, apart):
    """The cap's pairs grouped: workpiece vertices (each rotated once) with their fixture
    surfaces, workpiece surfaces (each rotated once) with their fixture vertices."""
    by_v, by_s = {}, {}
    for i in apart:
        w, v0, v1, d0, d1, u0, u1, n0, n1, L = geom.pairs[i]
        if w:
            by_v.setdefault((v0, v1), []).append((d0, d1, u0, u1, n0, n1, L, i))
        else:
            by_s.setdefault((d0, d1, u0, u1, n0, n1, L), []).append((v0, v1, i))
    return (tuple((v, tuple(s)) for v, s in by_v.items()),
            tuple((s, tuple(v)) for s, v in by_s.items()))
