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

from compiler.plan.entry import ALIGN_TOL, RETREAT_MARGIN, entry_opening, insertion_axis

from .executor import SEAT_TIME, Decision, Observation, _Stopping

ACCOMMODATION_SHARE = 0.5    # of the damage force at which the correction equals the speed
STABILITY = 0.5              # a k T: per-period decay of the force error (< 1: no overshoot)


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
        start = task.initial_pose
        self.axis = insertion_axis(task)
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
