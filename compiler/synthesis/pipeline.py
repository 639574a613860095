"""Velocity synthesis, the one pipeline: the command for a discrete control at q.

    rows (17)-(19)  ->  keep (eq. 12)  ->  max-min (20)-(21) + relaxation
        ->  guard passes  ->  objective (posture step)  ->  preload (press)

run by both entry points: synthesize_batch (many configurations, the compiled tables) and
synthesize (one configuration: `deca velocity` and the online controllers). What differs
between them is only the *backend* that solves the two optimisation problems of the
pipeline -- the max-min with its relaxation, and the posture step:

  ExactBatch   maxmin_exact + relax_batch + best_direction, vectorised over the batch (the
               tables' solver, numpy only);
  ExactOne     the same exact answers for one instance in scalar code (fast.py): what
               synthesize(solver="exact") runs;
  Daqp         DAQP QPs for both steps (qp.py), solver="daqp";
  Clarabel     cvxpy + Clarabel per instance (reference.py), the paper-style online baseline.

Steps (each in its module, the maths with the code):
  1. rows: controls.row_vectors (orientation "segment", or "paper" for eq. (17)-(19) on h as
     printed);
  2. keep: contacts="keep" (default) solves in the tangent space of the kept contacts and
     drops their loss rows (keep.py); contacts="rows" is (17)-(20) as written -- then there
     is no guard, no posture step and no preload either: plain eq. (20);
  3. max-min + relaxation (maxmin.py, relax.py): t*, u*, the dropped rows;
  4. guard (guard.py): rows whose contact cannot close first are set aside (zeroed, not
     reported as dropped) and step 3 re-run, at most GUARD_PASSES times;
  5. objective: "posture" (default; posture.py) or "maxmin" (u* itself). The planner costs
     edges with objective="maxmin", guard=False: eq. (20)'s margins;
  6. press: the preload along the kept contacts' inward normals (keep.py).
`t` is always t*, the max-min margin of the rows used (rescaled by the preload); `feasible`
is t* > tol.
"""
from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from compiler.synthesis import scalar
from compiler.synthesis.controls import DiscreteControl, row_vectors, w_inverse
from compiler.synthesis.fast import ExactOne
from compiler.synthesis.guard import GUARD_PASSES, not_first
from compiler.synthesis.keep import PRESS, add_press, keep_rows
from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.qp import Daqp
from compiler.synthesis.posture import best_direction, posture_problem, posture_target
from compiler.synthesis.reference import TIGHT, clarabel_maxmin, clarabel_posture
from compiler.synthesis.relax import prepare, relax_batch, relax_each
from compiler.synthesis.results import BatchVelocity, VelocityResult
from compiler.synthesis.tolerances import TOL

OBJECTIVES = ("posture", "maxmin")


# --- backends --------------------------------------------------------------------------
# A backend solves, for a batch G (N, m, 3) with valid (N, m):
#   solve(G, valid) -> (t (N,), u (N, 3))            the max-min, t >= 0, u = 0 where t = 0;
#   relax(G, valid, nonrec, tol, ne) -> (t, u, dropped (N, m) bool)   relax.py's rule, for
#                                                    the instances whose full problem is
#                                                    infeasible (ne: enabling rows, kept);
#   posture(c, G, valid, d) -> u (N, 3)              max c.u s.t. g_k.u >= d (valid k), |u| <= 1.
class ExactBatch:
    """The exact solvers, vectorised over the batch (the compiled tables' backend)."""

    name = "exact"

    @staticmethod
    def solve(G, valid):
        return maxmin_exact(G, valid)

    @staticmethod
    def relax(G, valid, nonrec, tol, ne=1):
        return relax_batch(G, valid, nonrec, tol, ne)

    @staticmethod
    def posture(c, G, valid, d):
        return best_direction(c, G, valid, d)


class Clarabel:
    """cvxpy + Clarabel, one instance at a time (reference.py); settings for the max-min
    (TIGHT unless given), Clarabel's defaults for the posture step."""

    name = "clarabel"

    def __init__(self, settings: dict | None = None):
        self.settings = tuple(sorted((settings or TIGHT).items()))

    def _one(self, G):
        if not len(G):
            return 0.0, np.zeros(3)
        t, u, _ = clarabel_maxmin(len(G), self.settings).solve(G)
        return t, u

    def solve(self, G, valid):
        t, u = np.zeros(len(G)), np.zeros((len(G), 3))
        for n in range(len(G)):
            if valid[n, 0]:            # a dead instance (zero enabling row) is not solved
                t[n], u[n] = self._one(G[n][valid[n]])
        return t, u

    def relax(self, G, valid, nonrec, tol, ne=1):
        return relax_each(self._one, G, valid, nonrec, tol, ne)

    @staticmethod
    def posture(c, G, valid, d):
        return np.array([clarabel_posture(int(valid[n].sum())).solve(c[n], G[n][valid[n]], d[n])
                         for n in range(len(G))]).reshape(len(G), 3)


EXACT_ONE = ExactOne()
DAQP = Daqp()
SOLVERS = ("exact", "daqp", "clarabel")


def backend(solver: str, clarabel_settings: dict | None = None):
    """The single-instance backend of a solver name (synthesize, solve_rows)."""
    if solver == "exact":
        return EXACT_ONE
    if solver == "daqp":
        return DAQP
    if solver == "clarabel":
        return Clarabel(clarabel_settings)
    raise ValueError(f"unknown solver {solver!r} (use {', '.join(repr(s) for s in SOLVERS)})")


# --- the pipeline ------------------------------------------------------------------------
class Outcome(NamedTuple):
    """Everything the pipeline computed for a batch (see the module docstring)."""

    control: DiscreteControl  # the control actually used (without kept contacts' loss rows)
    A: np.ndarray             # (N, m, 3) raw rows
    G: np.ndarray             # (N, m, 3) unit rows used (guard's rows set aside are zero)
    u: np.ndarray             # (N, 3) the command's unit direction in u-space
    t: np.ndarray             # (N,) the max-min margin t* (rescaled by the preload)
    feasible: np.ndarray      # (N,) bool: t* > tol
    dropped: np.ndarray       # (N, m) bool: rows given up by the relaxation
    seconds: float            # s: time spent in the backend's solves


def solve_relaxed(bk, control, G, recoverable, tol):
    """Step 3: the max-min of every instance, relaxed where infeasible (relax.py's rule).
    Returns (t, u, dropped)."""
    valid, forced, dead, nonrec = prepare(control, G, frozenset(recoverable))
    t, u = bk.solve(G, valid)
    dropped = forced.copy()
    bad = (t <= tol) & ~dead
    if bad.any():
        idx = np.flatnonzero(bad)
        tr, ur, dr = bk.relax(G[idx], valid[idx], nonrec[idx], tol, control.n_enabling)
        t[idx], u[idx] = tr, ur
        dropped[idx] |= dr
    t[dead], u[dead] = 0.0, 0.0
    dropped[dead] = False
    u[t <= 0.0] = 0.0
    return t, u, dropped


def run(model, control: DiscreteControl, Q, lever, bk, recoverable=frozenset(), tol=TOL, *,
        orientation="segment", contacts="keep", press=PRESS, objective="posture",
        guard=True) -> Outcome:
    """Steps 1-6 at the configurations Q (N, 3) with backend bk."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be 'posture' or 'maxmin', got {objective!r}")
    Q = np.atleast_2d(np.asarray(Q, float))
    if contacts == "rows":                    # (17)-(20) as written
        A, G = row_vectors(model, control, Q, lever, orientation=orientation)
        kc, inward, P, seg = control, None, None, None
        guard, objective = False, "maxmin"
    elif contacts == "keep":
        kc, A, G, inward, P, seg = keep_rows(model, control, Q, lever, orientation)
    else:
        raise ValueError(f"contacts must be 'keep' or 'rows', got {contacts!r}")
    seconds = 0.0
    t0 = time.perf_counter()
    t, u, dropped = solve_relaxed(bk, kc, G, recoverable, tol)
    seconds += time.perf_counter() - t0
    if guard:                                 # rows set aside accumulate over the passes
        aside = np.zeros(G.shape[:2], bool)
        # only the instances with rows newly set aside are re-solved and checked again:
        # every step is row-wise, so the others' answers would come out the same
        todo = np.arange(len(Q))
        for _ in range(GUARD_PASSES):
            part = None if seg is None else (seg[0][todo], seg[1][todo])
            late = not_first(model, kc, Q[todo], lever, u[todo], part) & ~aside[todo]
            todo = todo[late.any(1)]
            if not len(todo):
                break
            aside[todo] |= late[late.any(1)]
            t0 = time.perf_counter()
            t[todo], u[todo], dropped[todo] = solve_relaxed(
                bk, kc, np.where(aside[todo, :, None], 0.0, G[todo]), recoverable, tol)
            seconds += time.perf_counter() - t0
            dropped[todo] &= ~aside[todo]
        G = np.where(aside[..., None], 0.0, G)
    feasible = t > tol
    if objective == "posture":
        c = posture_target(u, Q, model.task.goal_pose[2], P)
        valid, d = posture_problem(G, dropped, t)
        t0 = time.perf_counter()
        u = bk.posture(c, G, valid, d)
        seconds += time.perf_counter() - t0
        u[t <= 0] = 0.0
    u, t = add_press(u, t, inward, press)
    return Outcome(kc, A, G, u, t, feasible, dropped, seconds)


# --- entry points ------------------------------------------------------------------------
def synthesize_batch(model, control: DiscreteControl, Q, lever, recoverable=frozenset(),
                     tol=TOL, *, orientation="segment", contacts="keep",
                     press=PRESS, objective="posture", guard=True) -> BatchVelocity:
    """The exact command, with relaxation, at every configuration of Q (N, 3): the tables.

    orientation: see compiler.synthesis.controls.row_vectors ("paper": eq. (17)-(19) on h
    as printed). contacts: "keep" imposes eq. (12) on the kept contacts (keep.py); "rows"
    does not (and then neither guard, objective nor press apply). objective: "posture"
    (default) is the lexicographic step of posture.py (t* first, then toward the goal
    orientation among commands at margin >= POSTURE_RHO t*); "maxmin" commands the max-min
    direction of eq. (20) itself. guard=True (default) sets aside the disabling gains that
    cannot close before the wanted contact along the command (guard.py). The planner costs
    edges with objective="maxmin", guard=False: eq. (20)'s margins. `t` is always t*, the
    max-min margin of the rows used. The result's `rows` are the rows actually used (its
    `dropped` columns follow them).
    """
    o = run(model, control, Q, lever, ExactBatch, recoverable, tol, orientation=orientation,
            contacts=contacts, press=press, objective=objective, guard=guard)
    return BatchVelocity(u=o.u, qdot=o.u * w_inverse(lever), t=o.t, feasible=o.feasible,
                         dropped=o.dropped, rows=o.control.rows)


def synthesize(model, control: DiscreteControl, q, lever, solver="exact",
               recoverable=frozenset(), tol=TOL, clarabel_settings=None, *,
               orientation="segment", contacts="keep", press=PRESS,
               objective="posture", guard=True) -> VelocityResult:
    """The optimal command at one configuration q (mm, mm, rad); lever l in mm.

    solver "exact" (the exact solvers in scalar code, fast.py: the batch path's answer),
    "daqp" (qp.py) or "clarabel" (cvxpy + Clarabel, at the TIGHT settings unless
    clarabel_settings is given): the same pipeline, relaxation, guard and objective as
    synthesize_batch, only the backend differs. For a controller's loop see online(). `seconds` is the time spent in
    the solver calls (max-min, relaxation, guard re-solves, posture step).
    """
    bk = backend(solver, clarabel_settings)
    if scalar.supports(bk, orientation, contacts):        # the geometry in scalar code too
        return scalar.run_one(model, control, np.asarray(q, float).reshape(3), lever, bk,
                              frozenset(recoverable), tol, press=press, objective=objective,
                              guard=guard)
    o = run(model, control, np.asarray(q, float).reshape(1, 3), lever, bk, recoverable, tol,
            orientation=orientation, contacts=contacts, press=press, objective=objective,
            guard=guard)
    return _result(o, 0, lever, bk.name)


def online(model, lever, solver="exact", recoverable=frozenset(), tol=TOL, *,
           max_rows: int | None = None, **options):
    """decide(control, q) -> VelocityResult: synthesize with everything but the decision's
    own data bound once -- the backend (for "clarabel" every cvxpy problem up to max_rows
    rows canonicalised now, not in the loop), recoverable, tol, options. What an online
    controller calls at every decision."""
    bk = backend(solver, options.pop("clarabel_settings", None))
    if solver == "clarabel" and max_rows:
        from compiler.synthesis.reference import warm_up_clarabel
        warm_up_clarabel(max_rows)
    recoverable = frozenset(recoverable)
    if scalar.supports(bk, options.get("orientation", "segment"),
                       options.get("contacts", "keep")):
        kw = {k: v for k, v in options.items() if k not in ("orientation", "contacts")}

        def decide_one(control: DiscreteControl, q) -> VelocityResult:
            return scalar.run_one(model, control, q, lever, bk, recoverable, tol, **kw)

        return decide_one

    def decide(control: DiscreteControl, q) -> VelocityResult:
        o = run(model, control, np.asarray(q, float).reshape(1, 3), lever, bk, recoverable,
                tol, **options)
        return _result(o, 0, lever, bk.name)

    return decide


def _result(o: Outcome, n: int, lever, solver: str) -> VelocityResult:
    u = o.u[n]
    names = tuple(r.transition for r, d in zip(o.control.rows, o.dropped[n]) if d)
    return VelocityResult(u=u, qdot=u * w_inverse(lever), t=float(o.t[n]),
                          feasible=bool(o.feasible[n]), dropped=names, solver=solver,
                          seconds=o.seconds, control=o.control, A=o.A[n], G=o.G[n])


def synthesize_from_rows(control: DiscreteControl, G, lever, recoverable=frozenset(),
                         tol=TOL) -> BatchVelocity:
    """Step 3 alone, exact, from rows already built: G (N, m, 3) in control.rows order."""
    G = np.asarray(G, float)
    t, u, dropped = solve_relaxed(ExactBatch, control, G, recoverable, tol)
    return BatchVelocity(u=u, qdot=u * w_inverse(lever), t=t, feasible=t > tol,
                         dropped=dropped, rows=control.rows)


def solve_rows(control: DiscreteControl, A, G, lever, solver="exact", recoverable=frozenset(),
               tol=TOL, clarabel_settings=None) -> VelocityResult:
    """Step 3 alone for one instance from rows already built: A, G (m, 3) in control.rows
    order, with the named solver."""
    A, G = np.asarray(A, float), np.asarray(G, float)
    bk = backend(solver, clarabel_settings)
    t0 = time.perf_counter()
    t, u, dropped = solve_relaxed(bk, control, G[None], recoverable, tol)
    o = Outcome(control, A[None], G[None], u, t, t > tol, dropped, time.perf_counter() - t0)
    return _result(o, 0, lever, bk.name)
