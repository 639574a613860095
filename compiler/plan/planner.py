"""Event-trajectory planning and the contingency policy.

Every transition the net can take from a reachable marking gets a cost from the velocity
synthesis at the configurations where that marking occurs (the state search's samples):

    cost(M -> M') = 1 + 4 (1 - t~) + 5 r + 20 f

  t~  median max-min margin of the command (distance to the nearest constraint hyperplane
      in u-space, in [0, 1]; 1 means every unwanted transition is as far excluded as can be)
  r   fraction of those configurations where disabling constraints had to be dropped
      (unwanted successors are then no longer excluded: the command is riskier)
  f   fraction where no direction satisfies even the enabling condition strictly

The 1 counts events (shorter trajectories are simpler, §4.1); the weights make one fully
relaxed transition cost as much as about six clean ones, and an infeasible one as much as
twenty. A gain is costed where it happens, at the samples of its target state (on the
boundary of the source state); a loss at the samples of its source state.

From no contact the geometry makes every single contact adjacent, but the part cannot reach
them all first from where it starts: arcs out of the null marking are kept only to the
first contacts of guarded straight moves from the initial uncertainty box (guarded.py),
costed at those contact configurations, plus 20 (1 - p) where p is the largest fraction of
the initial box that one straight motion brings to that contact first: a first contact
that only a lucky start reaches is as bad as an infeasible command. One more arc leaves no
contact where the goal lies in an opening: the aligned entry (entry.py), costed 1 + 20 (1 - p)
by the share p of its entry poses that meet the goal's contacts first, and kept only where
no contact is a stage of the task. The optimal event trajectory is the cheapest path from the initial marking to the
goal (Dijkstra); the contingency policy is the first transition of the cheapest path from
every reachable marking to the goal, so that after any unwanted transition the executor
knows its recovery (the paper's 4-5-3, then 6-7-3 in §5.2).
"""
from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from compiler.model.analysis import Analysis
from compiler.synthesis.controls import discrete_control
from compiler.task.records import marking_label
from compiler.plan.entry import ENTRY, EntrySpec, entry_outcome, entry_spec
from compiler.plan.guarded import first_contacts, initial_box, sphere_directions
from compiler.synthesis.pipeline import synthesize_batch

GUARDED_STARTS, GUARDED_DIRECTIONS = 16, 160

W_MARGIN, W_RELAXED, W_INFEASIBLE = 4.0, 5.0, 20.0


@dataclass(frozen=True)
class EdgeCost:
    transition: str          # transition name
    source: frozenset
    target: frozenset
    cost: float
    median_margin: float     # t~ above
    relaxed_fraction: float  # r above
    infeasible_fraction: float  # f above
    dropped: tuple           # transitions dropped anywhere in the samples (not guaranteed)


@dataclass(frozen=True)
class Plan:
    trajectory: tuple        # markings from the initial one to the goal
    transitions: tuple       # transition names along the trajectory
    policy: dict             # marking -> transition name (every marking that reaches the goal)
    cost_to_go: dict         # marking -> cost of its cheapest path to the goal
    dead_ends: tuple         # reachable markings from which the goal cannot be reached
    edges: dict              # transition name -> EdgeCost
    support: dict            # marking -> (k, 3) configurations its table must cover
    null_targets: tuple = ()  # first contacts of guarded moves from the initial box
    null_hits: dict = None    # first contact -> configurations where guarded moves meet it
    starts: np.ndarray = None  # the initial box's sample configurations
    entry: EntrySpec | None = None  # the aligned entry, where the policy takes it from null
    entry_target: frozenset | None = None  # the contact state the entry meets first

    def target(self, net, tname: str) -> frozenset:
        """The contact state the policy's transition `tname` leads to."""
        return self.entry_target if tname == ENTRY else net.by_name[tname].target


def guarded_moves(model):
    """The guarded moves from the initial box: (starts, first_contacts's (q, markings,
    ray)). Needs only the contact model: compile runs it beside the state search."""
    starts = initial_box(model.task, GUARDED_STARTS)
    return starts, first_contacts(model, starts, sphere_directions(GUARDED_DIRECTIONS),
                                  model.task.lever)


def null_support(an: Analysis, guarded=None) -> dict:
    """First contacts of guarded moves from the initial box: target marking -> configurations.
    guarded: guarded_moves(an.model), if already computed."""
    starts, (qc, marks, ray) = guarded if guarded is not None else guarded_moves(an.model)
    out: dict = {}
    counts: dict = {}     # (marking, direction) -> starts that reach it first
    for q, m, r in zip(qc, marks, ray):
        if m and m in an.graph:
            out.setdefault(m, []).append(q)
            key = (m, int(r) % GUARDED_DIRECTIONS)
            counts[key] = counts.get(key, 0) + 1
    robust: dict = {}     # marking -> largest fraction of the box one direction brings there
    for (m, _), c in counts.items():
        robust[m] = max(robust.get(m, 0.0), c / len(starts))
    return {m: np.array(v) for m, v in out.items()}, starts, robust


def support(an: Analysis, guarded=None):
    """Configurations per marking for costs and tables (null: the guarded-move region)."""
    sup = {m: an.space.samples[m] for m in an.graph.nodes if m in an.space.samples}
    hits, starts, robust = null_support(an, guarded)
    null = frozenset()
    if null in an.graph:
        sup[null] = np.vstack([starts] + list(hits.values())) if hits else starts
        # the approach may turn the part (the posture objective does): the null table
        # covers the region's whole alpha range over the approach's x-y box
        ends = np.repeat(sup[null].mean(0, keepdims=True), 2, 0)
        ends[:, 2] = an.task.region[2]
        sup[null] = np.vstack([sup[null], ends])
    return sup, {"configurations": hits, "robustness": robust, "starts": starts}


def edge_costs(an: Analysis, recoverable=None, sup=None, hits=None) -> dict:
    """Cost every transition between reachable markings (see the module docstring)."""
    if sup is None:
        sup, hits = support(an)
    out = {}
    lever = an.task.lever
    can_reach = _reaches_goal(an)
    prefer = frozenset(recoverable if recoverable is not None else can_reach)
    for m in an.graph.nodes:
        for t in an.net.place_enabled(m):
            if t.target not in an.graph:
                continue
            if not m:                     # from no contact: guarded-move first contacts only
                Q = hits["configurations"].get(t.target)
            elif t.delta > 0:             # a gain happens on the target's configurations
                Q = sup.get(t.target)
            else:                         # a loss on the source's
                Q = sup.get(m)
            if Q is None or not len(Q):
                continue
            control = discrete_control(an.net, m, t)
            # the cost is the paper's: eq. (20)'s max-min margin of the discrete control,
            # whatever objective then picks the executed command (tables use "posture")
            res = synthesize_batch(an.model, control, Q, lever, recoverable=prefer,
                                   objective="maxmin", guard=False)
            relaxed = res.dropped.any(axis=1)
            margin = float(np.median(res.t))
            r, f = float(relaxed.mean()), float((~res.feasible).mean())
            names = sorted({res.rows[k].transition for k in np.flatnonzero(res.dropped.any(0))})
            cost = 1.0 + W_MARGIN * (1.0 - margin) + W_RELAXED * r + W_INFEASIBLE * f
            if not m:
                cost += W_INFEASIBLE * (1.0 - hits["robustness"].get(t.target, 0.0))
            out[t.name] = EdgeCost(t.name, m, t.target, cost, margin, r, f, tuple(names))
    return out


def _reaches_goal(an: Analysis) -> frozenset:
    goal = an.task.goal_marking
    if goal not in an.graph:
        return frozenset()
    return frozenset(nx.ancestors(an.graph, goal) | {goal})


def plan(an: Analysis, guarded=None) -> Plan:
    """Optimal event trajectory and contingency policy from the edge costs. guarded:
    guarded_moves(an.model), if already computed."""
    sup, hits = support(an, guarded)
    edges = edge_costs(an, sup=sup, hits=hits)
    goal, initial = an.task.goal_marking, an.initial
    null = frozenset()
    g = nx.DiGraph()
    g.add_nodes_from(an.graph.nodes)
    for e in edges.values():
        g.add_edge(e.source, e.target, weight=e.cost, transition=e.transition)
    if goal not in g:
        return Plan((), (), {}, {}, tuple(sorted(g.nodes, key=_key)), edges, sup,
                    tuple(hits["configurations"]), hits["configurations"], hits["starts"])
    spec, arrival = _entry_arc(an, edges)
    if spec is not None:
        with_entry = g.copy()
        e = edges[ENTRY]
        if not (g.has_edge(null, arrival) and g.edges[null, arrival]["weight"] <= e.cost):
            with_entry.add_edge(null, arrival, weight=e.cost, transition=ENTRY)
        solved = _solve(with_entry, goal, initial)
        # the entry is kept where the policy takes it from no contact and no contact is a
        # stage of the task (it starts there, or its trajectory passes through it); else
        # the plan is the one without it, so that nothing else routes through a move the
        # executor will not make
        if solved[0].get(null) == ENTRY and (not initial or null in solved[3]):
            policy, dist, dead, traj, names = solved
        else:
            spec, arrival = None, None
            del edges[ENTRY]
    if spec is None:
        policy, dist, dead, traj, names = _solve(g, goal, initial)
        if initial:
            # No contact is not a stage of this task (it starts in contact): when contact
            # is lost the executor keeps its last command to regain it, rather than follow
            # a command computed for the whole region.
            policy.pop(null, None)
    if null in policy and spec is None:
        # the table from no contact covers the way from the initial box to the chosen
        # first contact, not every first contact in the region
        target = an.net.by_name[policy[null]].target
        sup[null] = np.vstack([hits["starts"], hits["configurations"][target]])
    return Plan(traj, names, policy, dict(dist), dead, edges, sup, tuple(hits["configurations"]),
                hits["configurations"], hits["starts"], spec, arrival)


def _solve(g, goal, initial):
    """(policy, cost-to-go, dead ends, trajectory, its transitions): the cheapest path from
    every marking to the goal, by Dijkstra on the reversed graph."""
    dist, paths = nx.single_source_dijkstra(g.reverse(copy=False), goal, weight="weight")
    policy = {}
    for m, path in paths.items():
        if m == goal:
            continue
        nxt = path[-2]          # reversed path: goal ... m; the step after m is path[-2]
        policy[m] = g.edges[m, nxt]["transition"]
    dead = tuple(sorted((m for m in g.nodes if m not in dist), key=_key))
    if initial in dist:
        traj = tuple(reversed(paths[initial]))
        names = tuple(g.edges[a, b]["transition"] for a, b in zip(traj, traj[1:]))
    else:
        traj, names = (), ()
    return policy, dist, dead, traj, names


def _entry_arc(an: Analysis, edges: dict):
    """(EntrySpec, first marking) of the task's aligned entry (entry.py), its arc added to
    `edges` under ENTRY; (None, None) where the task has none or it meets nothing known.
    Costed as the guarded moves from no contact are: 1 + 20 (1 - p), p the share of entry
    poses whose insertion meets it first (no max-min margin: the move is not synthesized,
    and p already counts every entry that meets another state)."""
    null = frozenset()
    if null not in an.graph:
        return None, None
    spec = entry_spec(an.task)
    outcome = entry_outcome(an.model, spec)
    if outcome is None or outcome[0] not in an.graph:
        return None, None
    target, p, _ = outcome
    edges[ENTRY] = EdgeCost(ENTRY, null, target, 1.0 + W_INFEASIBLE * (1.0 - p), 1.0, 0.0,
                            1.0 - p, ())
    return spec, target


def require_plan(an: Analysis, p: Plan) -> None:
    """Refuse (one line, exit status 2) a plan with no trajectory from the initial state to
    the goal: called by `deca compile` before any table is computed."""
    if p.trajectory:
        return
    from compiler.model.analysis import GoalUnreachable, label_order, require_goal
    require_goal(an)                       # the goal is not even in the net's reach
    order = label_order(an)
    raise GoalUnreachable(
        f"no planned trajectory from {marking_label(an.initial, order)} to the goal "
        f"{marking_label(an.task.goal_marking, order)}: every path to it has a transition "
        f"that no sampled configuration can cost (from no contact, only the first contacts "
        f"of guarded moves from the initial box count)", file=an.task.path,
        line=an.task.lines.get(("goal", "marking")), key="goal.marking")


def _key(m):
    return (len(m), sorted(m))
