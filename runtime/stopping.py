"""The goal rule shared by every controller: stop at the goal pose, or seat into it first
(the `seat` and `goal` events of runtime/executor.py's docstring)."""
from __future__ import annotations

from math import inf as INF, sqrt

from .records import Decision, _decision

SEAT_TIME = 0.05     # s: the seat move slows down over its last SEAT_TIME * speed (the
#                      controllers without a contact model: compliance, spiral)
SEAT_FLOOR = 10.0    # mm/s: their slowest seat move in the goal box (closes lost contacts)
SEAT_LAGS = 3.0      # with a contact model, the seat slows down over its last SEAT_LAGS loop
#                      delays of travel (a first-order approach with a delay stays
#                      overshoot-free for gain x delay <= 1/e: 3 delays is inside that)
SEAT_MIN_TIME = 0.005  # s: but over no less than this (a loop modelled without delay)
GOAL_TURN = 0.2      # x the goal's angular tolerance: the most a command bound for the goal
#                      marking may turn the part during one loop delay (goal_turn_cap)


def seat_time(lead: float) -> float:
    """s: the time constant of the guarded seat move of a controller whose loop delay is
    `lead` s (SEAT_LAGS of it, SEAT_MIN_TIME at least)."""
    return max(SEAT_LAGS * lead, SEAT_MIN_TIME)


def goal_turn_cap(speed: float, ua: float, lever: float, tol_angle: float,
                  lead: float, gap: float = 0.0, brake_time: float = INF) -> float:
    """mm/s: `speed` lowered so that the unit command's turn (ua, u-space: lever x rad per
    mm of travel) carries the part at most GOAL_TURN x tol_angle (rad) during `lead` s, plus
    gap / brake_time rad/s: `gap` (rad) is the angle left to the goal pose, so the turn
    brakes toward the landing as the approach cap does toward a contact (V r <= touch +
    d / brake_time) and is slow only where the last goal pair lands.

    Why: a landing that completes the goal by a turn about a kept contact (the dual peg's b
    onto the bottom, turning about a) is followed, after the new contact is made, by the
    command in force for one loop delay; that turn then pivots the part about the new
    contact and lifts the kept one. With 8 ms of interface delay the dual peg turned 1 deg
    past flush, against a tolerance of 0.5, rocked between a-11 and b-11 and wedged on
    c-17 and 6-g at 923 N. Bounding the turn per delay makes the last landing a seat.
    GOAL_TURN 0.5 still rocked with a 2 ms interface: b landed at 70 deg/s with the wrist
    wound 600-900 N mm ahead of the part (its lag, 2 zeta / omega = 14 ms, times the turn),
    more than the bottom's two corners hold, so the part tipped onto b, lifted a, and the
    next command turned it back: a-11 / b-11 half-cycles of 12-15 ms for up to 250 ms in 9
    of 30 runs at 150 cm/s (20 ms brake time). 0.2 without the gap term ended the rocking
    and cost every run 20-60 ms of slow turning; with it the median is 0.339 -> 0.333 s
    and the slowest 0.572 -> 0.388 s (docs/results.md, the goal turn)."""
    if lead <= 0.0 or ua == 0.0:
        return speed
    turn = (GOAL_TURN * tol_angle / lead + gap / brake_time) * lever / abs(ua)
    return turn if turn < speed else speed


class _Stopping:
    """The goal rule shared by every controller: stop at the goal pose, seat into it."""

    def _init_stopping(self, speed, lever, goal, goal_pose, goal_tolerance):
        self.speed = float(speed)             # mm/s: ||(x', y', l alpha')|| of the command
        self.lever = float(lever)
        self.goal = frozenset(goal)
        self.goal_pose = tuple(goal_pose)
        self.goal_tolerance = goal_tolerance
        self._goal = tuple(float(v) for v in goal_pose)
        self._tol = None if goal_tolerance is None else tuple(float(v) for v in goal_tolerance)
        self.events: dict = {}
        self._reset_stopping()

    def _reset_stopping(self):
        self._seating = False
        self._last = (0.0, 0.0, 0.0)          # last command sent (mm/s, mm/s, rad/s)

    def reset(self):
        """Start a new insertion: forget the last one's state (caches and event counts
        stay). Replaying recorded observations (runtime/latency.py) resets before each
        pass, so that a pass does not begin with the previous one's contacts."""
        self._reset_stopping()

    def _count(self, what):
        self.events[what] = self.events.get(what, 0) + 1

    def _send(self, qdot, transition, mode) -> Decision:
        return self._put((float(qdot[0]), float(qdot[1]), float(qdot[2])), transition, mode)

    def _put(self, qdot: tuple, transition, mode) -> Decision:
        """_send for a tuple of three Python floats."""
        self._last = qdot
        return _decision(qdot, transition, mode)

    def _seat_free(self, marking, q, ex, ey, ea) -> tuple:
        """The seat move's error (mm, mm, rad) as it is followed with the goal's contacts
        made: unchanged here (see NetController._seat_free)."""
        return ex, ey, ea

    def _seat_close(self, marking, q):
        """In the goal box with goal contacts lost: the error to follow instead of the goal
        pose's, or None (here; see NetController._seat_close)."""
        return None

    def _seat_guarded(self, marking, q) -> Decision | None:
        """The seat of a controller with a contact model (NetController._seat_guarded): its
        decision, or None to seat by the pose alone (below)."""
        return None

    def _at_goal(self, marking, q) -> Decision | None:
        """The goal's contacts made: stop at the goal pose, or seat (move to it) first. A
        contact lost while seating (any sub-state of the goal, no contact included) goes on
        seating: into the box, then, in the box, toward the goal pose until the goal's
        contacts are made again."""
        if not (self.goal <= marking or (self._seating and marking <= self.goal)):
            self._seating = False
            return None
        x, y, a = float(q[0]), float(q[1]), float(q[2])
        gx, gy, ga = self._goal
        tol = self._tol
        inside = tol is None or (abs(gx - x) <= tol[0] and abs(gy - y) <= tol[1]
                                 and abs(ga - a) <= tol[2])
        if inside and self.goal <= marking:
            self._count("goal")
            return self._put((0.0, 0.0, 0.0), None, "goal")
        guarded = self._seat_guarded(marking, q)
        if guarded is not None:
            return guarded
        floor = 0.0
        if inside:
            # in the box with a goal contact lost (the single peg leaves the wall inside its
            # clearance, the dual peg bounces off the bottom): the goal pose has the goal's
            # contacts made, so move toward it -- not slower than SEAT_FLOOR, so that the
            # contacts close with a little preload instead of being approached forever
            ex, ey, ea = gx - x, gy - y, ga - a
            floor = min(self.speed, SEAT_FLOOR)
            closing = self._seat_close(marking, q)
            if closing is not None:
                ex, ey, ea = closing
        else:
            # aim at the nearest pose well inside the tolerance box, not at its centre: a
            # window (the single peg's depth) is a window
            hx, hy, ha = 0.5 * tol[0], 0.5 * tol[1], 0.5 * tol[2]
            ex = min(max(x, gx - hx), gx + hx) - x
            ey = min(max(y, gy - hy), gy + hy) - y
            ea = min(max(a, ga - ha), ga + ha) - a
        if self.goal <= marking:
            ex, ey, ea = self._seat_free(marking, q, ex, ey, ea)
        self._count("seat")
        self._seating = True
        el = ea * self.lever
        dist = sqrt(ex * ex + ey * ey + el * el)                   # mm, in u
        if dist <= 1e-9:
            return self._put((0.0, 0.0, 0.0), None, "seat")
        speed = max(min(self.speed, dist / SEAT_TIME), floor)
        return self._put((ex / dist * speed, ey / dist * speed, ea / dist * speed), None, "seat")
