"""From a task to its contact model, realizable states, Petri net and reachability graph.

The first stages of the compiler, shared by `deca inspect`, `deca velocity` and
`deca compile`; pure computation, no I/O.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import networkx as nx
import numpy as np

from compiler.errors import TaskError
from compiler.model.contact import ContactModel
from compiler.task.records import Task, marking_label, marking_list
from compiler.model.petri import PetriNet, build_net
from compiler.model.states import StateSpace, enumerate_states


@dataclass(frozen=True)
class Analysis:
    task: Task
    model: ContactModel
    space: StateSpace
    net: PetriNet
    initial: frozenset       # marking at the initial pose
    graph: nx.DiGraph        # reachability graph from `initial`
    seconds: float           # wall time of the state search

    def order(self):
        return list(self.net.places[1:])

    def sample_q(self, marking):
        """A representative configuration of a marking (internal units), or None."""
        s = self.space.samples.get(frozenset(marking))
        return None if s is None or not len(s) else s[len(s) // 2]


def analyse(task: Task, progress=None) -> Analysis:
    t0 = time.perf_counter()
    model = ContactModel(task)
    space = enumerate_states(model, progress=progress)
    net = build_net(task, space)
    initial = model.marking_at(task.initial_pose)
    graph = net.reachability_graph(initial)
    return Analysis(task, model, space, net, initial, graph, time.perf_counter() - t0)


class GoalUnreachable(TaskError):
    """The task's goal cannot be reached from its initial state (exit status 2)."""


def nearest_to_goal(an: Analysis, k: int = 3) -> list:
    """The reachable contact states whose configurations come nearest the goal pose:
    [(marking, distance mm)] nearest first, distance sqrt(dx^2 + dy^2 + (l dalpha)^2) over
    the marking's samples (l the task's lever)."""
    goal = np.asarray(an.task.goal_pose, float)
    w = np.array([1.0, 1.0, an.task.lever])
    out = []
    for m in an.graph.nodes:
        if not m:
            continue               # free space: its samples may lie in other components
        q = an.space.samples.get(m)
        if q is None or not len(q):
            continue
        d = float(np.sqrt((((np.asarray(q) - goal) * w) ** 2).sum(1)).min())
        out.append((m, d))
    out.sort(key=lambda md: (md[1], len(md[0]), sorted(md[0])))
    return out[:k]


def label_order(an: Analysis) -> list:
    """The place order, followed by any other candidate pair (e.g. a goal pair that is no
    place of the net), so that every marking can be spelt."""
    order = an.order()
    known = set(order)
    return order + [lab for lab in an.model.labels if lab not in known]


def goal_refusal(an: Analysis) -> str | None:
    """Why the goal cannot be reached from the initial state (one line), or None."""
    task = an.task
    if task.goal_marking in an.graph:
        return None
    order = label_order(an)
    unit = task.units.length
    near = ", ".join(f"{marking_label(m, order)} ({d / task.units.mm:.3g} {unit} away)"
                     for m, d in nearest_to_goal(an))
    realizable = task.goal_marking in an.space.samples
    why = ("no sequence of contact transitions joins them" if realizable else
           "the state search found it nowhere in compile.region")
    return (f"goal {marking_label(task.goal_marking, order)} is not reachable from the "
            f"initial state {marking_label(an.initial, order)} ({why}); the reachable "
            f"states nearest the goal pose: {near or 'none'}")


def require_goal(an: Analysis) -> None:
    """Raise GoalUnreachable (one line, exit status 2) unless the goal is reachable; called
    by `deca inspect TASK` and `deca compile` before anything is written."""
    why = goal_refusal(an)
    if why is not None:
        raise GoalUnreachable(why, file=an.task.path,
                              line=an.task.lines.get(("goal", "marking")), key="goal.marking")


def inspect_report(an: Analysis) -> dict:
    """The `deca inspect --json` document (shape documented in docs/json.md)."""
    task, order = an.task, an.order()
    markings = []
    in_net = set(an.net.markings)
    for m in an.space.markings:
        q = an.sample_q(m)
        markings.append({"pairs": marking_list(m, order),
                         "q": task.q_out(q) if q is not None else None,
                         "samples": int(len(an.space.samples.get(m, ()))),
                         "reachable": m in an.graph,
                         # realizable, but every neighbour differs by more than one pair
                         "isolated": m not in in_net})
    listed_places = []
    for p in task.net_places or ():
        listed_places.append({"label": p, "realizable": p in an.space.places})
    listed_transitions = []
    for t in task.net_transitions or ():
        ours = an.net.between(t.source, t.target)
        realizable = t.source in an.space.samples and t.target in an.space.samples
        listed_transitions.append({
            "name": t.name, "from": marking_list(t.source, None), "to": marking_list(t.target, None),
            "realizable": bool(realizable), "ours": ours.name if ours else None,
            "missing": [marking_list(m, None) for m in (t.source, t.target)
                        if m not in an.space.samples]})
    return {
        "task": task.name, "file": task.path, "sha256": task.sha256,
        "units": {"length": task.units.length, "angle": task.units.angle},
        "null_place": "null",
        "places": order,
        "transitions": [{"name": t.name, "from": marking_list(t.source, order),
                         "to": marking_list(t.target, order), "pair": t.pair,
                         "pairs": marking_list(t.pairs, order),
                         "kind": "gain" if t.delta > 0 else "loss"} for t in an.net.transitions],
        "markings": markings,
        "initial": marking_list(an.initial, order),
        "goal": marking_list(task.goal_marking, order),
        "reachable": an.graph.number_of_nodes(),
        "goal_reachable": task.goal_marking in an.graph,
        "unreachable_goal_from": [marking_list(m, order) for m in an.graph
                                  if not nx.has_path(an.graph, m, task.goal_marking)]
        if task.goal_marking in an.graph else None,
        "listed": {"mode": task.net_mode, "places": listed_places,
                   "transitions": listed_transitions},
        "search": {**an.space.stats, "seconds": round(an.seconds, 3)},
        "free_space": {"components": an.space.stats.get("free_components"),
                       "initial_component": an.space.start},
    }
