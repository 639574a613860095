"""The Petri net of contact states (§2 of the paper).

Places are contact pairs plus the null place p0 (no contact). A marking gamma in {0,1}^p
holds a token in each active pair's place, or in p0 alone when nothing touches. A
transition gains or loses one pair (or several at once, below); its input places are the pairs of its source
state (p0 if none), its output places those of its target (p0 if none). There is one
binary control b_t per transition (the set B). Where the geometry makes several pairs
change at once (an edge landing flush on a surface, a vertex entering a concave corner), a
transition gains or loses all of them (its `pairs`); the one-pair transitions are the
special case (states.multi_pair_events says when a multi-pair one is made).

Enabling. The paper calls a transition place-enabled when each of its input places holds
a token. Because a marking here is the *whole* contact state and a transition names its
whole source state, that reading would let t8, (e-2) -> (e-2)(f-3), fire from (e-2)(b-12)
and produce a state that does not exist. deca therefore uses the equivalent state-machine
reading: a transition is place-enabled exactly when the marking equals its source (inputs
marked, every other place empty, i.e. inhibitor arcs on the rest). A transition fires
only when place-enabled and control-enabled (b_t = 1); firing moves the tokens from the
input to the output places.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import networkx as nx

NULL_PLACE = "null"


@dataclass(frozen=True)
class Transition:
    """A gain or a loss of contact pairs: one pair (the paper's transitions), or several at
    once where the geometry makes them simultaneous (multi-pair events: an edge landing
    flush gains both its ends' pairs, states/multi_pair_events)."""

    name: str            # t1, t2, ... (deterministic order: by source, then target)
    source: frozenset    # marking before
    target: frozenset    # marking after
    pair: str            # the pair gained or lost; of a multi-pair event, the first of
                         #   `pairs` in label order (its representative for one-row code)
    delta: int           # +1 gain, -1 loss (the sign of Delta gamma, eqs. (14), (16))
    pairs: frozenset = None  # every pair gained or lost (Delta gamma's support); None: {pair}

    def __post_init__(self):
        if self.pairs is None:
            object.__setattr__(self, "pairs", frozenset({self.pair}))

    @property
    def multi(self) -> bool:
        """True for an event of several pairs at once."""
        return len(self.pairs) > 1


class PetriNet:
    """Places, transitions, input/output functions and markings of a contact-state net."""

    def __init__(self, places, transitions):
        self.places = (NULL_PLACE,) + tuple(places)      # p0 = null, then the pairs
        self.transitions = tuple(transitions)
        self.by_name = {t.name: t for t in self.transitions}
        self._from: dict = {}
        for t in self.transitions:
            self._from.setdefault(t.source, []).append(t)
        self.markings = tuple(sorted({t.source for t in self.transitions}
                                     | {t.target for t in self.transitions},
                                     key=lambda m: (len(m), sorted(m))))

    @classmethod
    def from_pairs(cls, places, edges, names=None):
        """Build from (source, target) marking pairs that differ by one contact pair.

        Transitions are named t1, t2, ... in the given order, or by `names`
        {(source, target): name} where the task file listed them (the paper's Table 3).
        """
        from compiler.model.states import natural_key

        transitions = []
        for k, (src, dst) in enumerate(edges, start=1):
            changed = src ^ dst
            if not (src < dst or dst < src):
                raise ValueError(f"{sorted(src)} -> {sorted(dst)} both gains and loses pairs")
            pair = min(changed, key=natural_key)
            name = (names or {}).get((src, dst), f"t{k}")
            transitions.append(Transition(name, src, dst, pair, 1 if pair in dst else -1,
                                          frozenset(changed)))
        return cls(places, transitions)

    # --- the paper's vocabulary -------------------------------------------------------
    def vector(self, marking) -> np.ndarray:
        """Marking vector gamma (p x 1 in the paper), places in self.places order."""
        g = np.zeros(len(self.places), dtype=np.int8)
        if not marking:
            g[0] = 1
        for pair in marking:
            g[self.places.index(pair)] = 1
        return g

    def marking_of(self, vector) -> frozenset:
        return frozenset(p for p, v in zip(self.places[1:], vector[1:]) if v)

    def inputs(self, t: Transition) -> tuple:
        """Input function: the places that must hold tokens for t to fire."""
        return tuple(sorted(t.source)) or (NULL_PLACE,)

    def outputs(self, t: Transition) -> tuple:
        """Output function: the places holding tokens after t fires."""
        return tuple(sorted(t.target)) or (NULL_PLACE,)

    def place_enabled(self, marking) -> list:
        """Transitions whose source is this marking (see the module docstring)."""
        return list(self._from.get(frozenset(marking), ()))

    def controls(self, marking, chosen: Transition) -> np.ndarray:
        """B for a chosen next transition: 1 for it, 0 for every other transition."""
        if chosen not in self.place_enabled(marking):
            raise ValueError(f"{chosen.name} is not place-enabled in this marking")
        return np.array([1 if t == chosen else 0 for t in self.transitions], dtype=np.int8)

    def enabled(self, marking, controls) -> list:
        """Transitions both place-enabled and control-enabled."""
        on = {t.name for t, b in zip(self.transitions, controls) if b}
        return [t for t in self.place_enabled(marking) if t.name in on]

    def fire(self, marking, t: Transition) -> frozenset:
        if frozenset(marking) != t.source:
            raise ValueError(f"{t.name} is not place-enabled")
        return t.target

    def between(self, source, target) -> Transition | None:
        for t in self._from.get(frozenset(source), ()):
            if t.target == frozenset(target):
                return t
        return None

    def reachability_graph(self, initial) -> nx.DiGraph:
        """Markings reachable from `initial` by firing place-enabled transitions."""
        import networkx as nx          # here only: a table file's reader needs no networkx

        initial = frozenset(initial)
        graph = nx.DiGraph()
        graph.add_node(initial)

        def successors(m):
            return [t.target for t in self.place_enabled(m)]

        for src, dst in nx.generic_bfs_edges(graph, initial, neighbors=successors,
                                             depth_limit=len(self.markings) + 1):
            graph.add_edge(src, dst, transition=self.between(src, dst).name)
        # generic_bfs_edges yields tree edges only: add the remaining arcs among reached nodes
        for m in list(graph.nodes):
            for t in self.place_enabled(m):
                if t.target in graph:
                    graph.add_edge(m, t.target, transition=t.name)
        return graph


def build_net(task, space, initial=None) -> PetriNet:
    """The net of a task: realizable states, restricted to listed places if the file says so.

    Multi-pair events (space.multi) join the net when the goal cannot be reached from the
    initial marking (default: the one at task.initial_pose, space.initial)
    with one-pair transitions alone: a task the paper's one-contact-at-a-time net already
    solves keeps exactly that net (and its compiled tables)."""
    edges = space.transitions(multi=False)
    if space.multi:
        start = space.initial if initial is None else frozenset(initial)
        if not _joins(edges, start, task.goal_marking):
            edges = space.transitions(multi=True)
    places = list(space.places)
    if task.net_mode == "restrict":
        if task.net_places is not None:
            allowed = set(task.net_places)
            edges = [(s, d) for s, d in edges if s <= allowed and d <= allowed]
            places = [p for p in places if p in allowed]
        if task.net_transitions is not None:
            listed = {(t.source, t.target): t.name for t in task.net_transitions}
            edges = [e for e in edges if e in listed]
            used = {p for s, d in edges for p in s | d}
            places = [p for p in places if p in used]
            return PetriNet.from_pairs(places, edges, names=listed)
    return PetriNet.from_pairs(places, edges)


def _joins(edges, start, goal) -> bool:
    """Whether the directed edges lead from marking `start` to `goal`."""
    if start is None:
        return False
    nxt: dict = {}
    for a, b in edges:
        nxt.setdefault(a, []).append(b)
    seen, todo = {start}, [start]
    while todo:
        m = todo.pop()
        if m == goal:
            return True
        for b in nxt.get(m, ()):
            if b not in seen:
                seen.add(b)
                todo.append(b)
    return goal in seen
