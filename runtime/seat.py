"""The seat at the bottom as guarded moves, for the controllers with a contact model
(NetController: runtime/executor.py; the `seat` event of its docstring).

The goal's contacts made but the part outside the goal's tolerance box: it moves along the
directions those contacts leave free (their normals fix the pose better than the sensed pose
or the estimate), slowing down over the last seat_time(lead) of travel (runtime/stopping.py:
three loop delays), not the fixed 50 ms of the pose rule, and at the approach-speed cap.
A goal pair lost while seating: a guarded move closes it along its regain direction at the
approach-speed cap, keeping the goal pairs still made -- unless the estimate cannot tell
the lost pair open, or pairs are kept on a task with the force bound (the scalar cap has
no kept pairs' squeeze), where the pose rule of runtime/stopping.py and _seat_close go on
as before.

Mixed into NetController, whose geometry, localiser, lead, last command and _regain_toward
it uses. The exported C (export/csrc/deca_seat.c) does the same operations in the same
order."""
from __future__ import annotations

from math import cos, sin, sqrt

from compiler.tables.regain import regain_direction_one

from .records import Decision
from .stopping import SEAT_FLOOR, SEAT_TIME

FREE_ANGLE = 0.2     # sin of the least angle (~12 deg) between a seat pair's normal and the
#                      span of the others for it to fix a direction of its own
CLOSE_ANGLE = 1e-3   # the closing in the box (_seat_close) keeps off the normals of the goal
#                      pairs still made unless less than this is left of its direction (two
#                      goal pairs on one flush side are 2-3 deg apart: FREE_ANGLE would refuse)


def _off_normals(basis, v) -> list:
    """v (u-space) with its components along the orthonormal `basis` removed."""
    v = list(v)
    for b in basis:
        d = v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
        v = [v[k] - d * b[k] for k in range(3)]
    return v


class GuardedSeat:
    """NetController's seat (module docstring)."""

    def _seat_guarded(self, marking, q) -> Decision | None:
        """The seat as guarded moves (needs the contact model; without it, None: the pose
        rule of runtime/stopping.py). A goal pair lost: close the lost pairs along their
        regain direction at the approach-speed cap (_regain_toward), in the box or not --
        aiming at a pose instead left the dual peg standing on one leg, rotated, lifting
        toward the box at a few mm/s for 0.4 s. The goal's contacts made but outside the
        box: move along the directions those contacts leave free (_free_error), slowing
        down over the last seat_time(lead) of travel, not a fixed 50 ms, and at the
        approach-speed cap."""
        if self._model is None:
            return None
        missing = self.goal - marking
        if missing:
            keep = marking & self.goal
            if ((keep and self._model.task.force_bound)
                    or self._gap_min(missing, q) <= self._closing_spread(missing, q)):
                # with goal pairs kept and the task's force bound, the landing force needs
                # the squeeze through the kept pairs, which the scalar cap (and the C's)
                # leaves out: the single peg, pose known, 150 cm/s, seeds 230-259, landed
                # its wall pair pivoting on the corner at 51 N in 5 of 30. Or
                # the estimate cannot tell the lost pair open: along its normal it is off
                # by as much, and so would be the regain direction (the single peg, its
                # wall pair 0.02-0.04 mm open by an estimate 0.35 mm off, was pivoted on
                # the corner into 50 N): the pose rule and _seat_close, as before
                self._seating = True
                return None
            self._count("seat")
            self._seating = True
            return self._regain_toward(missing, q, "seat", keep=keep)
        self._count("seat")
        self._seating = True
        x, y, a = float(q[0]), float(q[1]), float(q[2])
        gx, gy, ga = self._goal
        tol = self._tol
        # inside with every goal contact made is the goal (_at_goal): here we are outside,
        # aiming at the nearest pose well inside the box
        hx, hy, ha = 0.5 * tol[0], 0.5 * tol[1], 0.5 * tol[2]
        ex = min(max(x, gx - hx), gx + hx) - x
        ey = min(max(y, gy - hy), gy + hy) - y
        ea = min(max(a, ga - ha), ga + ha) - a
        ex, ey, ea = self._free_error(q, ex, ey, ea)
        el = ea * self.lever
        dist = sqrt(ex * ex + ey * ey + el * el)                   # mm, in u
        if dist <= 1e-9:
            return self._put((0.0, 0.0, 0.0), None, "seat")
        speed = min(self.speed, dist / self._seat_time)
        # a guarded move like any other: at the approach-speed cap at q and where the
        # delay leaves the part (the single peg slid down its wall at 1.5 m/s onto the
        # bottom, 51 N, before the cap)
        unit = (ex / dist, ey / dist, ea / dist)
        cap = self._scalar_cap(q, unit)
        if self.localiser is not None:
            cap = self._spread_cap(cap, (float(q[0]), float(q[1]), float(q[2])), unit)
        if cap < speed:
            speed = cap
        return self._put((unit[0] * speed, unit[1] * speed, unit[2] * speed), None, "seat")

    def _free_error(self, q, ex, ey, ea) -> tuple:
        """The seat's error (mm, mm, rad) along the directions the goal's contacts leave
        free: projected, in u-space, off every goal pair's normal a_i. The contacts made
        fix the pose along their normals better than the sensed pose or the estimate does,
        so an error there (an estimate off by more than the goal's tolerance) must not drag
        a flush part off its wall (the single peg at its mouth onto the corner)."""
        v = _off_normals(self._normals(self.goal, q), (ex, ey, ea * self.lever))
        return v[0], v[1], v[2] / self.lever

    def _normals(self, pairs, q) -> list:
        """An orthonormal basis (u-space) of the normals a_i of `pairs` at q, sorted-label
        order; a normal within FREE_ANGLE of the span of those before it adds nothing
        (two nearly parallel walls, or an estimate that tilts a flush pair: its last,
        ill-conditioned direction would be one the contacts do not fix)."""
        geom, lever = self._geom or self._geometry(), self.lever
        c, s, x, y = cos(q[2]), sin(q[2]), float(q[0]), float(q[1])
        basis = []
        for p in sorted(pairs):
            a = geom.evaluate(geom.index[p], c, s, x, y)[1]
            n = [a[0], a[1], a[2] / lever]
            norm0 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            for b in basis:
                d = n[0] * b[0] + n[1] * b[1] + n[2] * b[2]
                n = [n[k] - d * b[k] for k in range(3)]
            norm = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            if norm > FREE_ANGLE * norm0:
                basis.append([n[k] / norm for k in range(3)])
        return basis

    def _seat_close(self, marking, q):
        """With a localiser, in the goal box with goal pairs lost that the estimate puts in
        contact already (see _seat_guarded): the goal pose is only as good as the
        estimate, so close the lost pairs themselves -- a guarded move along their regain
        direction (at the seat's floor speed; SEAT_TIME x floor mm of error, so the seat
        keeps that speed), instead of hovering at the estimated goal pose. The direction
        loses its components along the normals of the goal pairs still made (CLOSE_ANGLE):
        the single peg, 1-e made and b-6 open by 0.3 deg 2.8 mm below the corner, pressed
        its side into the corner along b-6's own closing direction, winding the wrist up
        from 5 to 20 N while it turned at 1-2 deg/s; off 1-e's normal it turns about it."""
        missing = self.goal - marking
        if self.localiser is None or self._model is None or not missing:
            return None
        geom, lever = self._geom or self._geometry(), self.lever
        u = regain_direction_one(geom, missing, float(q[0]), float(q[1]), float(q[2]), lever)
        if u is None:
            return None
        keep = marking & self.goal
        if keep:
            v = _off_normals(self._normals(keep, q), u)
            n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            if n > CLOSE_ANGLE:
                u = (v[0] / n, v[1] / n, v[2] / n)
        reach = 2.0 * SEAT_TIME * SEAT_FLOOR
        return u[0] * reach, u[1] * reach, u[2] / lever * reach

    def _closing_spread(self, pairs, q) -> float:
        """mm: the localiser's margin along the direction that closes `pairs` (0 without
        a localiser, or where that direction is undefined)."""
        if self.localiser is None:
            return 0.0
        geom, lever = self._geom or self._geometry(), self.lever
        u = regain_direction_one(geom, pairs, float(q[0]), float(q[1]), float(q[2]), lever)
        if u is None:
            return 0.0
        return self.localiser.margin(q, (u[0], u[1], u[2] / lever))

    def _gap_min(self, pairs, q) -> float:
        """mm: the smallest segment distance of `pairs` at q (scalar geometry)."""
        geom = self._geom or self._geometry()
        a = float(q[2])
        c, s, x, y = cos(a), sin(a), float(q[0]), float(q[1])
        return min(geom.segment(geom.index[p], c, s, x, y)[0] for p in sorted(pairs))
