"""The aligned entry as the net controller follows it (the plan's side: compiler/plan/entry.py).

Where the policy's transition from no contact is ENTRY, a decision without contact before
any contact, or after the plan's own loss into no contact (the tight peg lifting off the
top surface), is one step of three straight moves in u = (x, y, l alpha), begun afresh
each time (with the insert where the part is aligned already):
  retreat  (after a contact) back along the insertion axis, away from the goal, by the
           sweep of the turn still to come (l |alpha* - alpha|) plus RETREAT_MARGIN, so the
           turn cannot drag the part across the surface it left; ends within ALIGN_TOL;
  align    to the entry pose at that level: centred over the opening, at the goal's
           orientation; ends within the spec's tolerance (half the clearance);
  insert   straight to the goal pose.
Each is followed at the commanded speed, proportionally slower near its end -- the align
within SEAT_TIME (50 ms), the retreat and the insert within seat_time(lead) as the seat
move -- and at the approach-speed cap at q and where the loop's delay
leaves the part (the cap of the regain move: no contact kept). The first contact hands the
part back to the policy of the state it meets. Counted as `entry` decisions.

Why the align's SEAT_TIME and not the seat's seat_time(lead) (9 ms at 150 cm/s): the part
follows the robot through the wrist with a lag of about 14 ms, and a proportional approach
faster than that overshoots. On the tight peg (tolerance 0.01 mm) the 9 ms law swung the part by
0.1-0.5 mm about the entry pose for 300 ms and left it moving across the axis when the
insert began: it drifted 0.04 mm and met the mouth in 4 of 4 trials at 150 cm/s. The
retreat and the insert need no such precision (the insert ends on the goal's contacts, where
the seat takes over); with SEAT_TIME for all three the tight peg took 0.91 s at 150 cm/s,
with it for the align alone 0.50-0.53 s (seeds 0-2), every one without a contact force.

Python floats, numpy-free: one decision costs a few microseconds, the C rule has its twin
(export/csrc/deca_entry.c).
"""
from __future__ import annotations

from math import sqrt

from compiler.plan.entry import ALIGN_TOL, ENTRY, RETREAT_MARGIN

from .records import Decision
from .stopping import SEAT_TIME


class AlignedEntry:
    """Mixin of NetController: the entry move from no contact."""

    def _reset_entry(self):
        self._entry_phase = None          # None | "retreat" | "align" | "insert"
        self._entry_target = None         # (x, y, alpha) the phase moves to
        self._entry_align = None          # (x, y, alpha): the align's target, once begun

    def _entry_due(self) -> bool:
        """No contact is the entry's: before any contact, or after the planned loss into
        it (the last state acted in planned to lose its contacts: _route's contact is
        null). A contact lost otherwise (a bounce, a contact the wrench monitor cannot
        see) is the executor's lost_contact, as on a plan without the entry: measured on
        the inclined slot with the wrench monitor at 37 cm/s, the entry there timed out
        in 6 of 30 trials (2,100 entry decisions each), pulling the part off contacts
        the monitor had lost sight of."""
        last = self._last_contact
        return not self._touched or (last is not None and not last)

    def _entry_begin(self, q):
        """The first decision of a move: insert if the part is aligned already (a bounce
        off the goal's contacts), else retreat after a contact, else align where it is."""
        spec, goal = self.plan.entry, self._goal
        axis = spec.axis
        target = [0.0, 0.0, spec.angle]
        target[1 - axis] = spec.cross
        target[axis] = q[axis]
        across = spec.cross - q[1 - axis]
        turn = self.lever * (spec.angle - q[2])
        if sqrt(across * across + turn * turn) <= spec.tol:
            self._entry_phase, self._entry_target = "insert", self._goal
        elif self._touched:
            away = -1.0 if goal[axis] >= q[axis] else 1.0
            target[axis] = q[axis] + away * (self.lever * abs(spec.angle - q[2])
                                             + RETREAT_MARGIN)
            back = list(q)
            back[axis] = target[axis]
            self._entry_phase, self._entry_target = "retreat", tuple(back)
        else:
            self._entry_phase, self._entry_target = "align", tuple(target)
        self._entry_align = tuple(target)

    def _entry_move(self) -> Decision:
        x, y, a = self._q
        if self._entry_phase is None:
            self._entry_begin((x, y, a))
        lever = self.lever
        tx, ty, ta = self._entry_target
        dist = _norm(tx - x, ty - y, lever * (ta - a))
        if self._entry_phase == "retreat" and dist <= ALIGN_TOL:
            self._entry_phase, self._entry_target = "align", self._entry_align
            tx, ty, ta = self._entry_target
            dist = _norm(tx - x, ty - y, lever * (ta - a))
        if self._entry_phase == "align" and dist <= self.plan.entry.tol:
            self._entry_phase, self._entry_target = "insert", self._goal
            tx, ty, ta = self._entry_target
            dist = _norm(tx - x, ty - y, lever * (ta - a))
        self._count("entry")
        if dist == 0.0:
            return self._put((0.0, 0.0, 0.0), ENTRY, "entry")
        ux, uy, ua = (tx - x) / dist, (ty - y) / dist, lever * (ta - a) / dist
        # only the align move needs the slow, overshoot-free approach (see above)
        slow = SEAT_TIME if self._entry_phase == "align" else self._seat_time
        speed = min(self.speed, dist / slow)
        if self._model is not None:
            unit = (ux, uy, ua / lever)
            cap = self._scalar_cap((x, y, a), unit)
            if self.localiser is not None:
                cap = self._spread_cap(cap, (x, y, a), unit)
            if cap < speed:
                speed = cap
                self._count("slowed")
        return self._put((ux * speed, uy * speed, ua / lever * speed), ENTRY, "entry")


def _norm(a, b, c):
    return sqrt(a * a + b * b + c * c)
