"""The executor's moves after a lost contact or off the policy (the `regain_move`,
`lost_contact`, `unknown_state` and `no_command` events of runtime/executor.py's
docstring): a mixin of NetController."""
from __future__ import annotations

from math import cos, sin, sqrt

from compiler.tables.regain import regain_direction_one

from .records import Decision, _NOTHING
from .seat import FREE_ANGLE, _off_normals


class RegainMoves:
    """NetController's regain and back-off moves (needs: _geom, _geometry, lever, lead,
    speed, regain, backoff, _last, _regain_cap, localiser, _scalar_cap, _spread_cap,
    _normals, _put, _count and the episode state reset by NetController.reset)."""

    def _gap(self, marking, q) -> float:
        """mm: the largest segment distance of `marking`'s pairs at q (scalar geometry)."""
        geom = self._geom or self._geometry()
        a = float(q[2])
        c, s, x, y = cos(a), sin(a), float(q[0]), float(q[1])
        gap = 0.0
        for p in marking:
            d = geom.segment(geom.index[p], c, s, x, y)[0]
            if d > gap:
                gap = d
        return gap

    def _regain_toward(self, marking, q, mode="regain_move", keep=_NOTHING) -> Decision:
        """A guarded move back onto the lost contacts of `marking`: along the sum of the
        directions that close each pair's segment distance fastest (in u-space), at the
        approach-speed cap over every pair not in contact (compiler/synthesis/approach.py),
        at q and where the loop's delay leaves the part. In scalar code (the online
        controllers' geometry, compiler/synthesis/scalar.py): a numpy call per pair would
        cost more than the whole table decision. The cap, every pair's geometry twice, is
        looked up where the source tabulates it (the table source:
        compiler/tables/regain.py) and both points are on its grid. mode: "regain_move",
        or "seat" for the goal's lost pairs (counted by the seat), which keeps the goal
        pairs still made (`keep`): the direction loses its components along their
        normals (the single peg, pressed on the hole's corner by the closing of its wall
        pair, wound the wrist up to 50 N), unless nothing is left of it."""
        if mode == "regain_move":
            self._count("regain_move")
        geom, lever = self._geom or self._geometry(), self.lever
        x, y, a = float(q[0]), float(q[1]), float(q[2])
        u = regain_direction_one(geom, marking, x, y, a, lever)
        if u is None:
            return self._put((0.0, 0.0, 0.0), None, "hold")
        if keep:
            v = _off_normals(self._normals(keep, q), u)
            n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            if n > FREE_ANGLE:
                u = (v[0] / n, v[1] / n, v[2] / n)
        ux, uy, ua = u
        lx, ly, la = self._last
        lead = self.lead
        px, py, pa = x + lx * lead, y + ly * lead, a + la * lead
        # the seat's direction is its own (projected): the scalar cap, not a table's
        tab = (self._regain_cap(marking) if self._regain_cap is not None
               and mode == "regain_move" else None)
        if tab is not None and tab.covers(x, y, a) and tab.covers(px, py, pa):
            cap = min(tab.cap_at(x, y, a), tab.cap_at(px, py, pa))
        else:
            cap = self._scalar_cap((x, y, a), (ux, uy, ua / lever))
        if self.localiser is not None:
            cap = self._spread_cap(cap, (x, y, a), (ux, uy, ua / lever))
        speed = min(self.speed, cap)
        # the cap bounds the command; the part follows through the wrist. Reversed onto
        # its contacts after a loss (the chamfered, single and tight pegs start resting on
        # the fixture, and the wrench monitor reads no contact there until the wrist
        # presses), the wrist's stored spring carries the part back faster than the move
        # commands: it landed at 50-54 N (limit 50) in 27 of 30 chamfered starts at 37 cm/s
        # with a 20 ms brake time. A part ahead of the speed along the move is braked by
        # as much: the command is lowered by its excess, not below zero.
        speed = self._braked(speed, ux, uy, ua, "regain_brake")
        return self._put((ux * speed, uy * speed, ua / lever * speed), None, mode)

    def _braked(self, speed, ux, uy, ua, event) -> float:
        """mm/s: `speed` along the unit move u (u-space) lowered by the part's excess over
        it along u, by its last two poses (2 speed - along, not below zero), counted as
        `event` where it acts: the regain move's brake, and the first approach's
        (executor.py, approach_brake)."""
        vx, vy, va = self._moved
        along = vx * ux + vy * uy + va * self.lever * ua
        if along > speed:
            speed = 2.0 * speed - along
            if speed < 0.0:
                speed = 0.0
            self._count(event)
        return speed

    def _regain(self, t) -> Decision:
        self._count("lost_contact")
        if self._lost_since is None:
            self._lost_since, self._kept = t, self._last
        if t - self._lost_since <= self.regain:
            return self._put(self._kept, None, "regain")
        return self._put((0.0, 0.0, 0.0), None, "hold")

    def _back_off(self, t, why) -> Decision:
        self._count(why)
        if not self._backing:        # a new episode: reverse the last move, once
            self._backing = True
            lx, ly, la = self._last
            self._reverse = (-lx, -ly, -la)
            self._backoff_until = t + self.backoff
        if t <= self._backoff_until:
            return self._put(self._reverse, None, "backoff")
        return self._put((0.0, 0.0, 0.0), None, "hold")
