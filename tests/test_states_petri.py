"""Realizable contact states and the Petri net of §2 (places, transitions, B, firing)."""
from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from compiler.model.analysis import analyse
from compiler.model.petri import NULL_PLACE, PetriNet
from compiler.task.load import load_task

TASKS = Path(__file__).parent.parent / "tasks"
M = frozenset


@pytest.fixture(scope="module")
def single():
    return analyse(load_task(TASKS / "single_peg.yaml"))


@pytest.fixture(scope="module")
def dual():
    return analyse(load_task(TASKS / "dual_peg.yaml"))


@pytest.fixture(params=["single", "dual"])
def an(request):
    return request.getfixturevalue(request.param)


def test_every_sample_realizes_its_marking(an):
    model = an.model
    assert an.space.markings, "no realizable marking found"
    for marking in an.space.markings:
        q = an.space.samples[marking]
        assert len(q) >= 1
        # touching allowed, overlap beyond tol_overlap (1e-8 x the scene's scale) not
        assert np.all(model.separation(q) >= -model.tol_overlap), marking
        for qk in q:
            assert model.marking_at(qk) == marking
        (xlo, xhi), (ylo, yhi), (alo, ahi) = an.task.region
        assert np.all((q[:, 0] >= xlo) & (q[:, 0] <= xhi) & (q[:, 1] >= ylo)
                      & (q[:, 1] <= yhi) & (q[:, 2] >= alo) & (q[:, 2] <= ahi))


def test_places_are_the_pairs_of_realizable_markings(an):
    used = set().union(*an.space.markings)
    assert set(an.space.places) == used
    assert an.net.places[0] == NULL_PLACE
    assert set(an.net.places[1:]) <= used


def _assert_path(an, states):
    for a, b in zip(states, states[1:]):
        assert a in an.space.samples and b in an.space.samples
        t = an.net.between(a, b)
        assert t is not None, (sorted(a), sorted(b))
        assert len(a ^ b) == 1 and t.pair in a ^ b
        assert an.graph.has_edge(a, b)
        assert an.graph.edges[a, b]["transition"] == t.name


def test_single_peg_event_trajectory_of_section_4_2(single):
    # t11, t19, t15 of the paper: {b-5} -> {1-e, b-5} -> {1-e} -> {1-e, b-6}
    path = [M({"b-5"}), M({"1-e", "b-5"}), M({"1-e"}), M({"1-e", "b-6"})]
    assert single.initial == path[0]
    _assert_path(single, path)
    assert single.task.goal_marking == path[-1]
    # the listed places (2): every one a candidate pair; 2-e is not realizable here
    for p in ("b-5", "1-e", "b-6", "c-5", "2-f", "c-7"):
        assert p in single.space.places
    assert "2-e" not in single.space.places


def test_dual_peg_event_trajectory_of_table_3(dual):
    # Table 3: no contact -(t1)-> (a-10) -(t5)-> (a-10)(e-2) -(t6)-> (e-2); e-2 is 2-e
    path = [M(), M({"a-10"}), M({"2-e", "a-10"}), M({"2-e"})]
    assert dual.initial == M()
    _assert_path(dual, path)
    goal = M({"a-11", "b-11"})
    assert dual.task.goal_marking == goal
    assert goal in dual.graph
    assert nx.has_path(dual.graph, dual.initial, goal)
    # "Must show": every pair that Table 3 names is a candidate pair of the geometry
    for p in ("a-10", "2-e", "3-e", "b-10", "3-f", "b-12", "7-h", "d-15"):
        assert p in dual.model.index


def test_marking_vector_with_null_place(an):
    net = an.net
    v0 = net.vector(M())
    assert v0.shape == (len(net.places),)
    assert v0[0] == 1 and v0[1:].sum() == 0
    for m in net.markings:
        v = net.vector(m)
        assert set(np.unique(v)) <= {0, 1}
        assert net.marking_of(v) == m
        assert v[0] == (0 if m else 1)
        assert v[1:].sum() == len(m)


def test_place_enabled_controls_enabled_fire(an):
    net = an.net
    for m in net.markings:
        pe = net.place_enabled(m)
        assert all(t.source == m for t in pe)
        for t in pe:
            B = net.controls(m, t)
            assert B.shape == (len(net.transitions),)
            assert B.sum() == 1 and B[net.transitions.index(t)] == 1
            assert net.enabled(m, B) == [t]
            assert net.fire(m, t) == t.target
            assert len(t.source ^ t.target) == 1
            assert t.delta == (1 if t.pair in t.target else -1)
            assert net.inputs(t) == (tuple(sorted(t.source)) or (NULL_PLACE,))
            assert net.outputs(t) == (tuple(sorted(t.target)) or (NULL_PLACE,))
        # all controls zero: nothing is enabled; all one: exactly the place-enabled ones
        assert net.enabled(m, np.zeros(len(net.transitions), int)) == []
        assert net.enabled(m, np.ones(len(net.transitions), int)) == pe


def test_firing_a_transition_not_place_enabled_is_refused(single):
    net = single.net
    t = next(t for t in net.transitions if t.source != single.initial)
    with pytest.raises(ValueError, match="not place-enabled"):
        net.fire(single.initial, t)
    with pytest.raises(ValueError, match="not place-enabled"):
        net.controls(single.initial, t)


def test_reachability_graph_contents(an):
    g, net = an.graph, an.net
    assert an.initial in g
    # every node reachable from the initial marking, closed under firing
    assert set(nx.descendants(g, an.initial)) | {an.initial} == set(g.nodes)
    for m in g.nodes:
        assert {t.target for t in net.place_enabled(m)} == set(g.successors(m))
    for a, b, data in g.edges(data=True):
        t = net.by_name[data["transition"]]
        assert (t.source, t.target) == (a, b)
    # the graph covers the reachable part of the net only
    assert set(g.nodes) <= set(net.markings) | {an.initial}


def test_transitions_are_single_gains_and_losses_both_ways(an):
    edges = {(t.source, t.target) for t in an.net.transitions}
    for src, dst in edges:
        assert (dst, src) in edges
    assert len({t.name for t in an.net.transitions}) == len(an.net.transitions)


def test_toy_net_semantics():
    """A hand-made net: null <-> {x} <-> {x, y}; {y} unreachable without x."""
    null, x, xy, y = M(), M({"x"}), M({"x", "y"}), M({"y"})
    net = PetriNet.from_pairs(["x", "y"], [(null, x), (x, null), (x, xy), (xy, x), (y, xy)])
    assert net.places == ("null", "x", "y")
    assert [t.name for t in net.transitions] == ["t1", "t2", "t3", "t4", "t5"]
    t1, t2, t3, t4, t5 = net.transitions
    assert (t1.pair, t1.delta, t3.pair, t3.delta, t4.delta) == ("x", 1, "y", 1, -1)
    assert net.inputs(t1) == ("null",) and net.outputs(t1) == ("x",)
    assert net.inputs(t3) == ("x",) and net.outputs(t3) == ("x", "y")
    assert net.vector(xy).tolist() == [0, 1, 1]
    assert net.place_enabled(x) == [t2, t3]
    B = net.controls(x, t3)
    assert B.tolist() == [0, 0, 1, 0, 0]
    assert net.enabled(x, B) == [t3]
    assert net.fire(x, t3) == xy
    g = net.reachability_graph(null)
    assert set(g.nodes) == {null, x, xy}
    assert {(a, b): d["transition"] for a, b, d in g.edges(data=True)} == {
        (null, x): "t1", (x, null): "t2", (x, xy): "t3", (xy, x): "t4"}
    assert set(net.reachability_graph(y).nodes) == {null, x, xy, y}


def test_restrict_mode_keeps_the_listed_transition_names(dual):
    from dataclasses import replace

    from compiler.model.petri import build_net
    net = build_net(replace(dual.task, net_mode="restrict"), dual.space)
    listed = {(t.source, t.target): t.name for t in dual.task.net_transitions}
    assert net.transitions
    for t in net.transitions:
        assert t.name == listed[(t.source, t.target)]
