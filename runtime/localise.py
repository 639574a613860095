"""Localisation from contact events: the calibration offset estimated from the contact state.

The robot believes the part is at q_bel; the fixture is really off by e (runtime/
calibration.py), so the part's configuration relative to the fixture is q = e^-1 o q_bel.
Every recognised contact state is a measurement of e:

  in contact    each pair p of the marking is touching: h_p(e^-1 o q_bel) = 0 (eq. 6-7),
                one scalar equation in e per pair and sample;
  apart         no pair outside the marking penetrates: h_p(e^-1 o q_bel) >= 0. An
                expected contact that has not happened yet moves the estimate, so that the
                pair is just about to touch -- the table looked up at the corrected q keeps
                commanding toward it: the search, bounded by the box the task states.

Estimator: an extended Kalman filter on e, with
  prior      e ~ N(0, diag(box^2 / 3)) -- the uniform box's variance; a bound (below)
             stops at the box (the task's statement that e lies within it), a contact's
             equation at EQUALITY_ROOM times it;
  equality   per pair p in the marking (from SETTLE s after it entered it), the linearised
             measurement 0 = h_p + H_p de with
             H_p = a_p(q) dq/de (a_p of eq. 10, dq/de of the inverse map), noise
             CONTACT_SIGMA (the simulator's overlap and the wrist's yield), taken again
             only after the part moved RESAMPLE mm along the manifold (repeated samples of
             one configuration are one measurement, not many);
  gating     a pair whose residual lies beyond GATE standard deviations of its predicted
             one is a misreading (the wrench monitor's, at 0.5 N noise), and is rejected;
             REJECTS_TO_INFLATE rejections in a row of one pair mean the estimate is the
             wrong one: the covariance is inflated by a quarter of the prior;
  inequality a pair outside the marking that the estimate puts more than PENETRATION mm
             behind its surface (within the segment, and no deeper than the box allows)
             is projected back onto it with the same gain, the covariance unchanged
             (a truncation tells less than an equation);
  slid off   a pair lost while its vertex slid toward its surface's end puts the vertex
             at that end (a bound as above, gated): the edge came sooner than estimated;
  drift      DRIFT mm per sqrt(s) of process noise, so that old measurements fade.
Why this estimator: it is scalar arithmetic over the pairs (a few us a decision, no numpy),
it uses exactly the contact model the tables were compiled from, and its covariance gives
the approach-speed cap a margin (margin()) and the wrench monitor a plausibility slack.
A particle filter over e would represent several hypotheses but costs a numpy evaluation
of every pair for every particle at every decision.

Everything in the corrected frame (the fixture's as estimated) is what the tables index.
"""
from __future__ import annotations

from math import copysign, cos, inf, sin, sqrt

from .calibration import invert, rotate

CONTACT_SIGMA = 0.05     # mm: a recognised contact's pair distance, one sigma
RESAMPLE = 0.3           # mm (u-space) of motion before a kept pair is measured again
GATE = 3.0               # sigmas: a residual beyond it is a misreading
REJECTS_TO_INFLATE = 10  # rejections in a row of one pair before the covariance is inflated
PENETRATION = 0.05       # mm behind a surface (the estimate's) that 'apart' contradicts
DRIFT = 0.1              # mm / sqrt(s): process noise of the offset (and mm / lever in angle)
EQUALITY_ROOM = 2.0      # x the box: how far a contact's equation may move the estimate
SETTLE = 0.004           # s a pair is in the marking before it is measured: longer than the
#                         wrench monitor's period (300 Hz), so one misread sample is not one
END_SLACK = 0.2         # mm: a kept pair's vertex this far past its surface's end is measured
MARGIN_SIGMAS = 2.0      # sigmas of the along-motion uncertainty the approach cap allows for


def _inside(x, y, poly) -> bool:
    """The point strictly inside the polygon (crossing number; either orientation)."""
    inside = False
    n = len(poly)
    for k in range(n):
        x0, y0 = poly[k]
        x1, y1 = poly[(k + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def _boundary_distance(x, y, poly) -> float:
    n, best = len(poly), float("inf")
    for k in range(n):
        x0, y0 = poly[k]
        ux, uy = poly[(k + 1) % n][0] - x0, poly[(k + 1) % n][1] - y0
        L2 = ux * ux + uy * uy
        t = 0.0 if L2 == 0.0 else min(max(((x - x0) * ux + (y - y0) * uy) / L2, 0.0), 1.0)
        dx, dy = x - x0 - t * ux, y - y0 - t * uy
        best = min(best, sqrt(dx * dx + dy * dy))
    return best


def _mat_vec(P, v):
    return [P[0][0] * v[0] + P[0][1] * v[1] + P[0][2] * v[2],
            P[1][0] * v[0] + P[1][1] * v[1] + P[1][2] * v[2],
            P[2][0] * v[0] + P[2][1] * v[1] + P[2][2] * v[2]]


class Localiser:
    """The extended Kalman filter of the module docstring, in plain floats."""

    def __init__(self, geom, box, pairs, lever: float, fixture=(), workpiece=()):
        self.geom = geom                          # compiler.synthesis.scalar.Geometry
        self._fixture = [tuple(map(tuple, poly)) for poly in fixture]      # frame a, mm
        self._workpiece = [tuple(map(tuple, poly)) for poly in workpiece]  # frame b, mm
        self.box = tuple(float(b) for b in box)   # half-widths (mm, mm, rad)
        self.lever = float(lever)
        self._pairs = [geom.index[p] for p in pairs if p in geom.index]
        self._depth = sqrt(self.box[0] ** 2 + self.box[1] ** 2) + 1.0   # mm
        # no drift where the box is zero: that coordinate is known (a rotation-only box)
        self._drift = tuple(0.0 if b == 0.0 else d for b, d in
                            zip(self.box, (DRIFT ** 2, DRIFT ** 2, (DRIFT / self.lever) ** 2)))
        self.reset()

    def reset(self):
        self.e = [0.0, 0.0, 0.0]
        self.P = [[b * b / 3.0 if i == j else 0.0 for j, b in enumerate(self.box)]
                  for i in range(3)]
        self._t = None
        self._last = {}                 # pair -> q_bel where it was last measured
        self._rejects = {}              # pair -> rejections in a row
        self._skip = {}                 # pair -> (q where evaluated, room, radius)
        self._all_clear = None          # (marking, q, least slack, radius) of the last pass
        self._since = {}                # pair -> s when it entered the marking
        self._prev = None               # (marking, q_bel) of the previous update
        self._order = {}                # marking -> its pairs sorted
        self._vertices = {}             # marking -> the vertices of its pairs
        self.events = {"localise_update": 0, "localise_reject": 0, "localise_search": 0,
                       "localise_inflate": 0, "localise_slid_off": 0}

    # --- the map, with the estimate ------------------------------------------------------
    def correct(self, q_bel) -> tuple:
        """The configuration relative to the fixture as estimated."""
        return invert(self.e, q_bel)

    def to_belief(self, v) -> tuple:
        """A velocity in the corrected frame, in the robot's (believed) frame."""
        return rotate(self.e[2], v)

    def to_corrected(self, v) -> tuple:
        return rotate(-self.e[2], v)

    @property
    def estimate(self) -> tuple:
        return tuple(self.e)

    @property
    def sigma(self) -> tuple:
        return tuple(sqrt(max(self.P[i][i], 0.0)) for i in range(3))

    def _dq_de(self, q):
        """dq/de (rows: x, y, alpha of q = e^-1 o q_bel; columns: ex, ey, ea) at corrected q."""
        c, s = cos(self.e[2]), sin(self.e[2])
        return ((-c, -s, q[1]), (s, -c, -q[0]), (0.0, 0.0, -1.0))

    def covariance(self, q) -> list:
        """3x3 covariance of the corrected configuration q (D P D^T)."""
        D, P = self._dq_de(q), self.P
        DP = [_mat_vec(P, row) for row in D]      # rows: P D_i^T = (D P)_i (P symmetric)
        return [[sum(DP[i][k] * D[j][k] for k in range(3)) for j in range(3)]
                for i in range(3)]

    def margin(self, q, direction) -> float:
        """mm (u-space): how much closer than believed a contact ahead along `direction`
        (a q-velocity) may be, MARGIN_SIGMAS of the corrected q's spread along it."""
        dx, dy, da = direction[0], direction[1], direction[2] * self.lever
        n = sqrt(dx * dx + dy * dy + da * da)
        if n == 0.0:
            return 0.0
        w0, w1, w2 = dx / n, dy / n, da / n / self.lever    # unit in u, as a q-direction
        # w^T (D P D^T) w = g^T P g with g = D^T w
        (d00, d01, d02), (d10, d11, d12), _ = self._dq_de(q)
        g = (d00 * w0 + d10 * w1, d01 * w0 + d11 * w1, d02 * w0 + d12 * w1 - w2)
        Pg = _mat_vec(self.P, g)
        var = g[0] * Pg[0] + g[1] * Pg[1] + g[2] * Pg[2]
        return MARGIN_SIGMAS * sqrt(max(var, 0.0))

    # --- the filter ----------------------------------------------------------------------
    def update(self, marking, q_bel, t: float) -> None:
        """One decision's measurement: `marking` recognised at the believed q_bel."""
        if self._t is not None and t > self._t:
            dt = t - self._t
            for i in range(3):
                self.P[i][i] += self._drift[i] * dt
        self._t = t
        geom = self.geom
        since = self._since
        prev, self._prev = self._prev, (marking, q_bel)
        if prev is not None and prev[0] - marking:
            self._slid_off(prev[0] - marking, prev[1], q_bel)
        order = self._order.get(marking)
        if order is None:                # sorted: the result must not depend on set order
            order = self._order[marking] = tuple(sorted(marking))
        for p in order:
            i = geom.index.get(p)
            if i is None:
                continue
            if p not in since:
                since[p] = t
            if t - since[p] < SETTLE:
                continue                 # a one-sample misreading lasts one monitor period
            last = self._last.get(p)
            if last is not None and self._moved(last, q_bel) < RESAMPLE:
                continue
            q = self.correct(q_bel)
            h, a, tt = geom.evaluate(i, cos(q[2]), sin(q[2]), q[0], q[1])
            L = geom.pairs[i][-1]
            if not -END_SLACK / L <= tt <= 1.0 + END_SLACK / L:
                # the vertex is past its surface's end, yet touching it: the fixture lies
                # further along than estimated (the search along a surface). Measured as
                # the vertex at the end: its distance past it, 0 = L (t - t_end)
                if not self._measure(L * (tt - min(max(tt, 0.0), 1.0)),
                                     self._along_gradient(i, q), q, CONTACT_SIGMA ** 2,
                                     gate=True, pair=p, keep_covariance=True):
                    continue
                self.events["localise_search"] += 1
                q = self.correct(q_bel)
                h, a, tt = geom.evaluate(i, cos(q[2]), sin(q[2]), q[0], q[1])
            if self._measure(h, a, q, CONTACT_SIGMA ** 2, gate=True, pair=p):
                self._last[p] = q_bel
        if len(self._last) > len(marking) or any(p not in marking for p in self._last):
            self._last = {p: v for p, v in self._last.items() if p in marking}
        if len(since) > len(marking) or any(p not in marking for p in since):
            self._since = {p: v for p, v in since.items() if p in marking}
        q = self.correct(q_bel)
        deepest = self._penetrating(marking, q)
        if deepest is not None:
            h, a = deepest
            self.events["localise_search"] += 1
            self._measure(h, a, q, CONTACT_SIGMA ** 2, gate=False, pair=None,
                          keep_covariance=True)

    def _penetrating(self, marking, q):
        """(h, a) of the pair outside `marking` whose vertex the estimate puts inside the
        other body, behind that pair's surface: of several (a vertex in a corner, behind
        both of its surfaces), the one the estimate's covariance makes the likeliest to
        have been crossed (least h^2 / (H P H^T)); None if there is none. A vertex behind
        one surface's line but outside the body (a corner on the top face, behind the
        hole's wall) is not a penetration."""
        geom = self.geom
        x, y, al = q
        c, s = cos(al), sin(al)
        best, best_cost, inside = None, inf, {}
        skip, labels = self._skip, geom.labels
        touching = self._vertices.get(marking)
        if touching is None:             # the vertices of the marking's pairs: their depth is
            #                              the marking's to explain (measured after SETTLE)
            touching = self._vertices[marking] = {
                geom.pairs[geom.index[p]][:3] for p in marking if p in geom.index}
        last = self._all_clear
        if last is not None and last[0] == marking:
            # the same bound for the whole pass: since the last pass every pair kept at
            # least `slack` to its zone, and nothing moved that far (the free approach and a
            # steady slide skip the loop)
            _, xg, yg, ag, slack, R = last
            dp = abs(x - xg) + abs(y - yg)
            if dp + abs(al - ag) * (R + dp) < slack:
                return None
        slack, R_max = inf, 0.0
        for i in self._pairs:
            if labels[i] in marking or geom.pairs[i][:3] in touching:
                continue
            far = skip.get(i)
            if far is not None:
                # a pair's distance moves by at most |dp| + |d alpha| R since it was last
                # evaluated: while that is below its distance to the penetration zone, it
                # cannot be in it (most pairs, most decisions: ~1 us of evaluate saved each)
                x0, y0, a0, room, R = far
                dp = abs(x - x0) + abs(y - y0)
                moved = dp + abs(al - a0) * (R + dp)
                if moved < room:
                    slack, R_max = min(slack, room - moved), max(R_max, R + dp)
                    continue
            h, a, tt = geom.evaluate(i, c, s, x, y)
            room, R = self._room(i, h, tt), self._radius(i, x, y)
            skip[i] = (x, y, al, room, R)
            slack, R_max = min(slack, room), max(R_max, R)
            if not (-self._depth < h < -PENETRATION and 0.0 <= tt <= 1.0):
                continue
            w, v0, v1 = geom.pairs[i][:3]
            key = (w, v0, v1)
            if key not in inside:
                inside[key] = self._vertex_depth(w, v0, v1, c, s, q)
            if inside[key] <= PENETRATION:
                continue
            H = self._h_row(a, q)
            S = sum(H[k] * v for k, v in enumerate(_mat_vec(self.P, H))) + CONTACT_SIGMA ** 2
            if h * h / S < best_cost:
                best, best_cost = (h, a), h * h / S
        self._all_clear = None if best is not None else (marking, x, y, al, slack, R_max)
        return best

    def _room(self, i, h, tt) -> float:
        """mm from pair i's (along, distance) point to its penetration zone, the rectangle
        0 <= along <= L, -depth <= h <= -PENETRATION."""
        L = self.geom.pairs[i][-1]
        along = tt * L
        dx = max(0.0, -along, along - L)
        dy = max(0.0, h + PENETRATION, -self._depth - h)
        return sqrt(dx * dx + dy * dy)

    def _radius(self, i, x, y) -> float:
        """mm: how far pair i's point is from frame b's origin (what a turn moves it by per
        radian): the vertex's radius, or the fixture vertex's distance from the part."""
        w, v0, v1 = self.geom.pairs[i][:3]
        return sqrt(v0 * v0 + v1 * v1) if w else sqrt((v0 - x) ** 2 + (v1 - y) ** 2)

    def _h_row(self, a, q) -> list:
        """H = a dq/de: a pair's distance per unit of calibration offset."""
        D = self._dq_de(q)
        return [a[0] * D[0][j] + a[1] * D[1][j] + a[2] * D[2][j] for j in range(3)]

    def _vertex_depth(self, on_workpiece, v0, v1, c, s, q) -> float:
        """mm: how deep the vertex lies inside the other body (0 outside it)."""
        if on_workpiece:          # workpiece vertex (frame b) into frame a: the fixture
            x, y = q[0] + c * v0 - s * v1, q[1] + s * v0 + c * v1
            polys = self._fixture
        else:                     # fixture vertex (frame a) into frame b: the workpiece
            dx, dy = v0 - q[0], v1 - q[1]
            x, y = c * dx + s * dy, -s * dx + c * dy
            polys = self._workpiece
        depth = 0.0
        for poly in polys:
            if _inside(x, y, poly):
                depth = max(depth, _boundary_distance(x, y, poly))
        return depth

    def _slid_off(self, lost, q_bel_before, q_bel):
        """Pairs lost while their vertex slid toward a surface's end: the likeliest cause
        is that it passed the end (a part sliding off an edge into a hole before the
        estimate expected the edge), so the vertex is put at that end -- as a bound (the
        covariance unchanged), and only where the end is within GATE sigmas (a lift-off
        far from an end changes nothing)."""
        geom = self.geom
        for p in sorted(lost):
            i = geom.index.get(p)
            if i is None:
                continue
            before, q = self.correct(q_bel_before), self.correct(q_bel)
            t0 = geom.evaluate(i, cos(before[2]), sin(before[2]), before[0], before[1])[2]
            t1 = geom.evaluate(i, cos(q[2]), sin(q[2]), q[0], q[1])[2]
            if not (0.0 <= t1 <= 1.0) or t1 == t0:
                continue
            end = 1.0 if t1 > t0 else 0.0
            L = geom.pairs[i][-1]
            if self._measure(L * (t1 - end), self._along_gradient(i, q), q,
                             CONTACT_SIGMA ** 2, gate=True, pair=None, keep_covariance=True):
                self.events["localise_slid_off"] += 1

    def _along_gradient(self, i, q, step=1e-4) -> tuple:
        """d(L t)/dq of pair i at q (mm per mm, mm per rad): central differences, taken
        only when a vertex is past its surface's end."""
        geom, L = self.geom, self.geom.pairs[i][-1]
        grad = []
        for k in range(3):
            lo, hi = list(q), list(q)
            lo[k] -= step
            hi[k] += step
            t_hi = geom.evaluate(i, cos(hi[2]), sin(hi[2]), hi[0], hi[1])[2]
            t_lo = geom.evaluate(i, cos(lo[2]), sin(lo[2]), lo[0], lo[1])[2]
            grad.append(L * (t_hi - t_lo) / (2 * step))
        return tuple(grad)

    def _moved(self, a, b) -> float:
        dx, dy, da = b[0] - a[0], b[1] - a[1], (b[2] - a[2]) * self.lever
        return sqrt(dx * dx + dy * dy + da * da)

    def _measure(self, h, a, q, r, gate, pair, keep_covariance=False) -> bool:
        """The scalar update 0 = h + H de (H = a dq/de at q); False if gated out."""
        H = self._h_row(a, q)
        PH = _mat_vec(self.P, H)
        S = H[0] * PH[0] + H[1] * PH[1] + H[2] * PH[2] + r
        if gate and h * h > GATE * GATE * S:
            self.events["localise_reject"] += 1
            if pair is None:
                return False
            n = self._rejects[pair] = self._rejects.get(pair, 0) + 1
            if n >= REJECTS_TO_INFLATE:
                self.events["localise_inflate"] += 1
                self._rejects[pair] = 0
                for k, b in enumerate(self.box):
                    self.P[k][k] += b * b / 12.0
            return False
        if pair is not None:
            self._rejects[pair] = 0
        K = [v / S for v in PH]
        step = [-K[k] * h for k in range(3)]
        # a measurement moves the estimate as far as it says, up to EQUALITY_ROOM x the box
        # (bounding it at the box itself while shrinking the covariance for the whole step
        # lost the information: tests/test_localise.py); a bound (a search) stops at the box,
        # the task's statement of where the fixture can be. A step is shortened along
        # itself, so the correlations it carries are kept (clipping each coordinate on its
        # own turned the single peg's angle estimate over)
        room = 1.0 if keep_covariance else EQUALITY_ROOM
        scale = 1.0
        for k in range(3):
            b = room * self.box[k]
            target = self.e[k] + step[k]
            if abs(target) > b and step[k] != 0.0 and b > 0.0:   # a zero box is clamped
                scale = min(scale, max(0.0, (copysign(b, target) - self.e[k]) / step[k]))
        for k in range(3):
            b = room * self.box[k]
            self.e[k] = min(max(self.e[k] + scale * step[k], -b), b)
        if not keep_covariance:
            self.P = [[self.P[i][j] - K[i] * PH[j] for j in range(3)] for i in range(3)]
            self.events["localise_update"] += 1
        return True
