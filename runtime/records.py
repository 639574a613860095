"""The records passed between the monitor, the controllers and the robot (runtime/run.py),
and the plan every net controller acts on."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Observation:
    """What a controller sees at one decision (all in frame a, as the monitor and the
    sensors report it: possibly faulty, possibly biased by a calibration error)."""

    marking: frozenset        # recognised contact state
    q: tuple                  # (x mm, y mm, alpha rad)
    t: float = 0.0            # s, the controller's clock
    qdot: tuple = (0.0, 0.0, 0.0)   # sensed part velocity (mm/s, mm/s, rad/s)
    wrench: tuple = (0.0, 0.0, 0.0)  # wrist wrench on the part (N, N, N mm)


@dataclass(frozen=True, slots=True)
class Decision:
    qdot: tuple               # robot velocity command (mm/s, mm/s, rad/s)
    transition: str | None    # the net transition the command is for (None off the net)
    mode: str                 # interp | nearest | solver | seat | goal | backoff | hold |
    #                           regain | subset | comply


_new = object.__new__
_set_qdot, _set_transition, _set_mode = (Decision.qdot.__set__, Decision.transition.__set__,
                                         Decision.mode.__set__)
_NOTHING = frozenset()


def _decision(qdot: tuple, transition, mode: str) -> Decision:
    """Decision(qdot, transition, mode) without the frozen dataclass's __init__ (~1 us: it
    goes through object.__setattr__ per field; the slots' own setters take ~0.2 us): the
    same object, the same fields."""
    d = _new(Decision)
    _set_qdot(d, qdot)
    _set_transition(d, transition)
    _set_mode(d, mode)
    return d


@dataclass(frozen=True)
class Command:
    """A source's answer for (marking, transition) at q."""

    u: np.ndarray             # (3,) unit command in u-space (x', y', l alpha')
    vmax: float               # mm/s: approach-speed cap at q (inf: none)
    mode: str                 # interp | nearest | solver
    clamped: bool = False     # q was outside the marking's table grid


@dataclass(frozen=True)
class Plan:
    """The compiled plan both sources act on (read from the table file)."""

    policy: dict              # marking -> transition name
    targets: dict             # transition name -> marking it leads to
    cost_to_go: dict          # marking -> planner cost-to-go
    goal: frozenset           # the goal marking
    goal_pose: tuple          # (mm, mm, rad)
    goal_tolerance: tuple | None  # (mm, mm, rad) half-widths; None: contacts alone
    lever: float              # mm: l of eq. (21)
    start: frozenset = frozenset()  # the planned trajectory's first state (the task's start)
    entry: object = None      # compiler.plan.entry.EntrySpec where the policy takes the
    #                           aligned entry from no contact, else None

    @classmethod
    def of(cls, tables) -> "Plan":
        traj = tables.trajectory
        return cls(dict(tables.policy), dict(tables.targets), dict(tables.cost_to_go),
                   tables.goal, tables.goal_pose, tables.goal_tolerance, tables.lever,
                   frozenset(traj[0]) if traj else frozenset(), tables.entry)
