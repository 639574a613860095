"""The executor's look one state ahead at a planned loss (the `loss_ahead` event of
runtime/executor.py): a mixin of NetController.

A state S whose planned transition only loses contacts (S -> T, T a proper subset of S, T
in the policy) is left for T, whose own command comes next. Where T's command at q, inside
T's grid, already opens every pair the loss drops, and opens them faster than S's own
command (each at the speed the rule sends it: the cell's cap, the goal turn's), it makes
the planned loss itself and goes on toward T's target: the rule follows T's command at
once.

Why: S's command is solved to make the loss while keeping every other transition of S off,
and it may have to push where the loss comes slowly. On the dual peg, {2-e, a-11} plans to
lose e from corner 2 (t59) by moving left, toward wall 12, at the cap of b landing there
(104-112 mm/s): the part stood still on corner 2 for 15-30 ms while the wrist unwound its
preload. {a-11}'s goal turn rights the leg about a, which opens 2-e at 138-141 mm/s and
lands b on the bottom. At 150 cm/s, 90 seeds: 0.334 -> 0.316 s (contact monitor), 0.355 ->
0.338 s (wrench), with the pose known 0.299 -> 0.277 s, the successes unchanged
(docs/results.md, the loss made by the next command). Why faster and not only opening:
on the inclined slot, {c-9}'s command opens b-6 from {b-6, c-9} too, but slowed by the
goal turn to 56-86 mm/s of opening against the planned command's 299; following it, b-6
was never lost and the slot at 150 cm/s took 0.278 -> 0.295 s.

In Python floats on the contact model's scalar geometry (compiler/synthesis/scalar_geometry.py),
which the exported C mirrors (deca_rule.c loss_ahead).
"""
from __future__ import annotations

from math import cos, inf, sin

from .corners import CLOSING_EPS


class LossAhead:
    """NetController's look ahead at a planned loss (needs: _model, _geom, _geometry,
    lever, speed, _covers, _policy, _routes, _route, _to_goal, _goal_turned, _count).
    Without a contact model: off."""

    def _loss_ahead(self, marking, route, q):
        """(T, T's route) when `marking`'s planned transition is a loss to the policy
        marking T (its route's contact) and T's command at q, inside T's grid, opens every
        pair of marking - T (by more than CLOSING_EPS per mm of command) faster than
        marking's own command does, each at the speed the rule sends it (the cell's cap,
        the goal turn's); else None."""
        target = route[2]
        if target == marking or self._model is None or not self._covers(target):
            return None
        ahead = self._routes.get(target)
        if ahead is None:
            ahead = self._routes[target] = self._route(target, self._policy[target])
        x, y, a = float(q[0]), float(q[1]), float(q[2])
        cmd = ahead[1].command_at(x, y, a)
        if cmd is None or cmd[5]:                    # no command, or q outside T's grid
            return None
        geom = self._geom or self._geometry()
        c, s = cos(a), sin(a)
        grads = []
        for p in sorted(marking - target):
            i = geom.index.get(p)
            if i is None:
                return None
            grads.append(geom.segment(i, c, s, x, y)[1])
        rate = _opening(grads, cmd, self.lever)
        if not rate > CLOSING_EPS:
            return None
        own = route[1].command_at(x, y, a)
        mine = 0.0 if own is None else (_opening(grads, own, self.lever)
                                        * self._sent_speed(route[0], own, a))
        if not rate * self._sent_speed(ahead[0], cmd, a) > mine:
            return None
        self._count("loss_ahead")
        return target, ahead

    def _sent_speed(self, tname, cmd, a) -> float:
        """mm/s: the speed the rule sends a command of transition `tname` at angle a:
        the commanded speed, the cell's cap, the goal turn's (executor._decide)."""
        speed = self.speed
        if cmd[3] < speed:
            speed = cmd[3]
        if self._to_goal.get(tname):
            speed = self._goal_turned(speed, cmd[2], a)
        return speed


def _opening(grads, cmd, lever) -> float:
    """The slowest rate (mm per mm of command) at which the unit command cmd opens the
    pairs of segment-distance gradients `grads`."""
    ux, uy, ua = cmd[0], cmd[1], cmd[2]
    rate = inf
    for gx, gy, ga in grads:
        r = gx * ux + gy * uy + ga * ua / lever
        if r < rate:
            rate = r
    return rate
