"""deca compile, as a list of stages: analysis, planning, tables, accuracy, writing.

    compile_task(task)  ->  CompileResult  ->  write_result(path, result)

Each block of x-slices of a table is an independent work unit (`table_unit`: a TableUnit
record in, a TableBlock out, both plain picklable data), so the tables can be computed on a process pool (--workers) or a Dask cluster
(--cluster), with finished blocks journaled for resumption (compiler/engine.py).
"""
from __future__ import annotations

import time
import functools
from dataclasses import dataclass, field

import numpy as np

from compiler.model.analysis import Analysis
from compiler.model.contact import ContactModel
from compiler.model.states import enumerate_states
from compiler.synthesis.controls import discrete_control
from compiler.tables.interp import Table
from compiler.task.records import Task, marking_list
from compiler.model.petri import PetriNet, Transition, build_net
from compiler.plan.entry import ENTRY
from compiler.plan.planner import Plan, guarded_moves, plan as make_plan, require_plan
from compiler.model.analysis import require_goal
from compiler.synthesis.pipeline import synthesize_batch
from compiler.tables.tablefile import TableRecord, write_table_file
from compiler.engine import run_units
from compiler.tables.grid import (JUMP_DEG, GridSpec, Manifold, assemble, compute_block,
                                  grid_for, manifold_of)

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


def compile_task(task: Task, grid=None, workers: int = 1, progress=None, cluster=None,
                 journal=None) -> CompileResult:
    """Run every stage; `progress(stage, done, total)` is called as work completes.

    The tables' blocks run on `workers` local processes, or on a Dask cluster (an address
    or a Client; compiler/engine.py). journal: an engine.Journal keeping finished blocks,
    so an interrupted compile resumes (engine.Interrupted is raised on Ctrl-C)."""
    seconds = {}
    # with local workers, one of them works beside the state search: the free-space
    # components and the planner's guarded moves need only the contact model
    background = _background() if workers > 1 and cluster is None else None
    try:
        an, guarded = _analyse(task, seconds, progress=(lambda d, n: progress(
            "contact states", d, n)) if progress else None, executor=background)
        require_goal(an)               # an unreachable goal: one line, exit 2, no work

        t0 = time.perf_counter()
        plan = make_plan(an, guarded=guarded.result() if guarded is not None else None)
        require_plan(an, plan)         # nor a plan that does not reach it
        seconds["plan"] = time.perf_counter() - t0
    finally:
        if background is not None:
            # joined before the tables fork their pool (no thread of it left running)
            background.shutdown(wait=True, cancel_futures=True)

    t0 = time.perf_counter()
    shape = tuple(grid) if grid else task.grid
    units = _table_units(an, plan, shape)
    records = _run_units(units, workers, progress, cluster, journal)
    seconds["tables"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    accuracy = _accuracy(an, plan, records)
    seconds["accuracy"] = time.perf_counter() - t0
    return CompileResult(task, an, plan, records, accuracy, seconds, shape)


def _background():
    """One worker process for the jobs beside the state search, or None if none starts."""
    from concurrent.futures import ProcessPoolExecutor
    from compiler.engine import _ignore_sigint
    try:
        return ProcessPoolExecutor(1, initializer=_ignore_sigint)
    except OSError:
        return None


def _analyse(task: Task, seconds: dict, progress=None, executor=None):
    """compiler.model.analysis.analyse, timed in two stages: `search` (the contact model
    and the state search) and `net` (the Petri net, the initial marking, the reachability
    graph). The same steps in the same order; keep it in step with analyse(). With an
    executor, the planner's guarded moves and the search's free space run on it. Returns
    (analysis, the guarded moves' future or None)."""
    t0 = time.perf_counter()
    model = ContactModel(task)
    guarded = None
    if executor is not None:
        try:
            guarded = executor.submit(guarded_moves, model)
        except (OSError, RuntimeError):
            guarded = None
    space = enumerate_states(model, progress=progress, executor=executor)
    t1 = time.perf_counter()
    net = build_net(task, space)
    initial = model.marking_at(task.initial_pose)
    graph = net.reachability_graph(initial)
    t2 = time.perf_counter()
    seconds["search"], seconds["net"] = t1 - t0, t2 - t1
    return Analysis(task, model, space, net, initial, graph, t2 - t0), guarded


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


BLOCK_NODES = 8192       # grid nodes per work unit (x-slices of one table)
UNIT_FORMAT = 6          # bump when TableUnit or table_unit's result changes meaning


def _marking_key(m):
    return (len(m), sorted(m))


@dataclass(frozen=True)
class TableUnit:
    """One block of x-slices of one table: everything a worker needs, canonical by
    construction (markings and sets sorted), so that its key (engine.unit_key, over
    `canonical()`) is the same in every process and on every run. A changed task text,
    grid, block or net gives another key: a journal never returns a result for other
    inputs."""

    task_text: str           # the task file's text (the worker parses it)
    task_path: str           # where it was read from (in the worker's error messages)
    marking: tuple           # the table's marking: pair labels, sorted
    transition: str          # the policy's next transition out of it
    outgoing: tuple          # the controlled transitions out of `marking`, in the net's
                             #   order: (name, source, target, pair, delta +1/-1), markings
                             #   as sorted label tuples
    lo: tuple                # (x mm, y mm, alpha rad) of the table grid's first node
    hi: tuple                # (x mm, y mm, alpha rad) of its last node
    shape: tuple             # (nx, ny, nalpha) grid nodes
    x_range: tuple           # (i0, i1): the block's x-slices, i1 exclusive
    recoverable: tuple       # markings the policy recovers from (sorted label tuples),
                             #   sorted by (size, labels)
    pairs: tuple             # every pair label of a realizable marking, sorted (the
                             #   approach-speed cap checks these)
    manifold: tuple = ()     # where the marking occurs: grid.Manifold.plain() (() is
                             #   Manifold(): ContactModel.project)

    @classmethod
    def make(cls, task, marking, transition, outgoing, grid: GridSpec, x_range,
             recoverable, pairs, manifold: Manifold | None = None) -> "TableUnit":
        return cls(task.text, str(task.path), tuple(sorted(marking)), str(transition),
                   tuple((t.name, tuple(sorted(t.source)), tuple(sorted(t.target)), t.pair,
                          int(t.delta), tuple(sorted(t.pairs))) for t in outgoing),
                   tuple(map(float, grid.lo)), tuple(map(float, grid.hi)),
                   tuple(map(int, grid.shape)), tuple(map(int, x_range)),
                   tuple(sorted((tuple(sorted(m)) for m in recoverable), key=_marking_key)),
                   tuple(sorted(pairs)),
                   manifold.plain() if manifold is not None else ())

    def canonical(self) -> dict:
        """Plain data for the unit's key: every field, in a fixed order, plus the format."""
        fields = {k: getattr(self, k) for k in self.__dataclass_fields__}
        return {"unit": "table-block", "format": UNIT_FORMAT, **fields}

    def grid(self) -> GridSpec:
        return GridSpec(self.lo, self.hi, self.shape)


@dataclass(frozen=True, eq=False)
class TableBlock:
    """A worker's result for one TableUnit (kept in the journal as it arrives)."""

    marking: tuple           # as in the unit
    transition: str
    rows: list               # the inequality rows: [{transition, pair, delta, kind, target}]
    lo: tuple                # grid of the whole table (mm, mm, rad)
    hi: tuple
    x_range: tuple           # (i0, i1) of this block
    arrays: dict             # u, t, feasible, dropped, vmax, smooth of slices i0..i1-1


def _table_units(an: Analysis, plan: Plan, shape) -> list:
    """The work units: blocks of x-slices of each policy marking's table."""
    reach = recoverable_set(an, plan)
    pairs = set().union(*an.space.markings)
    per_slice = int(shape[1]) * int(shape[2])
    step = max(1, BLOCK_NODES // per_slice)
    units = []
    for m, tname in sorted(plan.policy.items(), key=lambda kv: _marking_key(kv[0])):
        if tname == ENTRY:
            continue              # the aligned entry is a move, not a table (plan/entry.py)
        g = grid_for(plan.support[m], an.task.region, shape, an.task.initial_uncertainty)
        outgoing = controlled_transitions(an, plan, m)
        where = manifold_of(an.model, m, plan.support[m], an.task.lever)
        for i0 in range(0, g.shape[0], step):
            units.append(TableUnit.make(an.task, m, tname, outgoing, g,
                                        (i0, min(i0 + step, g.shape[0])), reach, pairs,
                                        where))
    return units


@functools.lru_cache(maxsize=2)
def _model(task_text: str, task_path: str):
    from compiler.model.contact import ContactModel
    from compiler.task.load import parse_task
    task = parse_task(task_text, task_path)
    return task, ContactModel(task)


def table_unit(unit: TableUnit) -> TableBlock:
    """Compute one block of one table (runs in a worker process)."""
    task, model = _model(unit.task_text, unit.task_path)
    transitions = [Transition(n, frozenset(s), frozenset(d), p, int(k), frozenset(ps))
                   for n, s, d, p, k, ps in unit.outgoing]
    net = PetriNet(sorted({p for t in transitions for p in t.source | t.target}), transitions)
    marking = frozenset(unit.marking)
    control = discrete_control(net, marking, net.by_name[unit.transition])
    grid = unit.grid()
    block = compute_block(model, control, grid, task.lever,
                          recoverable=frozenset(frozenset(x) for x in unit.recoverable),
                          pairs=list(unit.pairs), x_range=unit.x_range,
                          manifold=Manifold.of_plain(unit.manifold) if unit.manifold else None)
    rows = [{"transition": r.transition, "pair": r.pair, "delta": int(r.delta), "kind": r.kind,
             "target": sorted(r.target)} for r in block.pop("rows")]
    return TableBlock(unit.marking, unit.transition, rows, grid.lo, grid.hi, unit.x_range,
                      block)


def _run_units(units, workers, progress, cluster=None, journal=None) -> list:
    report = (lambda done, total, resumed: progress("tables", done, total)) if progress else None
    blocks = run_units(table_unit, units, workers=workers, cluster=cluster, journal=journal,
                       progress=report, what="table blocks")
    tables: dict = {}
    for b in blocks:                 # units are in table order, blocks in x order
        tables.setdefault((b.marking, b.transition), []).append(b)
    out = []
    for (m, tname), bs in tables.items():
        out.append(TableRecord(frozenset(m), tname, bs[0].rows, tuple(bs[0].lo),
                               tuple(bs[0].hi), assemble([b.arrays for b in bs])))
    return out


# --- accuracy: interpolated vs exact at realizable configurations off the grid -----------

# Below this margin t of (20)-(21) the optimal direction is ill-conditioned: with t near 0
# the rows nearly tight at the optimum change from one configuration to the next, so the
# exact command can swing by tens of degrees between neighbouring configurations, and no
# table (nor the online solver, a millisecond later) reproduces it. Such samples are
# counted, not averaged.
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
    """Write the table file; its size in bytes. Adds the `write` stage to result.seconds."""
    t0 = time.perf_counter()
    an, plan = result.analysis, result.plan
    order = an.order()
    kept = {t.name for m in an.net.markings for t in controlled_transitions(an, plan, m)}
    net = {"places": list(an.net.places),
           "transitions": [{"name": t.name, "from": marking_list(t.source, order),
                            "to": marking_list(t.target, order), "pair": t.pair,
                            "pairs": marking_list(t.pairs, order),
                            "delta": t.delta} for t in an.net.transitions if t.name in kept],
           "reachable": [marking_list(m, order) for m in an.graph.nodes],
           "initial": marking_list(an.initial, order),
           "goal": marking_list(an.task.goal_marking, order)}
    plan_doc = plan_json(result)
    solver = {"method": "exact min-norm enumeration (Gilbert)", "tol": SOLVER_TOL,
              "relaxation": "fewest disabling rows, recoverable first, then largest margin",
              "jump_deg": JUMP_DEG}
    stats = {"seconds": dict(result.seconds), "grid": list(result.grid),
             "accuracy_deg": result.accuracy["overall"], "search": an.space.stats}
    size = write_table_file(path, task=result.task, net=net, plan=plan_doc,
                            tables=result.tables, solver=solver, stats=stats)
    result.seconds["write"] = time.perf_counter() - t0     # not in the file's own stats
    return size


def plan_json(result: CompileResult) -> dict:
    an, plan = result.analysis, result.plan
    order = an.order()
    doc = {
        "trajectory": [marking_list(m, order) for m in plan.trajectory],
        "transitions": list(plan.transitions),
        "policy": [{"from": marking_list(m, order), "transition": t,
                    "to": marking_list(plan.target(an.net, t), order),
                    "cost_to_go": round(plan.cost_to_go[m], 4)}
                   for m, t in sorted(plan.policy.items(), key=lambda kv: (len(kv[0]), sorted(kv[0])))],
        "dead_ends": [marking_list(m, order) for m in plan.dead_ends],
        "edges": {name: {"from": marking_list(e.source, order), "to": marking_list(e.target, order),
                         "cost": round(e.cost, 4), "median_margin": round(e.median_margin, 4),
                         "relaxed_fraction": round(e.relaxed_fraction, 4),
                         "infeasible_fraction": round(e.infeasible_fraction, 4),
                         "dropped": list(e.dropped)} for name, e in plan.edges.items()},
    }
    if plan.entry is not None:
        doc["entry"] = plan.entry.to_json()
    return doc
