"""What the exported C rule needs of a compiled task, gathered from the table file and the
contact model: plain numbers and numpy arrays, no C text (export/emit.py writes it).

Pairs are numbered in sorted-label order, so that the C rule's loops over a marking's bits
visit pairs in the order the Python executor sorts them (every sum over pairs then has the
same rounding). Tables keep the Python executor's own constants (lo, 1 / step, the cell
flags), so that the C finds the same cell and fraction bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from compiler.plan.entry import ALIGN_TOL, ENTRY, RETREAT_MARGIN
from compiler.synthesis.approach import BEHIND
from compiler.synthesis.impact import IMPACT_WINDOW, impedance
from compiler.synthesis.scalar_geometry import geometry
from compiler.tables import interp
from runtime import corners, executor, localise, loading, seat, stopping

FEASIBLE, REGAIN, SMOOTH, REGAIN_SMOOTH, FULL = 1, 2, 4, 8, 16   # per-node flags (deca_lookup.c)


@dataclass(frozen=True)
class Grid:
    """One state's table: the executor's constants and its per-node arrays (dense,
    C order of (x, y, alpha) nodes)."""

    lo: tuple
    hi: tuple
    inv: tuple                   # 1 / step per axis, as the Python executor computes it
    top: tuple                   # nodes - 1 per axis (floats)
    shape: tuple                 # nodes per axis
    u: np.ndarray                # (N, 3) float64: the unit command at each node
    v: np.ndarray                # (N,) float64, mm/s: its approach-speed cap
    rv: np.ndarray               # (N,) float64, mm/s: the regain move's cap
    flags: np.ndarray            # (N,) uint8: FEASIBLE | REGAIN | SMOOTH | REGAIN_SMOOTH | FULL


@dataclass(frozen=True)
class Entry:
    """One marking of the policy."""

    pairs: tuple                 # its pair indices
    transition: int              # index into ExportModel.transitions
    grid: int                    # index into ExportModel.grids, -1: no table
    contact: int                 # the entry it leaves as its last contact (executor._route)
    target: tuple                # the pairs of the marking its transition leads to
    span: tuple | None           # (S & T, S | T) pairs of a multi-pair event, else None
    cost: float                  # the planner's cost-to-go


@dataclass(frozen=True)
class ExportModel:
    task_name: str
    task_sha256: str
    table_sha256: str            # the table file's seal (SHA-256 of its content)
    labels: tuple                # pair labels, sorted: pair i is labels[i]
    pairs: tuple                 # (w, v0, v1, d0, d1, u0, u1, n0, n1, L, vertex, radius)
    cap_pairs: tuple             # pairs the approach caps and the estimator examine
    transitions: tuple           # transition names
    entries: tuple               # Entry per policy marking
    stand_in_order: tuple        # entries by tableset.stand_in's preference
    grids: tuple                 # Grid per table
    goal: tuple                  # the goal marking's pairs
    start: int                   # entry of the plan's first state when the task starts in
    #                              contact and the plan has no approach, else -1
    null_covered: bool
    fixture: tuple               # polygons (tuples of (x, y)), frame a
    workpiece: tuple             # polygons, frame b
    constants: dict = field(default_factory=dict)   # name -> float (the C's DECA_ macros)


def _vertex_ids(pairs) -> list:
    ids: dict = {}
    return [ids.setdefault(tuple(p[:3]), len(ids)) for p in pairs]


def _grid(entry) -> Grid:
    t, r = entry.table, entry.regain
    nx, ny, na = (int(n) for n in t.shape)
    n = nx * ny * na
    flags = np.zeros((nx, ny, na), np.uint8)
    flags |= np.where(t.feasible.reshape(nx, ny, na), FEASIBLE, 0).astype(np.uint8)
    flags |= np.where(r.feasible.reshape(nx, ny, na), REGAIN, 0).astype(np.uint8)
    flags |= np.where(t.full.reshape(nx, ny, na), FULL, 0).astype(np.uint8)
    if min(nx, ny, na) > 1:
        flags[:-1, :-1, :-1] |= np.where(t.smooth, SMOOTH, 0).astype(np.uint8)
        flags[:-1, :-1, :-1] |= np.where(r.smooth, REGAIN_SMOOTH, 0).astype(np.uint8)
    if list(r._lo) != list(t._lo) or list(r._inv) != list(t._inv):
        raise ValueError("a state's regain cap lies on another grid than its commands")
    return Grid(tuple(t._lo), tuple(t._hi), tuple(t._inv), tuple(float(v) for v in t._top),
                (nx, ny, na), np.asarray(t.u, np.float64).reshape(n, 3),
                np.asarray(t.vmax, np.float64).reshape(n),
                np.asarray(r.vmax, np.float64).reshape(n), flags.reshape(n))


def gather(tables, setup) -> ExportModel:
    """The ExportModel of a loaded TableSet and its run Setup (runtime/run.py setup_of)."""
    model, task, plan = setup.analysis.model, setup.task, executor.Plan.of(tables)
    if float(task.lever) != float(plan.lever):
        raise ValueError(f"the table file's lever ({plan.lever} mm) is not the task's "
                         f"({task.lever} mm)")
    geom = geometry(model)
    labels = tuple(sorted(geom.labels))
    index = {lab: k for k, lab in enumerate(labels)}
    raw = [geom.pairs[geom.index[lab]] for lab in labels]
    # the vertex's distance from frame b's origin, as the estimator computes it (its
    # _radius, constant for a workpiece vertex)
    pairs = tuple((*p, v, math.sqrt(p[1] * p[1] + p[2] * p[2]))
                  for p, v in zip(raw, _vertex_ids(raw)))
    cap = sorted(index[p] for p in set().union(*setup.analysis.space.markings))

    def bits(marking) -> tuple:
        return tuple(sorted(index[p] for p in marking))

    names = tuple(sorted(set(plan.policy.values())))
    order = sorted(plan.policy, key=lambda m: (len(m), sorted(m)))
    position = {m: k for k, m in enumerate(order)}
    grids, entries = [], []
    for m in order:
        tname = plan.policy[m]
        grid = -1
        if m in tables.entries:
            grid = len(grids)
            grids.append(_grid(tables.entries[m]))
        target = plan.targets.get(tname, frozenset())
        contact = target if target < m and target in plan.policy else m
        span = executor._between(m, plan.targets.get(tname))
        entries.append(Entry(bits(m), names.index(tname), grid, position[contact],
                             bits(target), None if span is None else (bits(span[0]),
                                                                      bits(span[1])),
                             float(plan.cost_to_go[m])))
    costs = plan.cost_to_go
    stand_in_order = tuple(position[m] for m in sorted(
        order, key=lambda m: (costs[m], -len(m), sorted(m))))
    start = plan.start
    null_covered = frozenset() in tables.entries
    start_entry = (position[start] if start and start in plan.policy and not null_covered
                   else -1)
    imp = impedance(task) if task.force_bound else None
    c = {
        "LEVER": float(plan.lever),
        "TOUCH_SPEED": float(task.touch_speed), "BRAKE_TIME": float(task.brake_time),
        "PRELOAD_N": float(loading.PRELOAD * task.damage_force), "BEHIND": float(BEHIND),
        "SEAT_TIME": stopping.SEAT_TIME, "SEAT_FLOOR": stopping.SEAT_FLOOR,
        "SEAT_LAGS": stopping.SEAT_LAGS, "SEAT_MIN_TIME": stopping.SEAT_MIN_TIME,
        "GOAL_TURN": stopping.GOAL_TURN, "FULL_WEIGHT": interp.FULL_WEIGHT,
        "FREE_ANGLE": executor.FREE_ANGLE, "CLOSE_ANGLE": seat.CLOSE_ANGLE,
        "REGAIN_AFTER": executor.REGAIN_AFTER, "REGAIN_FLOOR": executor.REGAIN_FLOOR,
        "REGAIN_GAP": executor.REGAIN_GAP,
        "CONTACT_VAR": localise.CONTACT_SIGMA ** 2, "RESAMPLE": localise.RESAMPLE,
        "GATE": localise.GATE, "REJECTS_TO_INFLATE": float(localise.REJECTS_TO_INFLATE),
        "PENETRATION": localise.PENETRATION, "DRIFT": localise.DRIFT,
        "EQUALITY_ROOM": localise.EQUALITY_ROOM, "SETTLE": localise.SETTLE,
        "END_SLACK": localise.END_SLACK, "MARGIN_SIGMAS": localise.MARGIN_SIGMAS,
        "IMPACT_WINDOW": IMPACT_WINDOW,
        "HAS_IMPEDANCE": 1.0 if imp is not None else 0.0,
    }
    if imp is not None:
        c.update({"IMP_M": imp.m, "IMP_COG_X": imp.cog[0], "IMP_COG_Y": imp.cog[1],
                  "IMP_INERTIA": imp.inertia, "IMP_K": imp.k, "IMP_KR": imp.kr,
                  "IMP_C": imp.c, "IMP_CR": imp.cr, "IMP_REACTION": imp.reaction,
                  "IMP_LIMIT": imp.limit})
    else:
        c.update({k: 1.0 for k in ("IMP_M", "IMP_COG_X", "IMP_COG_Y", "IMP_INERTIA", "IMP_K",
                                   "IMP_KR", "IMP_C", "IMP_CR", "IMP_REACTION", "IMP_LIMIT")})
    c["BOX"] = tuple(float(b) for b in task.calibration)
    tol = plan.goal_tolerance
    c["HAS_TOLERANCE"] = 0.0 if tol is None else 1.0
    c["GOAL_POSE"] = tuple(float(v) for v in plan.goal_pose)
    c["GOAL_TOL"] = (0.0, 0.0, 0.0) if tol is None else tuple(float(v) for v in tol)
    c["REGION"] = tuple(float(v) for lo_hi in task.region for v in lo_hi)
    spec = plan.entry                     # the aligned entry (runtime/entry.py), if planned
    c.update({"HAS_ENTRY": 0.0 if spec is None else 1.0,
              "ENTRY_AXIS": 0.0 if spec is None else float(spec.axis),
              "ENTRY_CROSS": 0.0 if spec is None else spec.cross,
              "ENTRY_ANGLE": 0.0 if spec is None else spec.angle,
              "ENTRY_TOL": 0.0 if spec is None else spec.tol,
              "ENTRY_TRANSITION": float(names.index(ENTRY)) if spec is not None else -1.0,
              "ALIGN_TOL": ALIGN_TOL, "RETREAT_MARGIN": RETREAT_MARGIN,
              "CLOSING_EPS": corners.CLOSING_EPS, "CLOSING_NEAR": corners.CLOSING_NEAR})
    return ExportModel(
        task.name, tables.file.meta.get("task_sha256", ""), tables.file.meta.get(
            "content_sha256", ""),
        labels, pairs, tuple(cap), names, tuple(entries), stand_in_order, tuple(grids),
        bits(plan.goal), start_entry, null_covered,
        tuple(tuple((float(x), float(y)) for x, y in p.vertices) for p in task.fixture.polygons),
        tuple(tuple((float(x), float(y)) for x, y in p.vertices)
              for p in task.workpiece.polygons), c)
