"""Scripted insertions: piecewise-constant robot velocities, and a loop that runs them.

A script is a list of robot-grip waypoints (mm, mm, rad) for one task. At a speed v the
robot moves from waypoint to waypoint at constant velocity, each leg taking
||W dq|| / v with W = diag(1, 1, l) (the paper's eq. (21) metric, l = task.lever), so v is
the speed of the grip in the same sense as the controller's unit commands. Waypoints that
push into a surface sit a small preload past it: the compliant wrist turns that offset into
a contact force (stiffness * offset).

These are open-loop sequences written for the two bundled tasks, used to exercise the
plant and the monitors; the table executor replaces them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from compiler.errors import DecaError

_D = math.pi / 180.0


@dataclass(frozen=True)
class Segment:
    duration: float      # s
    qdot: tuple          # robot velocity (mm/s, mm/s, rad/s), frame a


# robot-grip waypoints, internal units (mm, mm, rad), from the task's initial pose
WAYPOINTS = {
    # {b-5}: press, slide left over corner 1 ({b-5, 1-e} -> {1-e}), rotate upright against
    # the right wall ({1-e, b-6}) and push down to the goal depth.
    "single_peg": [
        (20.0, 20.0, 10.0 * _D),
        (20.0, 20.4, 10.0 * _D),     # preload 0.4 mm: ~2 N on b-5
        (14.5, 20.6, 10.0 * _D),     # slide left: b passes corner 1 and drops over it
        (10.6, 30.0, 1.0 * _D),      # rotate upright, corner 1 on side e
        (10.0, 36.3, -1.0 * _D),     # flush on the right wall (angular preload), goal depth
    ],
    # no contact: descend onto surface 10 ({a-10}), slide left to corner 2 and over it into
    # hole 1 ({2-e}), rotate upright about the tip, descend both legs, seat leg 1 ({a-11, b-11}).
    "dual_peg": [
        (-22.5, -69.0, 30.0 * _D),
        (-22.5, -63.3, 30.0 * _D),   # a lands on 10 with ~0.5 mm preload
        (-33.5, -63.0, 30.0 * _D),   # slide left: a passes corner 2 into hole 1
        (-60.2, -39.6, 0.0),         # upright about the tip, legs over the holes
        (-60.2, -18.6, 0.0),         # descend, seat leg 1 on 11 with 0.4 mm preload
    ],
}


def insertion_script(task, speed: float, settle: float = 0.2) -> list:
    """Segments for the task's scripted insertion at `speed` mm/s, then `settle` s at rest."""
    if task.name not in WAYPOINTS:
        raise DecaError(f"no scripted insertion for task '{task.name}' "
                        f"(scripts exist for: {', '.join(sorted(WAYPOINTS))})")
    if not speed > 0:
        raise DecaError(f"speed must be positive, got {speed} mm/s")
    return waypoint_script(WAYPOINTS[task.name], speed, task.lever, settle)


def waypoint_script(points, speed, lever, settle=0.0) -> list:
    out = []
    for a, b in zip(points, points[1:]):
        d = [b[i] - a[i] for i in range(3)]
        dist = math.sqrt(d[0] ** 2 + d[1] ** 2 + (lever * d[2]) ** 2)
        if dist == 0:
            continue
        T = dist / speed
        out.append(Segment(T, (d[0] / T, d[1] / T, d[2] / T)))
    if settle > 0:
        out.append(Segment(settle, (0.0, 0.0, 0.0)))
    return out


@dataclass
class Run:
    """One scripted run, a row per control tick."""

    sensed: list         # runtime.world.Sensed per tick
    truth: list          # ground-truth marking per tick
    outcome: object      # runtime.outcome.Outcome


def run_script(world, segments, control_dt: float = 1e-3, judge=None, on_tick=None,
               t_max: float | None = None, stop: bool = True) -> Run:
    """Play segments on `world` (reset by the caller), one control tick per control_dt.

    judge: a runtime.outcome.Judge; with stop=True the run ends at its first verdict,
    otherwise the first verdict is kept and the script plays to its end (to measure the
    monitors over the whole sequence). on_tick(sensed, truth) is called every tick.
    """
    from .outcome import Judge
    judge = judge or Judge(world.task)
    sensed, truth = [], []
    outcome = None
    ends, t_end = [], 0.0
    for seg in segments:
        t_end += seg.duration
        ends.append(t_end)
    k = 0
    first = None
    while outcome is None:
        t = world.t
        while k < len(segments) and t >= ends[k] - 1e-12:
            k += 1
        if k >= len(segments) or (t_max is not None and t >= t_max):
            outcome = first or judge.finish(sensed[-1] if sensed else world.sense(),
                                            truth[-1] if truth else world.truth())
            break
        world.command(segments[k].qdot)
        world.step(min(control_dt, max(ends[k] - t, world.dt)))
        s = world.sense()
        m = world.truth()
        sensed.append(s)
        truth.append(m)
        if on_tick is not None:
            on_tick(s, m)
        if first is None:
            first = judge.update(s, m)
        if stop:
            outcome = first
    return Run(sensed, truth, outcome)
