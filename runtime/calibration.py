"""The calibration error: where the fixture is, against where the robot believes it is.

A calibration error e = (ex, ey, ea) (mm, mm, rad) is the fixture's true pose in the frame
a the robot believes in: a point fixed to the fixture at p in the true frame a is at
R(ea) p + (ex, ey) in the believed one. The robot knows its own gripper exactly (its
kinematics), so the part's configuration it believes in is

    q_bel = e o q_true:   p_bel = R(ea) p_true + (ex, ey),   alpha_bel = alpha_true + ea,

and every vector it senses or commands (the part's velocity, the wrist's force) is rotated
by R(ea) between the two frames; a moment about frame b's origin is the same in both.
The simulation runs in the true frame (the contact model's, the Judge's); the loop passes
the controllers and the monitor only what the robot has: q_bel and vectors in its frame
(runtime/run.py). The estimators (runtime/localise.py) invert the same map with their
estimate of e.

Pure functions on plain floats; `CalibrationFrame(None)` or an all-zero e is the identity.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import cos, sin

import numpy as np


def compose(e, q) -> tuple:
    """e o q: the configuration q (in the true frame) as seen from a frame e is off by."""
    ex, ey, ea = e
    c, s = cos(ea), sin(ea)
    x, y, a = q
    return (c * x - s * y + ex, s * x + c * y + ey, a + ea)


def invert(e, q) -> tuple:
    """e^-1 o q: the configuration q seen in the believed frame, in the true one."""
    ex, ey, ea = e
    c, s = cos(ea), sin(ea)
    dx, dy = q[0] - ex, q[1] - ey
    return (c * dx + s * dy, -s * dx + c * dy, q[2] - ea)


def rotate(angle: float, v) -> tuple:
    """A generalised vector (x, y, angular) with its (x, y) part rotated by `angle` rad."""
    c, s = cos(angle), sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def draw_errors(box, n: int, seed: int) -> np.ndarray:
    """(n, 3) errors uniform in the box of half-widths `box` (mm, mm, rad), seeded: trial i
    gets row i whatever the controller, so every controller meets the same fixture."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0xCA1B])
    return (2.0 * rng.random((n, 3)) - 1.0) * np.asarray(box, float)


@dataclass(frozen=True)
class CalibrationFrame:
    """The map between the true frame (the world's) and the robot's belief, for the loop."""

    error: tuple | None = None        # (mm, mm, rad); None: no error

    @property
    def active(self) -> bool:
        return self.error is not None and any(v != 0.0 for v in self.error)

    def belief_sample(self, s):
        """A world Sensed as the robot senses it: q, its velocity and the wrench in the
        believed frame; the truth's labelled contacts are left for the ideal monitor."""
        if not self.active:
            return s
        e, ea = self.error, self.error[2]
        from dataclasses import replace
        return replace(s, q=compose(e, s.q), qdot=rotate(ea, s.qdot),
                       q_robot=compose(e, s.q_robot), wrench=rotate(ea, s.wrench))

    def true_pose(self, q_bel) -> tuple:
        """Where a configuration the robot believes in really is (relative to the fixture)."""
        if not self.active:
            return tuple(float(v) for v in q_bel)
        return invert(self.error, q_bel)

    def true_velocity(self, qdot) -> tuple:
        """A command in the believed frame, as the world executes it."""
        if not self.active:
            return qdot
        return rotate(-self.error[2], qdot)
