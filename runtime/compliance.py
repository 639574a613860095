"""The peer a user without discrete-event control would build: accommodation control.

A generalised damper (Whitney's accommodation) on the wrist wrench,

    q_dot = v_nominal + A F,      F = -W   (W: the wrench the wrist exerts on the part,
                                            so F is what the environment pushes back with)

with A = diag(a, a, a / l^2) in (mm/s per N, mm/s per N, rad/s per N mm) and v_nominal
from a guarded-move sequence, as an engineer programs a peg-in-hole without a contact model:
  retreat (only if the part starts in contact) back off along the insertion axis, away from
          the goal, by the sweep of turning to the goal's orientation (lever x |angle
          change|) plus RETREAT_MARGIN, so the align move cannot drag the part across
          the surface it rests on -- then
  align   move to the entry pose -- the goal's orientation, at the start's (or the
          retreat's) position along the insertion axis and, across it, the goal's position
          shifted to centre the part in the opening it enters (entry_opening: an engineer
          aims at the middle of the hole, not at a goal flush against one wall), reached
          within half that opening's clearance (ALIGN_TOL at most) -- then
  insert  move along the insertion axis to the goal pose.
The insertion axis is the one of x, y along which the goal lies farther from the initial
pose. Each move is straight in u = (x, y, l alpha) at the commanded speed, slowing within
SEAT_TIME of its end (like the seat move); `align` ends within ALIGN_TOL of the entry pose.
A straight move from the start to the goal instead was measured and rejected as a strawman:
on the dual peg it lands the casing flat on the fixture's top with both legs (a dead end)
in 4 of 6 trials at 10 and 37 cm/s.

The rule for a (never tuned per trial), from the damage force and the wrist:
  * force budget: at F_ref = ACCOMMODATION_SHARE x damage force the correction cancels the
    nominal speed (the part stops pushing at half the damage limit): a <= V / F_ref;
  * stability: through a wrist of stiffness k (N/mm) sampled with a loop delay T (decision
    period + compute + interface), the force error decays per period by (1 - a k T); the
    loop stays well damped for a k T <= STABILITY: a <= STABILITY / (k T).
a is the smaller of the two. The same goal rule as the net controllers decides the stop
(the goal's contacts at the goal pose), so success means the same thing.

It uses neither the Petri net nor the tables: its cost is a few arithmetic operations.
"""
from __future__ import annotations

import numpy as np

from .executor import SEAT_TIME, Decision, Observation, _Stopping

ALIGN_TOL = 0.5              # mm (and mm / l in angle): the align move has arrived
RETREAT_MARGIN = 2.0         # mm: clearance added to the retreat's sweep
ACCOMMODATION_SHARE = 0.5    # of the damage force at which the correction equals the speed
STABILITY = 0.5              # a k T: per-period decay of the force error (< 1: no overshoot)


def entry_opening(task, axis: int, entry_along: float):
    """The opening the part passes, at the goal's orientation, on its way from the entry
    level (entry_along, mm along the axis) to the goal: the fixture edges in
    that band of the axis on either side of the part's centre bound the opening; an edge
    reaching across the centre (a hole's bottom, a post between two holes) is not a side.
    Returns (shift mm across the axis that centres the part in it, clearance mm per side),
    or None where the goal's part does not lie within such an opening."""
    cross = 1 - axis
    gx, gy, ga = task.goal_pose
    c, s_ = np.cos(ga), np.sin(ga)
    part = np.array([(gx + c * x - s_ * y, gy + s_ * x + c * y)
                     for poly in task.workpiece.polygons for x, y in poly.vertices])
    lo_c, hi_c = part[:, cross].min(), part[:, cross].max()
    shift_along = entry_along - task.goal_pose[axis]
    band = (min(part[:, axis].min(), part[:, axis].min() + shift_along),
            max(part[:, axis].max(), part[:, axis].max() + shift_along))
    centre = 0.5 * (lo_c + hi_c)
    left, right = -np.inf, np.inf
    for poly in task.fixture.polygons:
        v = np.asarray(poly.vertices, float)
        for p, q in zip(v, np.roll(v, -1, axis=0)):
            span = _clip_along(p, q, axis, band)
            if span is None:
                continue
            a, b = span
            if b <= centre:
                left = max(left, b)
            elif a >= centre:
                right = min(right, a)
    # the goal must lie in the opening (a hole), else this is not a hole to aim into
    if not (np.isfinite(left) and np.isfinite(right)) or not (
            left - 1e-6 <= lo_c and hi_c <= right + 1e-6):
        return None
    return float(0.5 * (left + right) - centre), float(0.5 * (right - left - (hi_c - lo_c)))


def _clip_along(p, q, axis, band):
    """The cross-axis range of segment pq within band (lo, hi) of the axis, or None."""
    cross = 1 - axis
    pa, qa = p[axis], q[axis]
    lo, hi = band
    if max(pa, qa) < lo or min(pa, qa) > hi:
        return None
    if pa == qa:
        ts = (0.0, 1.0)
    else:
        t0, t1 = (lo - pa) / (qa - pa), (hi - pa) / (qa - pa)
        ts = (max(0.0, min(t0, t1)), min(1.0, max(t0, t1)))
    xs = [p[cross] + t * (q[cross] - p[cross]) for t in ts]
    return min(xs), max(xs)


def accommodation_gain(speed: float, damage_force: float, stiffness: float,
                       loop_delay: float) -> float:
    """a (mm/s per N) by the documented rule above."""
    by_force = speed / (ACCOMMODATION_SHARE * damage_force)
    by_loop = STABILITY / (stiffness * max(loop_delay, 1e-6))
    return float(min(by_force, by_loop))


class ComplianceController(_Stopping):
    """q_dot = v_nominal + A F (see the module docstring)."""

    name = "compliance"

    def __init__(self, tables, task, speed: float, stiffness: float, loop_delay: float):
        self._init_stopping(speed, tables.lever, tables.goal, tables.goal_pose,
                            tables.goal_tolerance)
        self.gain = accommodation_gain(speed, task.damage_force, stiffness, loop_delay)
        self._w = np.array([1.0, 1.0, self.lever])
        self._A = np.array([self.gain, self.gain, self.gain / self.lever ** 2])
        start, goal = task.initial_pose, task.goal_pose
        self.axis = 0 if abs(goal[0] - start[0]) > abs(goal[1] - start[1]) else 1
        self.task = task
        self._nominal_along = float(start[self.axis])
        self.entry = self.retreat = None  # set with the tolerance at the first decision
        self.align_tol = ALIGN_TOL
        self.phase = None                 # set at the first decision (retreat or align)

    def reset(self):
        super().reset()
        self.phase = None

    def _begin(self, obs: Observation):
        """The first decision: a start in contact retreats first, a clear one aligns."""
        goal = np.asarray(self.goal_pose, float)
        q = np.asarray(obs.q, float)
        self.entry = goal.copy()
        self.entry[self.axis] = self._nominal_along      # the task's start, along the axis
        self.retreat, self.align_tol, self.phase = None, ALIGN_TOL, "align"
        if obs.marking:
            away = -1.0 if goal[self.axis] >= q[self.axis] else 1.0
            back = self.lever * abs(goal[2] - q[2]) + RETREAT_MARGIN
            self.retreat = q.copy()
            self.retreat[self.axis] += away * back
            self.entry[self.axis] = self.retreat[self.axis]
            self.phase = "retreat"
        opening = entry_opening(self.task, self.axis, self.entry[self.axis])
        if opening is not None:
            shift, clearance = opening
            self.entry[1 - self.axis] += shift
            # aligned within half the clearance, or the straight insert meets the mouth's
            # corner (a 0.02 mm-per-side fit against the 0.5 mm default)
            self.align_tol = min(ALIGN_TOL, 0.5 * clearance)

    def expected(self, marking):
        return None

    def decide(self, obs: Observation) -> Decision:
        done = self._at_goal(obs.marking, obs.q)
        if done is not None:
            return done
        if self.phase is None:
            self._begin(obs)
        q = np.asarray(obs.q, float)
        if self.phase == "retreat" and np.linalg.norm((self.retreat - q) * self._w) <= ALIGN_TOL:
            self.phase = "align"
        if self.phase == "align" and np.linalg.norm((self.entry - q) * self._w) <= self.align_tol:
            self.phase = "insert"
        target = {"retreat": self.retreat, "align": self.entry}.get(
            self.phase, np.asarray(self.goal_pose, float))
        err = target - q
        dist = float(np.linalg.norm(err * self._w))          # mm, in u
        nominal = np.zeros(3) if dist == 0.0 else err / dist * min(self.speed, dist / SEAT_TIME)
        qdot = nominal - self._A * np.asarray(obs.wrench, float)
        self._count(self.phase)
        return self._send(qdot, None, "comply")
