"""The controllers that act on the Petri net: one decision rule, two sources of commands.

Every decision: the monitor's contact state and the sensed configuration -> the policy's
next transition (on the optimal trajectory, or the contingency recovery after an unwanted
transition) -> a unit command u = W qdot from a *command source* -> scaled to the
commanded speed ||(x', y', l alpha')||, or to the approach-speed cap when lower -> the robot.

NetController is that rule. It does not know where commands come from:
  TableSource   interpolates the compiled tables (numpy only: runtime/tableset.py; a
                decision in Python floats, ~3 us: benchmarks/bench_decision.py);
  OnlineSource  solves the max-min problem at q now (runtime/online.py: exact, DAQP or
                cvxpy + Clarabel), as the paper did.
So a comparison between them shows what is due to the tables and nothing else.

Latency. The loop tells the controller its delay (`lead`, s: its own decision time, the
robot interface's delay and half a servo cycle). A command computed from the sample at t
acts from t + lead on; until then the command in force carries the part on. The rule takes
the command's direction at q, and its speed as the lower of the approach-speed caps at q
and at q + qdot_last * lead (qdot_last: the command in force), so the cap accounts for the
distance covered during the delay. Looking the *direction* up at the predicted
configuration was measured and rejected: on the dual peg at 37 and 150 cm/s with 7.3 ms of
delay it inserted in 5 of 18 trials along the sensed part velocity and 13 of 18 along the
command (against 17 of 18 without prediction and 18 of 18 with the cap-only rule): the
prediction crosses state boundaries the q-indexed tables resolve better at q itself.

Uncertainty. With a localiser (runtime/localise.py) the rule runs in the fixture's frame
as estimated, and every approach-speed cap is lowered for contacts nearer than the
estimate says by its spread along the move (runtime/loading.py).

Preload. A velocity command into a contact winds the compliant wrist up by its stiffness
per mm of travel; over a long slide (the edge that the calibration error moved further
away) the stored force, released when a contact is lost, lands the part on the next one
above the damage limit. In contact, a command loses its component into each contact whose
normal carries more than PRELOAD x the damage force of the wrist wrench
(runtime/loading.py).

Goal turn. A command bound for the goal marking turns the part at most GOAL_TURN of the
goal's angular tolerance per loop delay (runtime/stopping.py goal_turn_cap): the turn that
lands the last goal pair carries on for one delay after it is made, pivots the part about it
and lifts the kept one (counted as `goal_turn`).

Defined behaviour off the map, each counted in `events`:
  seat            the goal's contacts are made (extra wall contacts allowed) but the part is
                  not yet at the goal pose (the single peg goes flush against the wall
                  before it is deep enough), or a goal pair was lost while seating: guarded
                  moves (_seat_guarded) -- a lost goal pair is closed along its regain
                  direction at the approach-speed cap; with every goal contact made, the
                  part moves along the directions they leave free to the nearest pose
                  inside the box's inner half, at the commanded speed or, within
                  seat_time(lead) of it (3 loop delays), proportionally slower.
  goal            the goal's contacts made at the goal pose (within its tolerance): stop.
  entry           no contact, where the plan's transition from no contact is the aligned
                  entry (compiler/plan/entry.py): retreat, align over the opening, insert
                  straight to the goal (runtime/entry.py), at the approach-speed cap.
  in_progress     a marking outside the policy between the source and the target of the
                  multi-pair event being commanded (an edge landing flush touches with one
                  end first; a flush edge lifting leaves one end first): the event is under
                  way, the command of its source state goes on.
  subset_state    a marking outside the policy that contains a policy marking (extra wall
                  contacts): the command of that sub-state (runtime.tableset.stand_in).
  unknown_state   any other marking outside the policy (not in the net, or a dead end):
                  back off along the reverse of the last command for `backoff` s, then
                  hold still.
  no_command      the source has no command at q (no feasible table node nearby, or the
                  solver none): back off.
  outside_grid    q outside the marking's table grid: the table's edge value is used
                  (clamped); the online source solves at q itself. Counted.
  in_region       a command component that would carry the part out of the compile region
                  (where the tables end and the Judge's left_workspace begins): no faster
                  than the distance to the region's face over seat_time(lead), so the part
                  approaches the face without crossing it, and turns back from outside
                  (no faster than the component was).
                  Every command passes it (_put). At 150 cm/s, 12 seeds: the L-bracket 9
                  -> 12 inserted, the counterbore 3 -> 12 (each failure had left it).
  slowed          the command followed at the approach-speed cap, below the commanded
                  speed (compiler/synthesis/approach.py).
  loss_ahead      a policy state whose planned transition is a loss to the policy state T,
                  where T's command at q (inside its grid) already opens every pair the
                  loss drops, and faster than the state's own command: T's command, as if
                  the loss had happened (runtime/ahead.py: the dual peg's leg, spanning
                  hole 1, could not move off corner 2).
  closing_corner  a table cell of two regimes (nearest mode) whose nearest corner's command
                  does not close the planned pair where its vertex projects past its
                  surface's end: the heaviest feasible corner whose command does
                  (runtime/corners.py). The single peg at 10 cm/s, wrench monitor: 26 -> 30
                  of 30 (its bottom on the hole's corner, b just past it, was pushed along
                  the top and jammed).
  regain_move     an unplanned loss of contact that lasts longer than the time to travel
                  2 mm at the commanded speed (20 ms to `regain` s; 5 ms at 150 cm/s was
                  measured to turn brief bounces into impacts) or, where that floor is
                  longer than 2 mm of travel (above 100 mm/s), once a lost pair is
                  REGAIN_GAP (1 mm) apart: a guarded move back onto the last contact
                  state's pairs, along the sum of the directions that close each pair's
                  segment distance fastest, at the approach-speed cap (needs the contact
                  model: run.build_controller passes it; without it, as below). The table
                  source has the cap tabulated (compiler/tables/regain.py).
  regain_brake    a regain move (or the seat's) whose part, by its last two poses, moves
                  along the move faster than the capped speed: the command is lowered by
                  the excess, not below zero (runtime/regain.py: the wrist's spring
                  carried parts that start at rest back onto the fixture at 50-54 N).
  approach_brake  the same brake on a capped command before any contact (a part started at
                  rest lags the command; it met a fixture at the box's edge at 2x touch).
  lost_contact    no contact after a contact was made (a bounce, or the part dropped off
                  an edge into the hole): the command of the state the plan is in, at the
                  current q: the last contact state if its planned transition is a gain
                  (its command presses toward its contacts, the preload), or the target of
                  its planned loss (that loss has happened). Outside that state's grid, or
                  without such a state (the task started in contact and lost it at once):
                  keep the last command for up to `regain` s, then hold still.
"""
from __future__ import annotations

from math import inf

from .loading import PRELOAD, spread_cap, wind_up
from .records import Command, Decision, Observation, Plan, _NOTHING, _decision
from .sources import TableSource, _SourceField
from .ahead import LossAhead
from .corners import CornerChoice
from .entry import AlignedEntry
from .regain import RegainMoves
from .seat import FREE_ANGLE, GuardedSeat
from .stopping import SEAT_FLOOR, SEAT_TIME, _Stopping, goal_turn_cap, seat_time
from .tableset import stand_in

__all__ = ["Command", "Decision", "FREE_ANGLE", "Observation", "Plan", "SEAT_FLOOR",
           "SEAT_TIME", "NetController", "TableSource", "table_controller", "_Stopping",
           "_decision"]

BACKOFF = 0.02       # s of reversing after an unknown state (unknown_state, no_command)
_STILL = (0.0, 0.0, 0.0)   # the part's velocity before a second observation (decide)
REGAIN = 0.05        # s of keeping the last command after losing contact (lost_contact)
REGAIN_AFTER = 2.0   # mm of travel off contact before the geometric regain (regain_move)
REGAIN_FLOOR = 0.02  # s: but never sooner (a brief bounce is not a loss)
REGAIN_GAP = 1.0     # mm: or as soon as a lost pair is this far apart (at 150 cm/s the floor
#                      alone let the part follow a table 30 mm off its manifold)


class NetController(AlignedEntry, GuardedSeat, RegainMoves, CornerChoice, LossAhead,
                    _Stopping):
    """The discrete-event executor: the one decision rule for every command source."""

    def __init__(self, plan: Plan, source, speed: float, backoff: float = BACKOFF,
                 regain: float = REGAIN, lead: float = 0.0, model=None, cap_pairs=None,
                 localiser=None):
        self._init_stopping(speed, plan.lever, plan.goal, plan.goal_pose, plan.goal_tolerance)
        self.plan, self.source = plan, source
        self.name = source.name
        self.backoff = backoff            # s of reversing after an unknown state
        self.regain = regain              # s of keeping the last command after losing contact
        self.lead = float(lead)           # s: the loop's delay, see the module docstring
        self._seat_time = seat_time(self.lead)   # s: the guarded seat's slow-down
        # the compile region ((lo, hi) per x, y, alpha): no command carries the part out
        self._region = (None if model is None else
                        tuple((float(lo), float(hi)) for lo, hi in model.task.region))
        self._q = (0.0, 0.0, 0.0)        # the configuration of the decision under way
        self._model = model               # ContactModel: the geometric regain (None: off)
        self._regain_cap = getattr(source, "regain_cap", None)  # tabulated, if any
        self._geom = None                 # its scalar geometry, built on first use
        self._cap_pairs = cap_pairs       # pairs the regain's approach-speed cap checks
        self._regain_delay = max(REGAIN_FLOOR, min(regain, REGAIN_AFTER / max(self.speed, 1e-9)))
        # where the floor is longer than REGAIN_AFTER of travel (above 100 mm/s), a lost
        # pair's distance ends the wait instead (below it, an earlier regain turned the
        # single peg's slow wrench-monitored runs into limit cycles at the hole's mouth)
        self._regain_gap = (REGAIN_GAP if REGAIN_AFTER / max(self.speed, 1e-9) < REGAIN_FLOOR
                            else inf)
        self._policy, self._targets = plan.policy, plan.targets
        self._to_goal = {t: m == self.goal for t, m in plan.targets.items()}
        self._subs: dict = {}             # stand_in() per marking seen (a pure function)
        self._covers = source.covers
        self._field_of = getattr(source, "field", None) or (
            lambda marking, transition: _SourceField(source, marking, transition))
        self._routes: dict = {}           # marking -> _route(marking, its transition)
        # policy marking -> (S & T, S | T) when its planned transition is a multi-pair event
        # S -> T (the markings in between are that event under way), else None
        self._multi = {m: _between(m, plan.targets.get(t)) for m, t in plan.policy.items()}
        # s: the goal turn's allowance grows by the angle left over this (goal_turn_cap)
        self._brake_time = model.task.brake_time if model is not None else inf
        self._preload = (PRELOAD * model.task.damage_force if model is not None and PRELOAD
                         else None)       # N: the wrist force the commands stop winding up
        self.localiser = localiser        # runtime/localise.py: the calibration estimate
        #                                   (None: the believed frame is taken as true)
        self.speed_log = None             # a list: each decision appends (t, the table cell's
        #                                   cap, with the delay's, with the estimate's spread;
        #                                   mm/s, None off the table path): tools/cap_time.py
        self.reset()

    def reset(self):
        super().reset()
        self._backoff_until = -1.0
        self._reverse = (0.0, 0.0, 0.0)
        self._backing = False
        self._lost_since = None
        self._kept = (0.0, 0.0, 0.0)
        self._prev_pose = None            # (x, y, alpha, t) of the last observation
        self._moved = _STILL              # the part's velocity from the last two (decide)
        self._off_since = None            # s: when an unplanned loss of contact began
        self._touched = False             # any contact seen yet (no contact before it is the
        #                                   approach, after it a loss)
        self._last_contact = None         # the last marking with contact that had a command
        start = self.plan.start
        if start and start in self._policy and not self._covers(frozenset()):
            # the task starts in contact and the plan has no approach: no contact read at
            # the start is a contact lost (a resting contact the wrench monitor cannot see)
            self._touched, self._last_contact = True, start
        self._acting = None               # the policy marking whose command was sent last
        self._reset_entry()
        if getattr(self, "localiser", None) is not None:
            self.localiser.reset()

    def expected(self, marking):
        """The marking the controller is steering toward from `marking` (None off-plan)."""
        tname = self.plan.policy.get(marking)
        return None if tname is None else self.plan.targets.get(tname)

    def decide(self, obs: Observation) -> Decision:
        """The decision for an observation in the robot's (believed) frame. With a
        localiser: its estimate updated from the observation's contact state, the rule
        applied in the fixture's frame as estimated, the command turned back."""
        if self.speed_log is not None:
            self.speed_log.append((obs.t, None, None, None))   # not a table-path decision
        q, t, prev = obs.q, obs.t, self._prev_pose
        # the part's velocity from the last two poses, in the robot's frame (a localise
        # update moves the corrected pose, not this): the regain move's brake (regain.py)
        if prev is not None and t > prev[3]:
            dt = t - prev[3]
            self._moved = ((float(q[0]) - prev[0]) / dt, (float(q[1]) - prev[1]) / dt,
                           (float(q[2]) - prev[2]) / dt)
        else:
            self._moved = _STILL
        self._prev_pose = (float(q[0]), float(q[1]), float(q[2]), float(t))
        loc = self.localiser
        if loc is None:
            return self._decide(obs)
        loc.update(obs.marking, obs.q, obs.t)
        self._moved = loc.to_corrected(self._moved)
        seen = Observation(obs.marking, loc.correct(obs.q), obs.t, loc.to_corrected(obs.qdot),
                           loc.to_corrected(obs.wrench))
        d = self._decide(seen)
        return _decision(loc.to_belief(d.qdot), d.transition, d.mode)

    def _decide(self, obs: Observation) -> Decision:
        # the rule of the module docstring, in Python floats (a numpy call on a 3-vector
        # costs ~1 us; tests/test_fast_decision.py holds it to the numpy formulation it
        # replaced). The fast path is the exported C (export/, `table-c`), checked against
        # this one bit for bit: keep it the clear reference
        marking, q = obs.marking, obs.q
        self._q = (float(q[0]), float(q[1]), float(q[2]))
        if self.goal <= marking or (self._seating and marking <= self.goal):
            d = self._at_goal(marking, q)
            if d is not None:
                return d
        else:
            self._seating = False
        policy = self._policy
        mode = None
        if not marking and self.plan.entry is not None and self._entry_due():
            return self._entry_move()
        if marking:
            self._touched = True
            self._entry_phase = None
            if marking not in policy:
                span = self._multi.get(self._acting)
                if span is not None and span[0] <= marking <= span[1]:
                    self._count("in_progress")
                    marking, mode = self._acting, "in_progress"
                else:
                    sub = self._subs.get(marking, False)
                    if sub is False:
                        sub = self._subs[marking] = stand_in(marking, self.plan.cost_to_go)
                    if sub is not None:
                        self._count("subset_state")
                        marking, mode = sub, "subset"
        elif self._touched and self._last_contact is not None:
            self._count("lost_contact")
            if self._model is not None:
                if self._off_since is None:
                    self._off_since = obs.t
                elif (obs.t - self._off_since > self._regain_delay
                      or (self._regain_gap != inf
                          and self._gap(self._last_contact, q) > self._regain_gap)):
                    return self._regain_toward(self._last_contact, q)
            marking, mode = self._last_contact, "regain"
        if obs.marking:
            self._off_since = None
        route = self._routes.get(marking)
        if route is None:
            tname = policy.get(marking)
            if tname is None or not self._covers(marking):
                return self._regain(obs.t) if not marking else self._back_off(obs.t, "unknown_state")
            route = self._routes[marking] = self._route(marking, tname)
        if mode is None and marking:
            ahead = self._loss_ahead(marking, route, q)
            if ahead is not None:
                marking, route = ahead
        tname, field, contact, pair = route
        if marking and mode != "regain":
            self._last_contact = contact
            self._acting = marking
        x, y, a = float(q[0]), float(q[1]), float(q[2])
        lead = self.lead
        if lead > 0.0:
            # the delay: the command in force carries the part on for `lead` s before this
            # one acts; cap the speed for where that leaves it too (the field answers the
            # cap there with the command: vpred)
            lx, ly, la = self._last
            px, py, pa = x + lx * lead, y + ly * lead, a + la * lead
            cmd = field.command_at(x, y, a, px, py, pa)
        else:
            cmd = field.command_at(x, y, a)
        if cmd is None:
            return self._back_off(obs.t, "no_command")
        ux, uy, ua, vmax, cmode, clamped, vpred = cmd
        if cmode == "nearest" and pair is not None:
            alt = self._closing_corner(field, pair, x, y, a, ux, uy, ua)
            if alt is not None:
                ux, uy, ua, vmax = alt
        cell = vmax
        if vpred < vmax:
            vmax = vpred
        lagged = vmax
        if self.localiser is not None:
            vmax = self._spread_cap(vmax, (x, y, a), (ux, uy, ua / self.lever))
        if self.speed_log is not None:
            self.speed_log[-1] = (obs.t, cell, lagged, vmax)
        if clamped:
            if not marking and self._touched:
                return self._regain(obs.t)
            self._count("outside_grid")
        if not (ux or uy or ua):
            return self._back_off(obs.t, "no_command")
        if cmode == "nearest":
            self._count("nearest_node")
        # u (unit, u-space) -> qdot at the commanded speed, or the approach-speed cap when
        # that is lower (counted as `slowed`)
        speed = self.speed
        if vmax < speed:
            speed = vmax
            self._count("slowed")
            if not marking:                      # before any contact: approach_brake
                speed = self._braked(speed, ux, uy, ua, "approach_brake")
        mode = mode or cmode                     # subset | regain | the source's
        if marking and self._preload is not None:
            ux, uy, ua = self._wind_up(marking, q, ux, uy, ua, obs.wrench)
        if self._to_goal.get(tname):
            turned = self._goal_turned(speed, ua, a)
            if turned < speed:
                speed = turned
                self._count("goal_turn")
        return self._put((ux * speed, uy * speed, ua / self.lever * speed), tname, mode)

    def _goal_turned(self, speed, ua, a) -> float:
        """mm/s: `speed` of a command bound for the goal (unit turn ua, u-space, at angle
        a) lowered by the goal turn (runtime/stopping.py goal_turn_cap); unchanged
        without a goal tolerance."""
        if self._tol is None:
            return speed
        turned = goal_turn_cap(speed, ua, self.lever, self._tol[2], self.lead,
                               abs(a - self._goal[2]), self._brake_time)
        return turned if turned < speed else speed

    def _route(self, marking, tname) -> tuple:
        """What decide needs of a policy marking the source covers, fixed by the plan:
        (its transition, its field, the last contact state it leaves: itself, or the
        target of its planned loss)."""
        target = self._targets.get(tname, _NOTHING)
        contact = target if target < marking and target in self._policy else marking
        gained = target - marking
        pair = (self._model.index.get(next(iter(gained))) if len(gained) == 1
                and self._model is not None and target > marking else None)
        return tname, self._field_of(marking, tname), contact, pair

    def _geometry(self):
        """The contact model's scalar geometry (compiler/synthesis/scalar_geometry.py), built once."""
        if self._geom is None:
            from compiler.synthesis.scalar_geometry import geometry     # numpy-free, no cvxpy
            self._geom = geometry(self._model)
        return self._geom

    def _scalar_cap(self, q, unit) -> float:
        """mm/s: the approach-speed cap of the unit q-velocity `unit` over the cap pairs,
        none taken as kept (compiler/synthesis/scalar_cap.py cap_one), the lower of its
        values at q and at q + the command in force x lead, no faster than the speed."""
        from compiler.synthesis.scalar_cap import cap_one              # numpy-free, no cvxpy
        geom, task, lead = self._geom or self._geometry(), self._model.task, self.lead
        x, y, a = float(q[0]), float(q[1]), float(q[2])
        lx, ly, la = self._last
        p = (x + lx * lead, y + ly * lead, a + la * lead)
        return min(cap_one(geom, _NOTHING, (x, y, a), unit, task.touch_speed,
                           task.brake_time, self._cap_pairs, ceiling=self.speed),
                   cap_one(geom, _NOTHING, p, unit, task.touch_speed, task.brake_time,
                           self._cap_pairs, ceiling=self.speed))

    def _wind_up(self, marking, q, ux, uy, ua, wrench):
        """runtime/loading.py: wind_up with this controller's geometry and preload."""
        if self._model is None:
            return ux, uy, ua
        return wind_up(self._geom or self._geometry(), marking, q, (ux, uy, ua), wrench,
                       self.lever, self._preload)

    def _spread_cap(self, cap, q, direction) -> float:
        """runtime/loading.py: spread_cap for the localiser's margin along `direction`."""
        if self._model is None:
            return cap
        return spread_cap(cap, self.localiser.margin(q, direction), self._model.task)

    def _in_region(self, qdot) -> tuple:
        """qdot with each component that carries the part out of the compile region no
        faster than its distance to the region's face over seat_time(lead): the tables are
        defined inside the region only, and the part approaches a face as the seat
        approaches its box, never crossing it (outside, the component turns back, no
        faster than it came: no command is faster than the commanded speed).
        Counted as `in_region` where it acts."""
        q, T, out, hit = self._q, self._seat_time, list(qdot), False
        for i in range(3):
            lo, hi = self._region[i]
            v = out[i]
            if v > 0.0:
                lim = (hi - q[i]) / T
                if v > lim:
                    out[i], hit = (lim if lim > -v else -v), True
            elif v < 0.0:
                lim = (lo - q[i]) / T
                if v < lim:
                    out[i], hit = (lim if lim < -v else -v), True
        if hit:
            self._count("in_region")
            return out[0], out[1], out[2]
        return qdot

    def _put(self, qdot, transition, mode) -> Decision:
        if self._region is not None:
            qdot = self._in_region(qdot)
        if mode not in ("regain", "hold"):
            self._lost_since = None
        if mode not in ("backoff", "hold"):
            self._backing = False
        return super()._put(qdot, transition, mode)


def _between(source, target):
    """(source & target, source | target) of a multi-pair event, None for one pair."""
    if target is None or len(source ^ target) < 2:
        return None
    return source & target, source | target


def table_controller(tables, speed: float, **kw) -> NetController:
    """The table-driven executor (numpy only)."""
    return NetController(Plan.of(tables), TableSource(tables), speed, **kw)
