"""deca compile, as a list of stages: analysis, planning, tables, accuracy, writing.

    compile_task(task)  ->  CompileResult  ->  write_result(path, result)

Each table is an independent work unit (`table_unit`, plain data in and out), so the
tables can be computed on a process pool (--workers) or, later, on a cluster.
"""
from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .analysis import Analysis, analyse
from .controls import discrete_control
from .interp import Table
from .model import Task, marking_list
from .petri import PetriNet, Transition
from .planner import Plan, plan as make_plan
from .synthesis import synthesize_batch
from .tablefile import TableRecord, write_table_file
from .tables import JUMP_DEG, GridSpec, compute_table, grid_for

SOLVER_TOL = 1e-9


@dataclass
class CompileResult:
    task: Task
    analysis: Analysis
    plan: Plan
    tables: list                       # [TableRecord]
    accuracy: dict                     # overall and per table, degrees
    seconds: dict = field(default_factory=dict)
    grid: tuple = ()


def compile_task(task: Task, grid=None, workers: int = 1, progress=None) -> CompileResult:
    """Run every stage; `progress(stage, done, total)` is called as work completes."""
    seconds = {}
    t0 = time.perf_counter()
    an = analyse(task, progress=(lambda d, n: progress("contact states", d, n)) if progress else None)
    seconds["states"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    plan = make_plan(an)
    seconds["planning"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    shape = tuple(grid) if grid else task.grid
    units = _table_units(an, plan, shape)
    records = _run_units(units, workers, progress)
    seconds["tables"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    accuracy = _accuracy(an, plan, records)
    seconds["accuracy"] = time.perf_counter() - t0
    return CompileResult(task, an, plan, records, accuracy, seconds, shape)


# --- tables as work units ----------------------------------------------------------------

def controlled_transitions(an: Analysis, plan: Plan, marking) -> list:
    """The place-enabled transitions a decision in `marking` must enable or disable.

    From no contact, only the first contacts that guarded moves from the initial box can
    reach (the planner's null arcs); the net lists every single contact there, and
    disabling a dozen out-of-reach contacts would leave no margin for the wanted one.
    """
    out = an.net.place_enabled(marking)
    if not marking:
        allowed = set(plan.null_targets)
        out = [t for t in out if t.target in allowed]
    return out


def _table_units(an: Analysis, plan: Plan, shape) -> list:
    """One unit per marking of the policy: plain data only."""
    reach = recoverable_set(an, plan)
    units = []
    for m, tname in sorted(plan.policy.items(), key=lambda kv: (len(kv[0]), sorted(kv[0]))):
        g = grid_for(plan.support[m], an.task.region, shape, an.task.initial_uncertainty)
        outgoing = [(t.name, sorted(t.source), sorted(t.target), t.pair, t.delta)
                    for t in controlled_transitions(an, plan, m)]
        units.append({"task_text": an.task.text, "task_path": an.task.path,
                      "marking": sorted(m), "transition": tname, "outgoing": outgoing,
                      "lo": g.lo, "hi": g.hi, "shape": g.shape,
                      "recoverable": [sorted(x) for x in reach],
                      "pairs": sorted(set().union(*an.space.markings))})
    return units


def table_unit(unit: dict) -> dict:
    """Compute one table from plain data (runs in a worker process)."""
    from .contact import ContactModel
    from .task import parse_task

    task = parse_task(unit["task_text"], unit["task_path"])
    model = ContactModel(task)
    transitions = [Transition(n, frozenset(s), frozenset(d), p, int(k))
                   for n, s, d, p, k in unit["outgoing"]]
    net = PetriNet(sorted({p for t in transitions for p in t.source | t.target}), transitions)
    marking = frozenset(unit["marking"])
    control = discrete_control(net, marking, net.by_name[unit["transition"]])
    grid = GridSpec(tuple(unit["lo"]), tuple(unit["hi"]), tuple(unit["shape"]))
    data = compute_table(model, control, grid, task.lever,
                         recoverable=frozenset(frozenset(x) for x in unit["recoverable"]),
                         pairs=unit["pairs"])
    rows = [{"transition": r.transition, "pair": r.pair, "delta": int(r.delta), "kind": r.kind,
             "target": sorted(r.target)} for r in data.control.rows]
    return {"marking": unit["marking"], "transition": unit["transition"], "rows": rows,
            "lo": grid.lo, "hi": grid.hi,
            "arrays": {"u": data.u, "t": data.t, "feasible": data.feasible,
                       "dropped": data.dropped, "smooth": data.smooth, "vmax": data.vmax}}


def _run_units(units, workers, progress) -> list:
    out = []
    if workers > 1 and len(units) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for k, res in enumerate(pool.map(table_unit, units)):
                out.append(res)
                if progress:
                    progress("tables", k + 1, len(units))
    else:
        for k, unit in enumerate(units):
            out.append(table_unit(unit))
            if progress:
                progress("tables", k + 1, len(units))
    return [TableRecord(frozenset(r["marking"]), r["transition"], r["rows"], tuple(r["lo"]),
                        tuple(r["hi"]), r["arrays"]) for r in out]


# --- accuracy: interpolated vs exact at realizable configurations off the grid -----------

# Below this margin the optimal direction is ill-conditioned (DESIGN.md): the exact command
# can swing by tens of degrees between neighbouring configurations, and no table (nor the
# online solver, a millisecond later) reproduces it. Such samples are counted, not averaged.
WELL_CONDITIONED_T = 0.01


def _accuracy(an: Analysis, plan: Plan, records) -> dict:
    per_table, every, every_all = [], [], []
    for rec in records:
        err, t_exact, inside = interpolation_errors(an, rec, plan.support[rec.marking], plan)
        good = (t_exact >= WELL_CONDITIONED_T) & inside
        every.append(err[good])
        every_all.append(err[inside])
        per_table.append({"from": marking_list(rec.marking, an.order()),
                          "transition": rec.transition, **summary(err[good]),
                          "ill_conditioned": int((inside & ~good).sum()),
                          "outside_grid": int((~inside).sum())})
    cat = (lambda xs: np.concatenate(xs) if xs else np.zeros(0))
    overall = summary(cat(every))
    overall["ill_conditioned"] = int(sum(p["ill_conditioned"] for p in per_table))
    overall["outside_grid"] = int(sum(p["outside_grid"] for p in per_table))
    return {"overall": overall, "all_samples": summary(cat(every_all)), "tables": per_table,
            "well_conditioned_t": WELL_CONDITIONED_T}


def table_of(rec: TableRecord):
    """The runtime's interpolating Table for a record."""
    return Table.from_arrays(rec.lo, rec.hi, rec.arrays)


def control_for(an: Analysis, plan: Plan, marking, tname: str):
    """The discrete control a table (or the online controller) uses: the compiled net's
    transitions out of `marking`, the policy's choice enabled."""
    ts = controlled_transitions(an, plan, marking)
    net = PetriNet(an.net.places[1:], ts)
    return discrete_control(net, marking, net.by_name[tname])


def recoverable_set(an: Analysis, plan: Plan) -> frozenset:
    """Markings the policy can recover from: relaxation prefers dropping transitions there."""
    return frozenset(plan.policy) | {an.task.goal_marking}


def interpolation_errors(an: Analysis, rec: TableRecord, Q, plan: Plan):
    """Angle (deg) between the interpolated and the exact command at realizable configurations
    of the marking (the state search's samples, off the table's grid); also the exact margin
    there and whether the sample lies inside the table's grid."""
    control = control_for(an, plan, rec.marking, rec.transition)
    exact = synthesize_batch(an.model, control, Q, an.task.lever,
                             recoverable=recoverable_set(an, plan), tol=SOLVER_TOL)
    table = table_of(rec)
    looks = [table.lookup(q) for q in Q]
    approx = np.array([lk.u for lk in looks])
    inside = np.array([not lk.clamped for lk in looks])
    cos = np.clip(np.einsum("ni,ni->n", exact.u, approx), -1.0, 1.0)
    return np.degrees(np.arccos(cos)), exact.t, inside


def summary(errors) -> dict:
    e = np.asarray(errors, float)
    if not len(e):
        return {"median": None, "p95": None, "max": None, "n": 0}
    return {"median": float(np.median(e)), "p95": float(np.percentile(e, 95)),
            "max": float(e.max()), "n": int(len(e))}


def write_result(path, result: CompileResult) -> int:
    an, plan = result.analysis, result.plan
    order = an.order()
    kept = {t.name for m in an.net.markings for t in controlled_transitions(an, plan, m)}
    net = {"places": list(an.net.places),
           "transitions": [{"name": t.name, "from": marking_list(t.source, order),
                            "to": marking_list(t.target, order), "pair": t.pair,
                            "delta": t.delta} for t in an.net.transitions if t.name in kept],
           "reachable": [marking_list(m, order) for m in an.graph.nodes],
           "initial": marking_list(an.initial, order),
           "goal": marking_list(an.task.goal_marking, order)}
    plan_doc = plan_json(result)
    solver = {"method": "exact min-norm enumeration (Gilbert)", "tol": SOLVER_TOL,
              "relaxation": "fewest disabling rows, recoverable first, then largest margin",
              "jump_deg": JUMP_DEG}
    stats = {"seconds": result.seconds, "grid": list(result.grid),
             "accuracy_deg": result.accuracy["overall"], "search": an.space.stats}
    return write_table_file(path, task=result.task, net=net, plan=plan_doc,
                            tables=result.tables, solver=solver, stats=stats)


def plan_json(result: CompileResult) -> dict:
    an, plan = result.analysis, result.plan
    order = an.order()
    by_name = an.net.by_name
    return {
        "trajectory": [marking_list(m, order) for m in plan.trajectory],
        "transitions": list(plan.transitions),
        "policy": [{"from": marking_list(m, order), "transition": t,
                    "to": marking_list(by_name[t].target, order),
                    "cost_to_go": round(plan.cost_to_go[m], 4)}
                   for m, t in sorted(plan.policy.items(), key=lambda kv: (len(kv[0]), sorted(kv[0])))],
        "dead_ends": [marking_list(m, order) for m in plan.dead_ends],
        "edges": {name: {"from": marking_list(e.source, order), "to": marking_list(e.target, order),
                         "cost": round(e.cost, 4), "median_margin": round(e.median_margin, 4),
                         "relaxed_fraction": round(e.relaxed_fraction, 4),
                         "infeasible_fraction": round(e.infeasible_fraction, 4),
                         "dropped": list(e.dropped)} for name, e in plan.edges.items()},
    }
