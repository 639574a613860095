"""The speed a compiled plan can guarantee: each planned landing's safe speed at contact.

A landing's force grows with the speed it is made at (compiler/synthesis/impact.py: the
impulse and the wrist's squeeze; wedge.py with friction, onto one kept contact). For every
step of the plan that gains a pair -- the event trajectory's and the contingency policy's,
and the aligned entry's first contact -- this takes the realizable configurations of its marking (the state search's samples,
the accuracy check's) where the step's table commands the pair to close from within
LANDING_BAND mm, and there the predicted largest contact force per mm/s, kappa. The speed at
contact that keeps the landing at IMPACT_SHARE of the damage force is limit / kappa; zero
where the landing wedges (no speed is safe: the force is what the collision stores, not
what the push gives).

The plan's guaranteed speed is the least, over the event trajectory's landings, of the 5th
percentile of that speed over their configurations (and the policy's, over every landing
a contingency may make). With the task's force bound on, the tables already cap
every landing to it, at any commanded speed; without it, the closing-speed cap lands at the
touch speed, and a touch speed above the guaranteed speed is a landing the plan cannot
make safely (deca compile warns).

Pure computation on a CompileResult: numpy, the tables' interpolation.
"""
from __future__ import annotations

import numpy as np

from compiler.compile import table_of
from compiler.model.contact import closing_rate
from compiler.synthesis.controls import w_inverse
from compiler.synthesis.impact import force_rate, impedance_of, inverse_mass
from compiler.synthesis.wedge import (SLIDE, STICK, WEDGE, contact_rows,
                                      two_point_force_rate)

LANDING_BAND = 5.0        # mm: configurations this close to the landing pair count
QUANTILE = 5.0            # percent: the landing speed 95 % of its configurations allow
MIN_SAMPLES = 5           # fewer configurations near a landing: it is not reported
NO_LIMIT = 1.0e5          # mm/s: "no force limit" as reported (a landing that meets none)


def landing_rates(model, marking, pair, Q, U):
    """(kappa N per mm/s, regime, dist mm, rate): pair `pair` landing at configurations Q
    (N, 3) while the part follows the unit-speed commands U (N, 3) with `marking` kept."""
    imp = impedance_of(model)
    kept = sorted(model.index[p] for p in marking)
    j = model.index[pair]
    gj = model.closing_geometry(Q, which=[j])
    Aj, Tj = contact_rows(gj)
    if kept:
        Ak, Tk = contact_rows(model.closing_geometry(Q, which=kept))
        A = np.concatenate([np.swapaxes(Ak, 0, 1), np.swapaxes(Aj, 0, 1)], 1)
        T = np.concatenate([np.swapaxes(Tk, 0, 1), np.swapaxes(Tj, 0, 1)], 1)
    else:
        A, T = np.swapaxes(Aj, 0, 1), np.swapaxes(Tj, 0, 1)
    Minv = inverse_mass(imp, Q[:, 2])
    if len(kept) == 1 and imp.mu > 0.0:
        kappa, regime = two_point_force_rate(imp, A, T, U, Minv, imp.mu)
    else:
        kappa = force_rate(imp, A, U, Minv)
        regime = np.where(kappa > 0.0, SLIDE, 0)
    return kappa, regime, gj.dist[0], closing_rate(gj, U)[0]


def plan_steps(an, plan):
    """[(marking, transition, gained pair, on the trajectory)]: the trajectory's steps, then
    the policy's others, each once, that gain exactly one pair."""
    along = list(zip(plan.trajectory[:-1], plan.transitions))
    steps, seen = [], set()
    for k, (m, t) in enumerate(along + sorted(plan.policy.items(),
                                              key=lambda kv: (len(kv[0]), sorted(kv[0])))):
        if (m, t) in seen:
            continue
        seen.add((m, t))
        gained = plan.target(an.net, t) - m
        if len(gained) == 1:
            steps.append((m, t, next(iter(gained)), k < len(along)))
    return steps


def _entry_landing(model, plan, task, imp):
    """The aligned entry's first contact (compiler/plan/entry.py): the part at the goal's
    orientation and cross position moving along the insertion axis toward the goal, each
    pair of the marking it meets landing alone (the rows do not depend on how far along
    the axis the part is)."""
    e = plan.entry
    goal = np.asarray(task.goal_pose, float)
    u = np.zeros((1, 3))
    u[0, e.axis] = np.sign(goal[e.axis] - task.initial_pose[e.axis]) or 1.0
    q = goal.copy()
    q[1 - e.axis], q[2] = e.cross, e.angle
    kappa = [landing_rates(model, frozenset(), p, q[None], u)[0][0]
             for p in sorted(plan.entry_target)]
    k = max(kappa) if kappa else 0.0
    if not k > 0.0:
        return None
    speed = min(imp.limit / k, NO_LIMIT)
    return {"from": [], "transition": "entry", "pair": ",".join(sorted(plan.entry_target)),
            "trajectory": True, "configurations": 1, "wedged": 0, "stuck": 0,
            "speed_p05_mm_s": speed, "speed_median_mm_s": speed,
            "force_at_touch_p95_n": float(k * task.touch_speed)}


def landing_speeds(result) -> dict:
    """{"landings": [...], "guaranteed_mm_s": float | None, "limit_n": float, ...}: for
    each plan step with a table, the speed at contact (mm/s) its landings allow."""
    an, plan, task = result.analysis, result.plan, result.task
    model = an.model
    imp = impedance_of(model)
    by_key = {(rec.marking, rec.transition): rec for rec in result.tables}
    unit = w_inverse(task.lever)
    out = []
    for m, t, pair, on_trajectory in plan_steps(an, plan):
        rec = by_key.get((m, t))
        Q = plan.support.get(m)
        if rec is None or Q is None or not len(Q):
            continue
        Q = np.asarray(Q, float)
        table = table_of(rec)
        U = np.array([table.lookup(q).u for q in Q]) * unit
        kappa, regime, dist, rate = landing_rates(model, m, pair, Q, U)
        near = (rate > 1e-9) & (dist < LANDING_BAND) & (regime > 0)
        if near.sum() < MIN_SAMPLES:
            continue
        k = kappa[near]
        with np.errstate(divide="ignore"):
            speed = np.where(k > 0.0, imp.limit / np.where(k > 0.0, k, 1.0), NO_LIMIT)
        speed = np.minimum(speed, NO_LIMIT)
        finite = np.isfinite(k)
        out.append({
            "from": sorted(m), "transition": t, "pair": pair,
            "trajectory": on_trajectory,
            "configurations": int(near.sum()),
            "wedged": int((regime[near] == WEDGE).sum()),
            "stuck": int((regime[near] == STICK).sum()),
            "speed_p05_mm_s": float(np.percentile(speed, QUANTILE)),
            "speed_median_mm_s": float(np.median(speed)),
            "force_at_touch_p95_n": float(np.percentile(k[finite], 100.0 - QUANTILE)
                                          * task.touch_speed) if finite.any() else None,
        })
    if plan.entry is not None:
        out.insert(0, _entry_landing(model, plan, task, imp))
    out = [e for e in out if e is not None]
    along = [e["speed_p05_mm_s"] for e in out if e["trajectory"]]
    every = [e["speed_p05_mm_s"] for e in out]
    return {"landings": out, "guaranteed_mm_s": min(along) if along else None,
            "policy_guaranteed_mm_s": min(every) if every else None,
            "limit_n": imp.limit, "damage_force_n": task.damage_force,
            "touch_speed_mm_s": task.touch_speed,
            "force_bound": bool(task.force_bound)}
