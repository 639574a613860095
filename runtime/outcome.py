"""How a run ends: success, or a failure with its cause.

Checked every control tick, in this order (the first that holds decides):
  damage          peak contact force (World.peak_force, 1 ms mean) above task.damage_force
  left_workspace  the part's pose outside the compile region (task.region) by more than
                  `margin` (mm; angles by margin / lever)
  success         the true marking equals the goal marking and the pose is within
                  task.goal_tolerance of task.goal_pose
  dead_end        (controllers that act on the net only: a peer without it may slide out)
                  the true marking is one from which the goal cannot be reached in the net,
                  held for `dead_dwell` s (brief passes while sliding over a corner are not a
                  verdict): a state of the reachability graph with no path to the goal, or a
                  realizable state outside the net (an "isolated" multi-contact coincidence,
                  e.g. the single peg flat on the hole's bottom against a wall: every
                  neighbour differs by more than one pair, so no transition leaves it)
  jam             no progress while force builds: over the last `jam_window` s the part moved
                  less than `jam_motion` (mm, W-norm with the lever) while the wrist force
                  grew and is above `jam_force` N (a wedge or a jam: the robot keeps pushing
                  and nothing moves)
  timeout         the script (or the executor's time budget) ended first: Judge.finish().
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import networkx as nx

from compiler.task.records import marking_label


@dataclass(frozen=True)
class JudgeParams:
    margin: float = 2.0          # mm outside task.region before "left_workspace"
    dead_dwell: float = 0.02     # s in a dead-end state before the verdict
    dead_end: bool = True        # give the verdict at all: a net's dead end ends a
    #                              controller that acts on the net; a peer without the net
    #                              (compliance, spiral) may slide out of it (runtime/run.py)
    jam_window: float = 0.25     # s
    jam_motion: float = 0.05     # mm (W-norm) of part motion over the window
    jam_force: float | None = None  # N; None: 0.3 * task.damage_force


@dataclass(frozen=True)
class Outcome:
    success: bool
    cause: str           # success | damage | left_workspace | dead_end | jam | timeout
    t: float             # s, when decided
    marking: frozenset   # true marking then
    q: tuple             # part pose then (mm, mm, rad)
    detail: str          # one line for people

    def as_dict(self, task=None):
        return {"success": self.success, "cause": self.cause, "t": round(self.t, 6),
                "marking": sorted(self.marking),
                "q": task.q_out(self.q) if task is not None else list(self.q),
                "detail": self.detail}


class Judge:
    def __init__(self, task, analysis=None, params: JudgeParams = JudgeParams()):
        self.task, self.p = task, params
        self.jam_force = params.jam_force if params.jam_force is not None else 0.3 * task.damage_force
        self.dead = frozenset()
        if analysis is not None and task.goal_marking in analysis.graph:
            g = analysis.graph
            good = nx.ancestors(g, task.goal_marking) | {task.goal_marking}
            dead = {m for m in g.nodes if m not in good}
            in_net = set(analysis.net.markings)
            dead |= {frozenset(m) for m in analysis.space.markings if frozenset(m) not in in_net}
            self.dead = frozenset(dead - {task.goal_marking})
        self._dead_since = None
        self._hist: deque = deque()

    def in_goal(self, q, marking) -> bool:
        """Seated: the goal's contacts made at the goal pose. Extra contacts with the walls,
        inside the clearance, do not undo an insertion."""
        task = self.task
        if not task.goal_marking <= frozenset(marking):
            return False
        return all(abs(q[i] - task.goal_pose[i]) <= task.goal_tolerance[i] for i in range(3))

    def update(self, s, marking) -> Outcome | None:
        task, p = self.task, self.p
        q, t = s.q, s.t
        if s.peak_force > task.damage_force:
            return Outcome(False, "damage", t, marking, q,
                           f"contact force {s.peak_force:.1f} N above the damage limit "
                           f"{task.damage_force:g} N")
        for i, (lo, hi) in enumerate(task.region):
            m = p.margin if i < 2 else p.margin / task.lever
            if not lo - m <= q[i] <= hi + m:
                return Outcome(False, "left_workspace", t, marking, q,
                               f"{'xya'[i]} = {task.q_out(q)[i]:.4g} outside the compile region")
        if self.in_goal(q, marking):
            return Outcome(True, "success", t, marking, q, "goal contacts at the goal pose")
        if p.dead_end and marking in self.dead:
            self._dead_since = t if self._dead_since is None else self._dead_since
            if t - self._dead_since >= p.dead_dwell:
                return Outcome(False, "dead_end", t, marking, q,
                               f"in {marking_label(marking)}, from which the goal is unreachable")
        else:
            self._dead_since = None
        f = math.hypot(s.wrench[0], s.wrench[1])
        self._hist.append((t, q, f))
        while self._hist and t - self._hist[0][0] > p.jam_window:
            self._hist.popleft()
        t0, q0, f0 = self._hist[0]
        if t - t0 >= p.jam_window * 0.999 and f > self.jam_force and f > f0:
            moved = math.sqrt((q[0] - q0[0]) ** 2 + (q[1] - q0[1]) ** 2
                              + (task.lever * (q[2] - q0[2])) ** 2)
            if moved < p.jam_motion:
                return Outcome(False, "jam", t, marking, q,
                               f"moved {moved:.3f} mm in {p.jam_window:g} s while the wrist "
                               f"force rose {f0:.1f} -> {f:.1f} N")
        return None

    def finish(self, s, marking) -> Outcome:
        if self.in_goal(s.q, marking):
            return Outcome(True, "success", s.t, marking, s.q, "goal contacts at the goal pose")
        return Outcome(False, "timeout", s.t, marking, s.q,
                       f"time up in {marking_label(marking) if marking else 'no contact'}")
