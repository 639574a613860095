"""Controllers: the table-driven executor and the paper's online solver.

Every decision: the monitor's contact state and the sensed configuration -> the policy's
next transition (on the optimal trajectory, or the contingency recovery after an unwanted
transition) -> a unit command u = W qdot -> scaled to the commanded speed
||(x', y', l alpha')|| -> the robot.

TableController needs numpy only (the interpolating tables of a table file). The online
controllers solve the max-min problem at the current q every decision, with cvxpy +
Clarabel as the paper did (with a simplex method) or with the exact solver, so a
comparison shows what is due to the table and what to the solver.

Defined behaviour off the map, each counted in `events`:
  seat            the goal's contacts are made (extra wall contacts allowed) but the part is
                  not yet at the goal pose (the single peg goes flush against the wall
                  before it is deep enough): move straight into the goal pose's tolerance
                  box (to the nearest pose inside its inner half), at the
                  commanded speed or, within SEAT_TIME of it, proportionally slower; a
                  contact lost on the way does not stop it.
  goal            the goal's contacts made at the goal pose (within its tolerance): stop.
  subset_state    a marking outside the policy that contains a policy marking (extra wall
                  contacts): the command of that sub-state (runtime.tableset.stand_in).
  unknown_state   any other marking outside the policy (not in the net, or a dead end):
                  back off along the reverse of the last command for `backoff` s, then
                  hold still.
  no_command      the table has no feasible node near q (or the solver none): back off.
  outside_grid    q outside the table's grid: the edge value is used (clamped), counted.
  slowed          the command followed at the approach-speed cap, below the commanded
                  speed (compiler/synthesis/approach.py): a contact is near and closing.
  lost_contact    no contact after a contact was made (a bounce, or the part dropped off
                  an edge into the hole): the command of the state the plan is in, at the
                  current q: the last contact state if its planned transition is a gain
                  (its command presses toward its contacts, the preload), or the target of
                  its planned loss (that loss has happened). The table's nodes hold the
                  command of their projection onto the state's manifold, so q off it is
                  covered. Without such a state (the task started in contact and lost
                  it at once): keep the last command for up to `regain` s, then hold still.
                  Before any contact, a start outside the null table's grid uses its edge
                  value (outside_grid).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .tableset import stand_in


@dataclass(frozen=True)
class Decision:
    qdot: tuple          # robot velocity command (mm/s, mm/s, rad/s)
    transition: str | None
    mode: str            # interp | nearest | goal | backoff | hold | solver


SEAT_TIME = 0.05     # s: the seat move slows down over its last SEAT_TIME * speed


@dataclass
class _Base:
    speed: float                      # mm/s: ||(x', y', l alpha')|| of the command
    lever: float                      # mm: l of eq. (21)
    goal: frozenset
    goal_pose: tuple = (0.0, 0.0, 0.0)      # mm, mm, rad
    goal_tolerance: tuple | None = None     # None: stop on the goal's contacts alone
    backoff: float = 0.02             # s of reversing after an unknown state
    regain: float = 0.05              # s of keeping the last command after losing contact
    events: dict = field(default_factory=dict)

    def __post_init__(self):
        self._last = np.zeros(3)      # last command actually sent (mm/s, mm/s, rad/s)
        self._backoff_until = -1.0
        self._reverse = np.zeros(3)
        self._lost_since = None
        self._kept = np.zeros(3)
        self._backing = False
        self._touched = False         # any contact seen yet (no contact before it is the
        #                               approach, after it a loss)
        self._last_contact = None     # the last marking with contact that had a command
        self._seating = False         # moving to the goal pose in the goal's contacts

    def _regain(self, t) -> Decision:
        self._count("lost_contact")
        if self._lost_since is None:
            self._lost_since, self._kept = t, self._last.copy()
        if t - self._lost_since <= self.regain:
            return self._send(self._kept, None, "regain")
        return self._send(np.zeros(3), None, "hold")

    def _count(self, what):
        self.events[what] = self.events.get(what, 0) + 1

    def _at_goal(self, marking, q, t) -> Decision | None:
        """The goal's contacts made: stop at the goal pose, or seat (move to it) first. A
        contact lost while seating (the peg leaves the wall inside the clearance) goes on
        seating."""
        if not (self.goal <= marking or (self._seating and not marking)):
            self._seating = False
            return None
        q = np.asarray(q, float)
        goal = np.asarray(self.goal_pose, float)
        if self.goal_tolerance is None or np.all(np.abs(goal - q) <= self.goal_tolerance):
            self._count("goal")
            return self._send(np.zeros(3), None, "goal")
        # aim at the nearest pose well inside the tolerance box, not at its centre: a
        # window (the single peg's depth) is a window
        half = 0.5 * np.asarray(self.goal_tolerance, float)
        err = np.clip(q, goal - half, goal + half) - q
        self._count("seat")
        self._seating = True
        w = np.array([1.0, 1.0, self.lever])
        dist = float(np.linalg.norm(err * w))          # mm, in u = W q
        speed = min(self.speed, dist / SEAT_TIME)
        return self._send(err / dist * speed, None, "seat")

    def _scale(self, u, vmax=np.inf) -> np.ndarray:
        """u (unit, u-space) -> qdot at the commanded speed, or the approach-speed cap at q
        when that is lower (compiler/synthesis/approach.py; counted as `slowed`)."""
        speed = self.speed
        if vmax < speed:
            speed = vmax
            self._count("slowed")
        return np.array([u[0], u[1], u[2] / self.lever]) * speed

    def _back_off(self, t, why) -> Decision:
        self._count(why)
        if not self._backing:        # a new episode: reverse the last move, once
            self._backing = True
            self._reverse = -self._last
            self._backoff_until = t + self.backoff
        if t <= self._backoff_until:
            return self._send(self._reverse, None, "backoff")
        return self._send(np.zeros(3), None, "hold")

    def _send(self, qdot, transition, mode) -> Decision:
        if mode not in ("regain", "hold"):
            self._lost_since = None
        if mode not in ("backoff", "hold"):
            self._backing = False
        self._last = np.asarray(qdot, float)
        return Decision(tuple(float(v) for v in qdot), transition, mode)


class TableController(_Base):
    """The table-driven executor (numpy only)."""

    name = "table"

    def __init__(self, tables, speed: float, backoff: float = 0.02):
        super().__init__(speed, tables.lever, tables.goal, tables.goal_pose,
                         tables.goal_tolerance, backoff)
        self.tables = tables

    def decide(self, marking, q, t: float = 0.0) -> Decision:
        done = self._at_goal(marking, q, t)
        if done is not None:
            return done
        self._touched = self._touched or bool(marking)
        mode = None
        if marking and marking not in self.tables.entries:
            sub = stand_in(marking, self.tables.cost_to_go)
            if sub is not None:
                self._count("subset_state")
                marking, mode = sub, "subset"
        if not marking and self._touched and self._last_contact is not None:
            self._count("lost_contact")
            marking, mode = self._last_contact, "regain"
        entry = self.tables.entries.get(marking)
        if entry is None:
            return self._regain(t) if not marking else self._back_off(t, "unknown_state")
        if marking and mode != "regain":
            self._last_contact = marking
            target = entry.target
            if target < marking and target in self.tables.entries:
                self._last_contact = target          # a planned loss: stand in its target
        look = entry.table.lookup(q)
        if look.clamped:
            if not marking and self._touched:
                return self._regain(t)
            self._count("outside_grid")
        if look.mode == "none":
            return self._back_off(t, "no_command")
        if look.mode == "nearest":
            self._count("nearest_node")
        return self._send(self._scale(look.u, look.vmax), entry.transition, mode or look.mode)


class OnlineController(_Base):
    """The paper's way: build and solve the max-min problem at the current q, every decision."""

    def __init__(self, task, model, net, policy: dict, speed: float, solver: str = "clarabel",
                 recoverable=frozenset(), null_box=None, backoff: float = 0.02, pairs=None,
                 costs=None):
        super().__init__(speed, task.lever, task.goal_marking, task.goal_pose,
                         task.goal_tolerance, backoff)
        from compiler.synthesis.controls import discrete_control  # the online baseline needs the solver
        from compiler.synthesis.approach import speed_cap
        from compiler.synthesis.solve import synthesize
        self._speed_cap = speed_cap
        self._pairs = pairs
        self._control_of = discrete_control
        self._synthesize = synthesize
        self.model, self.net, self.policy = model, net, policy
        self.solver = solver
        self.name = "online" if solver == "clarabel" else "online-exact"
        self.recoverable = frozenset(recoverable)
        self.null_box = null_box          # (lo, hi) of the null table's grid: same rule
        self.costs = dict(costs or {})    # marking -> cost-to-go, for stand_in
        if solver == "clarabel":          # build every cvxpy problem before the run starts
            from compiler.synthesis.solve import warm_up_clarabel
            rows = [len(net.place_enabled(m)) for m in policy]
            warm_up_clarabel(max(rows, default=1))
        self._controls: dict = {}

    def decide(self, marking, q, t: float = 0.0) -> Decision:
        done = self._at_goal(marking, q, t)
        if done is not None:
            return done
        self._touched = self._touched or bool(marking)
        if marking and marking not in self.policy and self.costs:
            sub = stand_in(marking, self.costs)
            if sub is not None:
                self._count("subset_state")
                marking = sub
        regain = not marking and self._touched and self._last_contact is not None
        if regain:
            self._count("lost_contact")
            marking = self._last_contact
        tname = self.policy.get(marking)
        if tname is None:
            return self._regain(t) if not marking else self._back_off(t, "unknown_state")
        if marking and not regain:               # the same rule as TableController
            target = self.net.by_name[tname].target
            self._last_contact = target if target < marking and target in self.policy else marking
        if not marking and self.null_box is not None:
            lo, hi = self.null_box
            if np.any(np.asarray(q) < lo) or np.any(np.asarray(q) > hi):
                return self._regain(t)
        control = self._controls.get(marking)
        if control is None:
            control = self._controls[marking] = self._control_of(
                self.net, marking, self.net.by_name[tname])
        res = self._synthesize(self.model, control, np.asarray(q, float), self.lever,
                               solver=self.solver, recoverable=self.recoverable)
        if not np.any(res.u):
            return self._back_off(t, "no_command")
        task = self.model.task
        vmax = float(self._speed_cap(self.model, marking, np.asarray(q, float)[None],
                                     res.qdot[None], task.touch_speed, task.brake_time,
                                     self._pairs)[0])
        return self._send(self._scale(res.u, vmax), tname, "solver")
