"""The industrial blind-search peer: guarded approach, spiral search, compliant insertion.

What an integrator programs when the fixture's pose error exceeds the clearance: move
toward the believed goal until a contact force, press and sweep an Archimedean spiral over
the contact surface until the part drops in, insert compliantly. deca is planar (x, y,
alpha): the contact surface's "plane" is one line across the insertion axis, so the spiral
runs in the 2-D space (s, l alpha) -- s the position across the insertion axis, l alpha the
orientation scaled by the task's lever -- and searches position and orientation error
together. Phases, each counted in `events`:
  retreat, align  the compliance peer's (a ComplianceController at V, runtime/compliance.py);
  approach  along the axis toward the goal at v_a, ramped up at `ramp`, (s, l alpha) held
          at the entry by the tracking law below; from `arm` s on, a wrist force along the
          axis F_ax (F = -wrench: what the environment pushes back with) above F_contact is
          the contact, its level recorded; reaching `depth` from the goal, the part is in;
  spiral  press: q_ax' = clip(a_i (F_press - F_ax), +-v_a); (s, l alpha) track the spiral
          r = pitch theta / 2 pi about the contact point, each clipped to its half-width:
          command = feedforward + (target - q) / tau, at most v_s. Past the radius budget it
          holds still (a failed search: the Judge declares the timeout). `depth` past the
          contact level is a drop;
  insert  the compliance peer's insert phase (q' = v_nominal + A F) run by a second
          ComplianceController at v_a (the bottom's depth is as uncertain as the fixture: a
          guarded move; its gain a_i), aimed at the goal along the axis and in angle and,
          across it, from where the part is: a goal off the opening's middle (entry_opening's
          shift: the single peg flush on its right wall) is pushed toward its wall by
          |shift| + c until a goal contact, and then, for `settle` s after each, turned onto
          it about that contact (a wall corner on the part's side turns the leading end in,
          a part corner on the wall the trailing end): the believed angle is off by the
          calibration's, and a push at the grip alone tilts the part off the wall about the
          mouth's corner. A centred goal goes straight down.
The shared goal rule (runtime/stopping.py) decides the stop; its seat, with the goal's
contacts made, moves along the axis only (across it and in angle the belief is off by the
calibration error, which this peer does not estimate), and a goal contact lost while
seating returns to the phase (seating on would head for the believed box).
The rule (from the task, the commanded speed V and the loop delay T, never per trial; k
the wrist stiffness, m the mass, zeta the wrist damping ratio, w_n = sqrt(k / m)):
  c        clearance per side: entry_opening's, else the goal tolerance across the axis;
  v_a      min(V, touch_speed, IMPACT_SHARE F_damage / (m / 1 ms + 2 zeta sqrt(k m) + k T)):
           compiler/synthesis/impact.py's landing force for one point contact;
  ramp     RAMP_SHARE F_contact / m; arm = max(v_a / ramp, settle), settle = SETTLE_LAGS /
           (zeta w_n): the approach's own wrist force (its acceleration, the align's ringing)
           is below the threshold when the test starts;
  forces   F_press = PRESS_SHARE F_damage, F_contact = CONTACT_SHARE F_press;
  pitch    PITCH_SHARE c: the part fits within about c / sqrt 2 of the hole in (s, l alpha),
           a disk every turn cuts along a chord >= 1.17 c;
  v_s      min(V, c / t_fall, v_a) / sqrt 2, t_fall = sqrt(2 c m / F_press): the tip corners
           move at up to sqrt 2 v_s (s' plus the angle's sweep), must fall c while crossing c
           of the window, and meet a wall no faster than a landing;
  theta'   min(v_s / sqrt(r^2 + (pitch / 2 pi)^2), w_max), w_max = BANDWIDTH_SHARE w_n (the
           part follows the grip); tau = max(1 / w_max, T / STABILITY);
  box      half-widths (b_s + c, b_l + c), b_s = calibration across the axis + calibration
           angle x |goal along the axis| (the rotation about frame a's origin moves the
           goal), b_l = l x calibration angle; the radius budget ||(b_s, b_l)|| + c;
  depth    b_l + 2c: turning by l alpha <= b_l + c about a contact lowers frame b <= b_l + c.
At T = 3.5 ms (1 ms tick, 2 ms interface, half a servo cycle): dual peg c 0.4 mm (goal
tolerance), v_a 85 mm/s, F 10 / 20 N, pitch 0.32 mm, v_s 60 mm/s, w_max 50 rad/s, tau 20 ms,
half-widths 2.73 / 1.65 mm, radius 3.05 mm (9.5 turns), depth 2.05 mm, arm 43 ms; single peg
c 1 mm, shift -1 mm, v_a 168 mm/s, F 5 / 10 N, pitch 0.8 mm, v_s 119 mm/s, w_max 112 rad/s,
tau 8.9 ms, half-widths 3.63 / 1.55 mm, radius 3.69 mm (4.6 turns), depth 2.55 mm, arm 19 ms.
On the dual peg at the goal's orientation both legs land at once on the top ({3-n, 6-p,
b-14, d-18} for +x errors, {2-n, 7-p, a-10, c-14} for -x) -- and upright is the one
orientation at which both legs can enter, so the search must visit it with x still off.
That four-pair marking is a dead end of the one-contact-at-a-time net, not of the physics:
the Judge ends only controllers on the net there (runtime/outcome.py), and this peer slides
on: it inserts at 37 cm/s for +1, +2 and -2 mm in x in 2.2-2.4 s of the 2.6 s budget (-1 mm
and 5 mm time out) and runs out of the 1.4 s budget at 150 cm/s.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import cos, hypot, pi, sin, sqrt

import numpy as np

from compiler.synthesis.impact import IMPACT_SHARE, IMPACT_WINDOW

from .compliance import STABILITY, ComplianceController, entry_opening
from .records import Decision, Observation
from .stopping import SEAT_TIME, _Stopping

PRESS_SHARE = 0.2        # of the damage force: the force the spiral presses with
CONTACT_SHARE = 0.5      # of the press force: the approach's contact threshold
PITCH_SHARE = 0.8        # of the clearance per side: the spiral's pitch (below c)
RAMP_SHARE = 0.5         # of the contact threshold: the approach's accelerating force m a
BANDWIDTH_SHARE = 0.5    # of the wrist's natural frequency: the spiral's angular-rate bound
SETTLE_LAGS = 3.0        # wrist lags 1 / (zeta w_n): its ringing decays to e^-3


@dataclass(frozen=True)
class SearchRule:
    """The search's parameters (mm, rad, s, N) by the module docstring's rule."""

    clearance: float     # mm per side
    shift: float         # mm: the opening's middle from the goal, across the axis
    v_approach: float    # mm/s
    ramp: float          # mm/s^2: the approach's acceleration
    f_contact: float     # N
    f_press: float       # N
    arm: float           # s: the contact test starts this long into the approach
    settle: float        # s: the wrist's settling time
    pitch: float         # mm per turn in (s, l alpha)
    v_search: float      # mm/s: the (s, l alpha) command's speed bound
    omega_max: float     # rad/s of theta
    tau: float           # s: tracking time constant
    half: tuple          # (mm, mm): clip half-widths in s and l alpha
    radius: float        # mm: the radius budget
    depth: float         # mm: drop threshold past the contact level


def guarded_speed(task, speed: float, stiffness: float, loop_delay: float) -> float:
    """v_a (mm/s): the landing force model for one point contact (module docstring)."""
    m, k = task.mass, stiffness * 1e3                      # kg, N/m
    kappa = m / IMPACT_WINDOW + 2.0 * task.wrist.damping_ratio * sqrt(k * m) + k * loop_delay
    return min(speed, task.touch_speed, IMPACT_SHARE * task.damage_force / kappa * 1e3)


def search_rule(task, axis: int, entry_along: float, speed: float, stiffness: float,
                loop_delay: float) -> SearchRule:
    """The rule for a part entering along `axis` from entry_along (mm)."""
    opening = entry_opening(task, axis, entry_along)
    shift, c = opening if opening is not None else (0.0, float(task.goal_tolerance[1 - axis]))
    m, w_n = task.mass, sqrt(stiffness * 1e3 / task.mass)  # kg, rad/s
    v_a = guarded_speed(task, speed, stiffness, loop_delay)
    f_press = PRESS_SHARE * task.damage_force
    f_contact = CONTACT_SHARE * f_press
    t_fall = sqrt(2.0 * c * 1e-3 * m / f_press)            # s
    w_max = BANDWIDTH_SHARE * w_n
    ramp = RAMP_SHARE * f_contact / m * 1e3                # mm/s^2
    settle = SETTLE_LAGS / (task.wrist.damping_ratio * w_n)
    cal = task.calibration
    b_s = cal[1 - axis] + cal[2] * abs(task.goal_pose[axis])
    b_l = task.lever * cal[2]
    return SearchRule(c, shift, v_a, ramp, f_contact, f_press, max(v_a / ramp, settle), settle,
                      PITCH_SHARE * c, min(speed, c / t_fall, v_a) / sqrt(2.0), w_max,
                      max(1.0 / w_max, loop_delay / STABILITY), (b_s + c, b_l + c),
                      hypot(b_s, b_l) + c, b_l + 2.0 * c)


def spiral_point(pitch: float, theta: float, rate: float = 0.0):
    """The spiral's offset (mm, mm) in (s, l alpha) at angle theta (rad), r = pitch theta /
    2 pi, and its velocity (mm/s, mm/s) at theta' = rate."""
    b = pitch / (2.0 * pi)
    r, c, s = b * theta, cos(theta), sin(theta)
    return (r * c, r * s), (rate * (b * c - r * s), rate * (b * s + r * c))


class SpiralController(_Stopping):
    """Guarded approach, spiral search, compliant insertion (see the module docstring)."""

    name = "spiral"

    def __init__(self, tables, task, speed: float, stiffness: float, loop_delay: float):
        self._init_stopping(speed, tables.lever, tables.goal, tables.goal_pose,
                            tables.goal_tolerance)
        self.guide = ComplianceController(tables, task, speed, stiffness, loop_delay)
        self.inserter = ComplianceController(
            tables, task, guarded_speed(task, speed, stiffness, loop_delay), stiffness,
            loop_delay)
        self.task, self.stiffness, self.loop_delay = task, stiffness, loop_delay
        self.axis, self.cross = self.guide.axis, 1 - self.guide.axis
        along = self.goal_pose[self.axis] - task.initial_pose[self.axis]
        self.dir = 1.0 if along >= 0 else -1.0
        self._corners = {v for p in task.workpiece.polygons for v in p.vertex_labels}
        self.rule = self.phase = None

    def reset(self):
        super().reset()
        self.guide.reset()
        self.inserter.reset()
        self.phase = None

    def expected(self, marking):
        return None

    def _seat_free(self, marking, q, ex, ey, ea) -> tuple:
        """The seat with the goal's contacts made: along the axis only (module docstring)."""
        err = [0.0, 0.0, 0.0]
        err[self.axis] = (ex, ey)[self.axis]
        return tuple(err)

    def decide(self, obs: Observation) -> Decision:
        if not self.goal <= obs.marking:
            self._seating = False          # a goal contact lost: back to the phase
        done = self._at_goal(obs.marking, obs.q)
        if done is not None:
            return done
        q = np.asarray(obs.q, float)
        if self.phase in (None, "retreat", "align"):
            d = self.guide.decide(obs)
            if self.guide.phase != "insert":
                self.phase = self.guide.phase
                self._count(self.phase)
                return d
            self._start_approach(obs)
        d = None
        if self.phase == "approach":
            d = self._approach(obs, q)
        if d is None and self.phase == "spiral":
            d = self._spiral(obs, q)
        if d is not None:
            return d
        if self.phase == "exhausted":
            self._count("exhausted")
            return self._send((0.0, 0.0, 0.0), None, "hold")
        return self._insert(obs, q)

    def _start_approach(self, obs):
        entry = self.guide.entry
        self.rule = search_rule(self.task, self.axis, float(entry[self.axis]), self.speed,
                                self.stiffness, self.loop_delay)
        self.phase, self._t0 = "approach", obs.t
        self._hold_at = (float(entry[self.cross]), self.lever * float(entry[2]))

    def _to_go(self, q) -> float:
        """mm along the axis from q to the goal."""
        return self.dir * (self.goal_pose[self.axis] - q[self.axis])

    def _push(self, wrench) -> float:
        """N: the environment's push back along the axis, against the approach."""
        return self.dir * float(wrench[self.axis])

    def _track(self, q, s, la, vs=0.0, vl=0.0) -> list:
        """(x', y', alpha') tracking (s, l alpha) moving at (vs, vl), at most v_search."""
        su, lu = q[self.cross], self.lever * q[2]
        cmd = (vs + (s - su) / self.rule.tau, vl + (la - lu) / self.rule.tau)
        k = min(1.0, self.rule.v_search / max(hypot(*cmd), 1e-12))
        qdot = [0.0, 0.0, k * cmd[1] / self.lever]
        qdot[self.cross] = k * cmd[0]
        return qdot

    def _approach(self, obs, q):
        rule = self.rule
        if self._to_go(q) <= rule.depth:
            self._begin_insert()
            return None
        if obs.t - self._t0 >= rule.arm and self._push(obs.wrench) > rule.f_contact:
            self.level = float(q[self.axis])
            self._centre = (float(q[self.cross]), self.lever * float(q[2]))
            self._theta, self._t, self.phase = 0.0, obs.t, "spiral"
            return None
        v = min(rule.v_approach, rule.ramp * (obs.t - self._t0), self._to_go(q) / SEAT_TIME)
        qdot = self._track(q, *self._hold_at)
        qdot[self.axis] = self.dir * v
        self._count("approach")
        return self._send(qdot, None, "comply")

    def _spiral(self, obs, q):
        rule = self.rule
        if self.dir * (q[self.axis] - self.level) > rule.depth:
            self._begin_insert()
            return None
        b = rule.pitch / (2.0 * pi)
        r = b * self._theta
        rate = min(rule.v_search / sqrt(r * r + b * b), rule.omega_max)
        self._theta += rate * max(obs.t - self._t, 0.0)
        self._t = obs.t
        if b * self._theta > rule.radius:
            self.phase = "exhausted"
            return None
        off, vel = spiral_point(rule.pitch, self._theta, rate)
        target = []
        for o, v, h, c0 in zip(off, vel, rule.half, self._centre):
            target += [c0 + o, v] if abs(o) <= h else [c0 + float(np.clip(o, -h, h)), 0.0]
        qdot = self._track(q, target[0], target[2], target[1], target[3])
        press = self.inserter.gain * (rule.f_press - self._push(obs.wrench))
        qdot[self.axis] = self.dir * float(np.clip(press, -rule.v_approach, rule.v_approach))
        self._count("spiral")
        return self._send(qdot, None, "comply")

    def _begin_insert(self):
        self.inserter.phase = self.phase = "insert"
        self._touched, self._pivot = -np.inf, None   # the last goal contact: when, which

    def _insert(self, obs, q) -> Decision:
        """The inserter's insert phase, aimed as the module docstring says."""
        rule = self.rule
        made = sorted(obs.marking & self.goal)
        if made:
            self._touched, self._pivot = obs.t, made[0]
        wall = -rule.shift
        across = wall + float(np.sign(wall)) * rule.clearance
        aim = list(self.goal_pose)
        aim[self.cross] = float(q[self.cross])
        if obs.t - self._touched > rule.settle:
            aim[self.cross] += across
        else:
            turn = (-1.0 if self.axis == 1 else 1.0) * self.dir   # the leading end across
            if self._pivot.split("-")[0] in self._corners:
                turn = -turn
            aim[2] = float(q[2]) + turn * across / self.lever
        self.inserter.goal_pose = tuple(aim)
        self._count("insert")
        return self.inserter.decide(obs)
