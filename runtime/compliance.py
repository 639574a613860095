"""The peer a user without discrete-event control would build: accommodation control.

A generalised damper (Whitney's accommodation) on the wrist wrench,

    q_dot = v_nominal + A F,      F = -W   (W: the wrench the wrist exerts on the part,
                                            so F is what the environment pushes back with)

with v_nominal the straight move from q to the goal pose in u = (x, y, l alpha) at the
commanded speed (slowing within SEAT_TIME of it, like the seat move), and
A = diag(a, a, a / l^2) in (mm/s per N, mm/s per N, rad/s per N mm).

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
        self.lead = 0.0
        self._w = np.array([1.0, 1.0, self.lever])
        self._A = np.array([self.gain, self.gain, self.gain / self.lever ** 2])

    def expected(self, marking):
        return None

    def decide(self, obs: Observation) -> Decision:
        done = self._at_goal(obs.marking, obs.q)
        if done is not None:
            return done
        err = np.asarray(self.goal_pose, float) - np.asarray(obs.q, float)
        dist = float(np.linalg.norm(err * self._w))          # mm, in u
        nominal = np.zeros(3) if dist == 0.0 else err / dist * min(self.speed, dist / SEAT_TIME)
        qdot = nominal - self._A * np.asarray(obs.wrench, float)
        self._count("comply")
        return self._send(qdot, None, "comply")
