"""Multi-pair events (issue 13): a transition that gains or loses several pairs at once.

The corner block lands flush on the wall from flush on the floor: {a-12, b-12} ->
{a-12, a-13, b-12, d-13} gains a-13 and d-13 together (the policy's step from the floor;
the plan, which enters aligned and lands on the wall first, ends with the mirror event
{a-13, d-13} -> the corner, gaining a-12 and b-12), and the net has the reverse losses. Such a transition has one enabling row per pair, its kept contacts
are the ones it does not lose, a transition that changes only pairs the chosen one changes
puts no disabling row on the command, and the table file keeps every transition's pairs.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compiler.model.analysis import analyse
from compiler.model.petri import PetriNet, Transition
from compiler.plan.planner import plan as make_plan
from compiler.synthesis.controls import DISABLING, ENABLING, discrete_control
from compiler.synthesis.keep import kept_pairs
from compiler.synthesis.pipeline import synthesize, synthesize_batch
from compiler.task.load import load_task

TASKS = Path(__file__).resolve().parents[1] / "tasks"
FLOOR = frozenset({"a-12", "b-12"})
CORNER = frozenset({"a-12", "a-13", "b-12", "d-13"})
WALL = frozenset({"a-13", "d-13"})


@pytest.fixture(scope="module")
def corner():
    an = analyse(load_task(TASKS / "corner_block.yaml"))
    return an, make_plan(an)


def _between(an, src, dst):
    return next(t for t in an.net.transitions if t.source == src and t.target == dst)


def test_the_corner_block_plan_ends_with_a_multi_pair_gain(corner):
    an, plan = corner
    assert plan.trajectory[-2:] == (WALL, CORNER)
    last = an.net.by_name[plan.transitions[-1]]
    assert last.multi and last.pairs == {"a-12", "b-12"} and last.delta == +1
    t = _between(an, FLOOR, CORNER)
    assert plan.policy[FLOOR] == t.name
    assert t.multi and t.pairs == {"a-13", "d-13"} and t.delta == +1
    back = _between(an, CORNER, FLOOR)
    assert back.multi and back.pairs == t.pairs and back.delta == -1


def test_rows_of_a_multi_pair_gain_and_loss(corner):
    an, _ = corner
    gain = discrete_control(an.net, FLOOR, _between(an, FLOOR, CORNER))
    assert gain.n_enabling == 2
    assert [r.pair for r in gain.rows[:2]] == ["a-13", "d-13"]
    assert all(r.kind == ENABLING for r in gain.rows[:2])
    assert all(r.kind == DISABLING for r in gain.rows[2:])
    assert kept_pairs(gain) == ("a-12", "b-12")
    loss = discrete_control(an.net, CORNER, _between(an, CORNER, FLOOR))
    assert loss.n_enabling == 2 and {r.pair for r in loss.rows[:2]} == {"a-13", "d-13"}
    # both lost pairs are lost: only the floor's contacts are kept (eq. 12 on those)
    assert kept_pairs(loss) == ("a-12", "b-12")


def test_a_sub_event_of_the_chosen_one_puts_no_row():
    """Losing {p, q} at once: losing p alone is part of it (no row); losing {q, r} is
    disabled by keeping r (its pair the chosen event does not change); losing r alone
    keeps its own row."""
    S = frozenset({"p-1", "q-1", "r-1"})
    ts = [Transition("t1", S, frozenset({"r-1"}), "p-1", -1, frozenset({"p-1", "q-1"})),
          Transition("t2", S, frozenset({"q-1", "r-1"}), "p-1", -1),
          Transition("t3", S, frozenset({"p-1"}), "q-1", -1, frozenset({"q-1", "r-1"})),
          Transition("t4", S, frozenset({"p-1", "q-1"}), "r-1", -1)]
    net = PetriNet(["p-1", "q-1", "r-1"], ts)
    c = discrete_control(net, S, ts[0])
    assert [(r.transition, r.pair, r.kind) for r in c.rows] == [
        ("t1", "p-1", ENABLING), ("t1", "q-1", ENABLING),
        ("t3", "r-1", DISABLING), ("t4", "r-1", DISABLING)]


def test_one_pair_transitions_keep_their_single_row(corner):
    an, _ = corner
    for t in an.net.transitions:
        if not t.multi:
            c = discrete_control(an.net, t.source, t)
            assert c.n_enabling == 1 and c.rows[0].pair == t.pair
            assert sum(r.kind == ENABLING for r in c.rows) == 1


def test_multi_pair_command_batch_equals_scalar_and_clarabel(corner):
    """The same multi-pair command three ways: the tables' vectorised exact path, the online
    scalar exact path, and cvxpy + Clarabel (the independent one), at realizable samples;
    both gained pairs close under it."""
    an, _ = corner
    control = discrete_control(an.net, FLOOR, _between(an, FLOOR, CORNER))
    Q = an.space.samples[FLOOR][:6]
    lever = an.task.lever
    batch = synthesize_batch(an.model, control, Q, lever)
    assert batch.feasible.all(), "the flush landing is feasible from flush on the floor"
    for n, q in enumerate(Q):
        one = synthesize(an.model, control, q, lever, solver="exact")
        assert one.feasible
        np.testing.assert_allclose(one.u, batch.u[n], atol=1e-9)
        ref = synthesize(an.model, control, q, lever, solver="clarabel")
        assert ref.feasible
        cos = float(np.dot(ref.u, batch.u[n]))
        assert cos > np.cos(np.radians(2.0)), f"clarabel and exact differ by > 2 deg at {q}"
    _, grad = an.model.segment_gradients(Q, which=[an.model.index[p] for p in ("a-13", "d-13")])
    closing = -np.einsum("nki,ni->nk", grad, batch.qdot)
    assert (closing > 0).all(), "both pairs close (their distance falls) under the command"


def test_table_file_keeps_the_pairs(tmp_path, corner):
    from compiler.compile import compile_task, write_result
    from compiler.tables.tablefile import read_table_file

    an, _ = corner
    result = compile_task(an.task, grid=(6, 6, 6), workers=1)
    path = tmp_path / "corner.h5"
    write_result(path, result)
    net: PetriNet = read_table_file(path).net.petri()
    by_name = {t.name: t for t in an.net.transitions}
    assert any(t.multi for t in net.transitions)
    for t in net.transitions:
        assert t.pairs == by_name[t.name].pairs


def test_executor_carries_a_multi_pair_event_through_its_intermediate_state(compiled_table,
                                                                             corner):
    """The block flush on the floor lands flush on the wall with one corner first:
    {a-12, a-13, b-12} is not a state of the net but the planned two-pair gain {a-12, b-12}
    -> {a-12, a-13, b-12, d-13} under way; the executor goes on with that gain's command
    (event in_progress) instead of treating the marking as unknown."""
    from runtime.executor import Observation, table_controller
    from runtime.tableset import TableSet

    ts = TableSet.load(compiled_table("corner_block", 8))
    src, mid = FLOOR, frozenset({"a-12", "a-13", "b-12"})
    assert ts.targets[ts.policy[src]] == CORNER
    assert mid not in ts.policy
    q = tuple(float(v) for v in corner[0].space.samples[src][0])
    c = table_controller(ts, speed=100.0)
    first = c.decide(Observation(src, q, 0.0))
    during = c.decide(Observation(mid, q, 0.001))
    assert during.mode == "in_progress" and c.events.get("in_progress") == 1
    assert during.transition == first.transition == ts.policy[src]
    np.testing.assert_allclose(during.qdot, first.qdot, atol=1e-12)
    # without the event under way the same marking is not in progress
    fresh = table_controller(ts, speed=100.0)
    assert fresh.decide(Observation(mid, q, 0.0)).mode != "in_progress"
