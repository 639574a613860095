"""The state search finds what a user's task needs (issue 13): the initial and goal markings
at their poses, edge-on-edge families in tight fits, multi-pair events where the geometry
makes several pairs change at once, and free space split into its connected components."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compiler.model.analysis import analyse, goal_refusal
from compiler.model.contact import ContactModel
from compiler.model.freespace import FreeSpace
from compiler.model.states import _flush_families, flush_angles
from compiler.task.load import load_task

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
M = frozenset


@pytest.fixture(scope="module")
def corner():
    return analyse(load_task(TASKS / "corner_block.yaml"))


@pytest.fixture(scope="module")
def tight():
    return analyse(load_task(TASKS / "tight_peg.yaml"))


def test_corner_block_goal_is_reached_by_multi_pair_events(corner):
    goal = M({"a-12", "b-12", "a-13", "d-13"})
    assert corner.task.goal_marking == goal
    assert goal_refusal(corner) is None
    assert goal in corner.graph
    # no state has three of the four pairs: flush on one surface makes the other flush too
    assert not any(len(m) == 3 and m < goal for m in corner.space.markings)
    into_goal = [t for t in corner.net.transitions if t.target == goal]
    assert into_goal and all(t.multi and t.delta == 1 for t in into_goal)
    # flush on the floor, sliding left: the left side lands on the wall, a-13 and d-13 at once
    t = corner.net.between(M({"a-12", "b-12"}), goal)
    assert t is not None and t.pairs == M({"a-13", "d-13"}) and t.pair == "a-13"
    back = corner.net.between(goal, M({"a-12", "b-12"}))
    assert back is not None and back.delta == -1 and back.pairs == t.pairs


def test_multi_pair_events_have_no_realizable_state_between(corner, tight):
    for an in (corner, tight):
        known = set(an.space.markings)
        for t in an.net.transitions:
            small, big = sorted((t.source, t.target), key=len)
            assert small < big and t.pairs == big - small
            if t.multi:
                assert not any(small < m < big for m in known), (sorted(small), sorted(big))


def test_tight_peg_seated_state_found_and_reachable(tight):
    goal = M({"b-9", "c-9"})
    assert goal in tight.space.samples
    assert goal_refusal(tight) is None
    q = tight.space.samples[goal]
    assert np.all(tight.model.separation(q) >= -tight.model.tol_overlap)
    assert all(tight.model.marking_at(qk) == goal for qk in q)


def test_flush_family_search_finds_the_seated_state_without_the_goal_pose():
    """0.02 mm per side: the seated state lives on an interval 0.04 mm long of a 20 mm
    slide; the search's middles of the cut intervals find it, the goal pose aside."""
    task = load_task(TASKS / "tight_peg.yaml")
    model = ContactModel(task)
    (xlo, xhi), (ylo, yhi), (alo, ahi) = task.region

    def inside(q):
        return (q[:, 0] >= xlo) & (q[:, 0] <= xhi) & (q[:, 1] >= ylo) & (q[:, 1] <= yhi)

    found: dict = {}
    _flush_families(model, flush_angles(model, alo, ahi), inside, found, 48,
                    {"candidates": 0, "classified": 0})
    seated = M({"b-9", "c-9"})
    assert seated in found
    x = np.array(found[seated])[:, 0]
    assert np.all((x > 9.96) & (x < 10.0))                     # between the two walls


def test_paper_tasks_keep_their_one_pair_nets():
    """Multi-pair events join a net only where one-pair transitions cannot reach the goal:
    the paper's tasks keep the nets (and tables) they had."""
    for name in ("single_peg",):
        an = analyse(load_task(TASKS / f"{name}.yaml"))
        assert an.space.multi                       # the geometry has such events ...
        assert not any(t.multi for t in an.net.transitions)   # ... the net needs none
        assert an.space.stats["free_components"] == 1


def test_free_space_components_of_the_barred_peg():
    task = load_task(Path(__file__).parent / "refused_tasks" / "barred_peg.yaml")
    model = ContactModel(task)
    alo, ahi = task.region[2]
    fs = FreeSpace(model, task.region, np.linspace(alo, ahi, 61))
    outside = fs.component(task.initial_pose)
    inside = fs.component([9.0, 45.0, 0.0])       # upright in the hole, its top below the bar
    assert outside is not None and inside is not None and outside != inside
    assert fs.component([9.0, 60.0, 0.02]) == inside
    # the tight peg's 0.04 mm channel is one component with the space above the hole
    task = load_task(TASKS / "tight_peg.yaml")
    model = ContactModel(task)
    fs = FreeSpace(model, task.region, np.concatenate([np.linspace(*task.region[2], 61), [0]]))
    assert fs.components() == 1
    assert fs.component([9.98, 60.0, 0.0]) == fs.component(task.initial_pose)
    assert fs.component([9.98, 60.0, 0.01]) is None              # tilted: it does not fit


def test_fast_separation_is_the_same_to_the_bit():
    """freespace.Separation (cached normals, batched pieces) against geometry.separation,
    one configuration at a time and in batches, on every bundled task."""
    from compiler.model.freespace import Separation
    rng = np.random.default_rng(5)
    for name in ("single_peg", "dual_peg", "tight_peg", "corner_block"):
        model = ContactModel(load_task(TASKS / f"{name}.yaml"))
        (xlo, xhi), (ylo, yhi), (alo, ahi) = model.task.region
        q = np.stack([rng.uniform(xlo, xhi, 300), rng.uniform(ylo, yhi, 300),
                      rng.uniform(alo, ahi, 300)], 1)
        fast = Separation(model)
        want = model.separation(q)
        assert np.array_equal(fast(q), want)
        assert np.array_equal(np.concatenate([fast(q[i:i + 40]) for i in range(0, 300, 40)]),
                              want)
        assert np.array_equal(np.array([fast(qk[None])[0] for qk in q[:50]]), want[:50])


def test_component_many_is_component_point_by_point():
    # component_many batches the slice lookups (compiler/model/freespace.py): the same
    # component for every point, on a slice's angle or between slices
    from compiler.model.states import _free_space, flush_angles
    model = ContactModel(load_task(Path(__file__).resolve().parents[1] / "tasks"
                                   / "counterbore_peg.yaml"))
    (xlo, xhi), (ylo, yhi), (alo, ahi) = model.task.region
    alphas = np.unique(np.concatenate([np.linspace(alo, ahi, 61),
                                       flush_angles(model, alo, ahi)]))
    fs = _free_space(model, model.task.region, alphas)
    rng = np.random.default_rng(0)
    a = np.where(rng.random(800) < 0.5, rng.choice(alphas, 800), rng.uniform(alo, ahi, 800))
    Q = np.stack([rng.uniform(xlo, xhi, 800), rng.uniform(ylo, yhi, 800), a], 1)
    assert fs.component_many(Q) == [fs.component(q) for q in Q]


def test_neighbour_components_batched_over_markings_are_each_markings():
    from compiler.model.freespace import neighbour_components
    from compiler.model.neighbours import neighbour_components_many
    from compiler.model.states import _free_space, enumerate_states
    model = ContactModel(load_task(Path(__file__).resolve().parents[1] / "tasks"
                                   / "single_peg.yaml"))
    space = enumerate_states(model)
    alphas = np.unique(np.concatenate([s[:, 2] for s in space.samples.values()]))
    fs = _free_space(model, model.task.region, alphas)
    items = [(m, space.samples[m]) for m in space.markings if m]
    assert neighbour_components_many(model, fs, items) == [
        neighbour_components(model, fs, m, Q) for m, Q in items]
