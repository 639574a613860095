"""The aligned entry: a guarded move from no contact straight into the goal's opening.

Where the part's pose is known to within the opening's clearance, the cheapest and safest
way into a hole is the one an engineer programs: back off, turn to the goal's orientation
and centre the part over the opening, then move straight to the goal. A tight fit
(0.02 mm per side, 0.08 degrees of play) makes any contact route through the mouth a
wedge at speed; the aligned move touches nothing until the bottom.

deca offers it to the planner as one more arc out of the no-contact state, costed like the
other guarded moves (planner.py): the insertion is cast from entry poses spread over the
alignment tolerance and the fixture's calibration box (the robot's knowledge error), and
the arc goes to the contact state most of them meet first, with 20 (1 - p) added for the
share p that meets another. With no knowledge error the move meets the goal's contacts
from every entry pose and the planner takes it where it is cheaper than the contact route;
with a calibration box wider than the clearance most entries land on the mouth, and the
contact route stays.

Where the goal lies in no opening along the axis (a T-part's bar seated across a slot, a
socket over a post) the move aims at the goal itself within ALIGN_TOL, as the compliance
peer does, and the same share p decides. The move itself (runtime/entry.py) is three
straight moves in u = (x, y, l alpha): retreat along the insertion axis by the sweep of
the turn, align at that level to the entry pose, insert to the goal. The insertion axis is
the one of x, y along which the goal lies farther from the initial pose. numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


ENTRY = "entry"              # the policy's name for the move (no net transition has it)
ALIGN_TOL = 0.5              # mm (and mm / l in angle): an align move has arrived
RETREAT_MARGIN = 2.0         # mm: clearance added to the retreat's sweep
ENTRY_SAMPLES = 48           # entry poses the planner casts the insertion from
STEP = 0.05                  # mm: the straight insertion's march (first_contacts_along)


@dataclass(frozen=True)
class EntrySpec:
    """The aligned entry of a task: where the align move aims and how closely."""

    axis: int                # 0: the insertion runs along x; 1: along y
    cross: float             # mm: the entry pose across the axis (the opening's centre)
    angle: float             # rad: the goal's orientation
    tol: float               # mm in u: the align move's arrival tolerance
    clearance: float         # mm per side of the opening at the goal's orientation (0: the
    #                          goal lies in no opening, the move aims at the goal itself)

    def to_json(self) -> dict:
        return {"axis": self.axis, "cross_mm": self.cross, "angle_rad": self.angle,
                "tol_mm": self.tol, "clearance_mm": self.clearance}

    @classmethod
    def from_json(cls, d: dict) -> "EntrySpec":
        return cls(int(d["axis"]), float(d["cross_mm"]), float(d["angle_rad"]),
                   float(d["tol_mm"]), float(d["clearance_mm"]))


def insertion_axis(task) -> int:
    """0 or 1: the one of x, y along which the goal lies farther from the initial pose."""
    start, goal = task.initial_pose, task.goal_pose
    return 0 if abs(goal[0] - start[0]) > abs(goal[1] - start[1]) else 1


def entry_opening(task, axis: int, entry_along: float):
    """The opening the part passes, at the goal's orientation, on its way from the entry
    level (entry_along, mm along the axis) to the goal: the fixture edges in
    that band of the axis on either side of the part's centre bound the opening; an edge
    reaching across the centre (a hole's bottom, a post between two holes) is not a side.
    Returns (shift mm across the axis that centres the part in it, clearance mm per side),
    or None where the goal's part does not lie within such an opening."""
    cross = 1 - axis
    gx, gy, ga = task.goal_pose
    c, s_ = np.cos(ga), np.sin(ga)
    part = np.array([(gx + c * x - s_ * y, gy + s_ * x + c * y)
                     for poly in task.workpiece.polygons for x, y in poly.vertices])
    lo_c, hi_c = part[:, cross].min(), part[:, cross].max()
    shift_along = entry_along - task.goal_pose[axis]
    band = (min(part[:, axis].min(), part[:, axis].min() + shift_along),
            max(part[:, axis].max(), part[:, axis].max() + shift_along))
    centre = 0.5 * (lo_c + hi_c)
    left, right = -np.inf, np.inf
    for poly in task.fixture.polygons:
        v = np.asarray(poly.vertices, float)
        for p, q in zip(v, np.roll(v, -1, axis=0)):
            span = _clip_along(p, q, axis, band)
            if span is None:
                continue
            a, b = span
            if b <= centre:
                left = max(left, b)
            elif a >= centre:
                right = min(right, a)
    # the goal must lie in the opening (a hole), else this is not a hole to aim into
    if not (np.isfinite(left) and np.isfinite(right)) or not (
            left - 1e-6 <= lo_c and hi_c <= right + 1e-6):
        return None
    return float(0.5 * (left + right) - centre), float(0.5 * (right - left - (hi_c - lo_c)))


def _clip_along(p, q, axis, band):
    """The cross-axis range of segment pq within band (lo, hi) of the axis, or None."""
    cross = 1 - axis
    pa, qa = p[axis], q[axis]
    lo, hi = band
    if max(pa, qa) < lo or min(pa, qa) > hi:
        return None
    if pa == qa:
        ts = (0.0, 1.0)
    else:
        t0, t1 = (lo - pa) / (qa - pa), (hi - pa) / (qa - pa)
        ts = (max(0.0, min(t0, t1)), min(1.0, max(t0, t1)))
    xs = [p[cross] + t * (q[cross] - p[cross]) for t in ts]
    return min(xs), max(xs)


def entry_spec(task) -> EntrySpec:
    """The task's aligned entry: centred in the opening the goal lies in, within half its
    clearance; where the goal lies in no opening along the insertion axis (a bar seated
    across a slot's top, a socket whose cavity is the part's), aimed at the goal itself
    within ALIGN_TOL, as the compliance peer aims (clearance reported as 0)."""
    axis = insertion_axis(task)
    opening = entry_opening(task, axis, task.initial_pose[axis])
    if opening is None:
        return EntrySpec(axis, float(task.goal_pose[1 - axis]), float(task.goal_pose[2]),
                         ALIGN_TOL, 0.0)
    shift, clearance = opening
    # aligned within half the clearance, or the straight insert meets the mouth's corner
    tol = min(ALIGN_TOL, 0.5 * clearance)
    return EntrySpec(axis, float(task.goal_pose[1 - axis] + shift), float(task.goal_pose[2]),
                     float(tol), float(clearance))


def entry_starts(task, spec: EntrySpec, n: int = ENTRY_SAMPLES, seed: int = 0) -> np.ndarray:
    """The nominal entry pose (at the initial pose's level along the axis) and n - 1 seeded
    samples of what the align move may leave: its tolerance across the axis and in angle,
    plus the fixture's calibration half-widths (the robot's knowledge error)."""
    q0 = np.array(task.goal_pose, float)
    q0[spec.axis] = task.initial_pose[spec.axis]
    q0[1 - spec.axis] = spec.cross
    cal = np.asarray(task.calibration, float)
    half = np.zeros(3)
    half[1 - spec.axis] = spec.tol + cal[1 - spec.axis]
    half[2] = spec.tol / task.lever + cal[2]
    rng = np.random.default_rng(seed)
    extra = q0 + half * (2 * rng.random((max(n - 1, 0), 3)) - 1)
    return np.vstack([q0[None], extra])


def entry_outcome(model, spec: EntrySpec):
    """(first marking, share p, configurations where it is met) of the insertion straight
    toward the goal from the entry poses, or None when no entry pose meets anything. p is
    the share of entry poses whose first contacts are some of the goal's (a seat away from
    it) when the most frequent first marking is, else the share meeting that marking."""
    task = model.task
    starts = entry_starts(task, spec)
    goal = np.asarray(task.goal_pose, float)
    qc, marks = first_contacts_along(model, starts, goal - starts[0])
    counts: dict = {}
    for m in marks:
        if m:
            counts[m] = counts.get(m, 0) + 1
    if not counts:
        return None
    best = max(counts, key=lambda m: (counts[m], sorted(m)))
    seated = task.goal_marking
    if best <= seated:
        hits = sum(c for m, c in counts.items() if m <= seated)
    else:
        hits = counts[best]
    where = np.array([q for q, m in zip(qc, marks) if m == best])
    return best, hits / len(starts), where


def first_contacts_along(model, starts, delta, step=STEP, tol=1e-6):
    """First contacts of the straight moves starts + s delta, s in [0, 1.2]: (q (K, 3),
    markings). The guarded moves' conservative advance (guarded.py) crawls in a tight
    channel (its steps are the 0.02 mm clearance); a straight move is marched in steps of
    `step` mm of travel (u-space) instead and the first overlap bisected, which cannot miss
    a contact of a body thicker than the step."""
    delta = np.asarray(delta, float)
    travel = float(np.linalg.norm(delta * [1.0, 1.0, model.task.lever]))
    n = max(int(np.ceil(1.2 * travel / step)), 1)
    s = np.linspace(0.0, 1.2, n + 1)
    Q = starts[:, None, :] + s[None, :, None] * delta                  # (K, n + 1, 3)
    sep = model.separation(Q.reshape(-1, 3)).reshape(len(starts), n + 1)
    first = [(k, over[0]) for k in range(len(starts))
             for over in [np.flatnonzero(sep[k] <= tol)] if len(over) and over[0] != 0]
    if not first:
        return np.zeros((0, 3)), []
    ks, i = (np.array(v) for v in zip(*first))
    lo, hi = s[i - 1], s[i]
    S = starts[ks]
    # every move's bisection at once (row-wise arithmetic: each row as alone)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        below = model.separation(S + mid[:, None] * delta) < 0
        hi, lo = np.where(below, mid, hi), np.where(below, lo, mid)
    qc = S + lo[:, None] * delta
    act = model.active(qc, tol_h=10 * tol)
    return qc, [frozenset(model.labels[j] for j in np.flatnonzero(a)) for a in act]
