"""The online command source: the max-min problem solved at the current q, every decision.

The paper's way (it solved its problem with a simplex method while the robot moved). Three
solvers, all making the same decision as the compiled tables -- the same discrete control,
relaxation, kept contacts, posture step, time-to-event guard and approach-speed cap:
  exact     the exact min-norm enumeration of compiler/synthesis (single-instance path);
  daqp      an embedded-control QP solver (DAQP) for every optimisation step;
  clarabel  cvxpy + Clarabel, as a user of a modelling language would build it.
Which configuration is outside the region is judged on the same grid boxes as the tables'
(so `outside_grid` and the lost-contact rule mean the same in both sources), and the
problem is solved at q's projection onto the state's contact manifold, as every table node
is (the command of the nearest configuration where the state occurs).

Measured on the dual peg with the same fixed 5.3 ms decision time (the cvxpy controller's
median here) and a 2 ms interface, 37 and 150 cm/s, 20-45 deg, 4 seeds: the tables inserted
in 22 of 24 trials, online-exact in 17 of 24 solving at q and 19 of 24 at its projection.
Taking the approach-speed cap as the minimum over the table cell's corners, as the
interpolated tables do, gave 17 of 24: the tables' conservative cap is not what separates
them. The spread between seeds is of the same order as these differences.

With the force bound (the single peg) the cap also bounds the commands still in flight:
the robot follows the last interface-delay-plus-ramp of them when a pair lands. Without
it online-exact inserted 78 of 100 at 150 cm/s (fixed 3 us decision; 22 landings at
59-102 N against 50 N) where the tables inserted 100; with the tables' cap and its own
command it inserted 100, so the command was not the difference. The tables' cell minimum
spans the commands on both sides of a regime boundary, which is what the in-flight bound
gives the online source: 100 of 100 with it (docs/experiments.md).

This module imports the compiler's solver (and, for clarabel, cvxpy) when a source is built:
the table path (runtime/executor.py, runtime/tableset.py) never imports it.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from .executor import Command

IN_FLIGHT_SAME = 0.9995   # cos of ~1.8 deg: an in-flight command this close to one already
#                           bounded is not bounded again (the cap is smooth in the command)

SOLVERS = {"online": "clarabel", "online-exact": "exact", "online-daqp": "daqp"}


class OnlineSource:
    """Commands solved at q now; `name` is the controller's name in reports."""

    def __init__(self, tables, task, model, net, solver: str, pairs=None, recoverable=(),
                 ceiling: float = float("inf"), in_flight: int = 0):
        from compiler.synthesis import scalar
        from compiler.synthesis.controls import discrete_control
        from compiler.synthesis.pipeline import online

        if solver not in SOLVERS.values():
            raise ValueError(f"unknown online solver {solver!r} ({', '.join(SOLVERS.values())})")
        self.name = next(k for k, v in SOLVERS.items() if v == solver)
        self.solver = solver
        self.task, self.model, self.net = task, model, net
        self.recoverable = frozenset(recoverable)
        self.pairs = pairs
        # mm/s: the controller never commands more, so the cap is computed as min(cap,
        # ceiling) -- the same speed, without examining the pairs too far to matter
        self.ceiling = float(ceiling)
        self._boxes = {m: (e.table.lo, e.table.hi) for m, e in tables.entries.items()}
        # the geometry of one configuration in scalar code (compiler/synthesis/scalar.py:
        # the same arithmetic as the vectorised contact model, tested against it)
        self._geom = scalar.geometry(model)
        self._cap_one, self._project_one = scalar.cap_one, scalar.project_one
        # with the force bound the cap also bounds the last `in_flight` commands (see above)
        on = in_flight > 0 and self._geom.impedance is not None
        self._in_flight = deque(maxlen=int(in_flight)) if on else None
        self._control_of = discrete_control
        self._controls: dict = {}
        # everything but the decision's own data bound once (for clarabel: every cvxpy
        # problem canonicalised now, not inside the loop)
        rows = [len(net.place_enabled(m)) for m in tables.policy]
        self._solve = online(model, task.lever, solver, recoverable=self.recoverable,
                             max_rows=max(rows, default=1))

    def covers(self, marking) -> bool:
        return marking in self._boxes

    def command(self, marking, transition, q) -> Command | None:
        q = np.asarray(q, float)
        lo, hi = self._boxes[marking]
        clamped = bool(np.any(q < lo - 1e-9) or np.any(q > hi + 1e-9))
        control = self._controls.get((marking, transition))
        if control is None:
            control = self._controls[marking, transition] = self._control_of(
                self.net, marking, self.net.by_name[transition])
        # the command of the nearest configuration where the state occurs, as every table
        # node holds (compiler/tables/grid.py projects each node onto its state's manifold)
        qs = np.array(self._project_one(self._geom, marking, q.tolist())) if marking else q
        res = self._solve(control, qs)
        if not np.any(res.u):
            return None
        cap = self._cap(marking, qs, res.qdot)
        if self._in_flight is not None:
            self._in_flight.append(tuple(float(v) for v in res.qdot))
        return Command(np.asarray(res.u, float), cap, "solver", clamped)

    def cap(self, marking, transition, q, u) -> float:
        """mm/s: the approach-speed cap at q for the unit command u (no new solve)."""
        u = np.asarray(u, float)
        return self._cap(marking, np.asarray(q, float), np.array([u[0], u[1], u[2] / self.task.lever]))

    def _cap(self, marking, q, qdot) -> float:
        """The cap at q for qdot and, with the force bound, for the commands in flight."""
        q = tuple(float(v) for v in q)
        qdot = tuple(float(v) for v in qdot)
        cap = self._cap_one(self._geom, marking, q, qdot, self.task.touch_speed,
                            self.task.brake_time, self.pairs, ceiling=self.ceiling)
        if self._in_flight:
            seen = [qdot]
            for old in reversed(self._in_flight):
                if any(_cos(old, v) > IN_FLIGHT_SAME for v in seen):
                    continue
                seen.append(old)
                cap = min(cap, self._cap_one(self._geom, marking, q, old,
                                             self.task.touch_speed, self.task.brake_time,
                                             self.pairs, ceiling=cap))
        return float(cap)


def _cos(a, b) -> float:
    """Cosine of the angle between two commands (q-dot 3-tuples, plain floats: this runs
    for every pair of in-flight commands at every decision)."""
    na = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
    nb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2]
    if not (na > 0.0 and nb > 0.0):
        return 1.0
    return (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / math.sqrt(na * nb)
