"""Multi-pair events (issue 13): a transition that gains or loses several pairs at once.

The tight peg's plan ends with one: {a-7, b-9, c-7, c-9} -> {b-9, c-9}, the peg flush on the
left wall and on the bottom leaving the wall (a-7 and c-7 lost together). Its rows are one
enabling row per pair, its kept contacts are the ones it does not lose, a one-pair loss that
is part of it puts no disabling row on the command, and the table file keeps its pairs.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compiler.model.analysis import analyse
from compiler.model.petri import PetriNet
from compiler.plan.planner import plan as make_plan
from compiler.synthesis.controls import DISABLING, ENABLING, discrete_control
from compiler.synthesis.keep import kept_pairs
from compiler.synthesis.pipeline import synthesize, synthesize_batch
from compiler.task.load import load_task

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def tight():
    an = analyse(load_task(TASKS / "tight_peg.yaml"))
    return an, make_plan(an)


def _multi(an):
    return [t for t in an.net.transitions if t.multi]


def test_the_tight_peg_plan_uses_a_multi_pair_loss(tight):
    an, plan = tight
    assert _multi(an), "the tight peg's net has multi-pair events"
    steps = list(zip(plan.trajectory, plan.trajectory[1:]))
    multi = [(a, b) for a, b in steps if len(a ^ b) > 1]
    assert (frozenset({"a-7", "b-9", "c-7", "c-9"}), frozenset({"b-9", "c-9"})) in multi


def test_rows_of_a_multi_pair_event(tight):
    an, _ = tight
    src = frozenset({"a-7", "b-9", "c-7", "c-9"})
    chosen = next(t for t in an.net.transitions
                  if t.source == src and t.target == frozenset({"b-9", "c-9"}))
    assert chosen.pairs == {"a-7", "c-7"} and chosen.delta == -1
    control = discrete_control(an.net, src, chosen)
    enabling = [r for r in control.rows if r.kind == ENABLING]
    assert control.n_enabling == 2
    assert [r.pair for r in control.rows[:2]] == [chosen.pair, *sorted(chosen.pairs - {chosen.pair})]
    assert {r.pair for r in enabling} == {"a-7", "c-7"}
    assert all(r.kind == DISABLING for r in control.rows[2:])
    # both lost pairs are lost: only the bottom's contacts are kept (eq. 12 on those)
    assert kept_pairs(control) == ("b-9", "c-9")
    # a transition out of src that changes only pairs the chosen one changes puts no row
    for t in an.net.place_enabled(src):
        if t != chosen and t.pairs <= chosen.pairs and t.delta == chosen.delta:
            assert all(r.transition != t.name for r in control.rows)


def test_one_pair_transitions_keep_their_single_row(tight):
    an, _ = tight
    for t in an.net.transitions:
        if not t.multi:
            c = discrete_control(an.net, t.source, t)
            assert c.n_enabling == 1 and c.rows[0].pair == t.pair
            assert sum(r.kind == ENABLING for r in c.rows) == 1


def test_multi_pair_command_batch_equals_scalar_and_clarabel(tight):
    """The same multi-pair command three ways: the tables' vectorised exact path, the online
    scalar exact path, and cvxpy + Clarabel (the independent one), at realizable samples."""
    an, plan = tight
    src = frozenset({"a-7", "b-9", "c-7", "c-9"})
    chosen = next(t for t in an.net.transitions
                  if t.source == src and t.target == frozenset({"b-9", "c-9"}))
    control = discrete_control(an.net, src, chosen)
    Q = an.space.samples[src][:6]
    lever = an.task.lever
    batch = synthesize_batch(an.model, control, Q, lever)
    assert batch.feasible.all(), "the flush loss is feasible on its own manifold"
    for n, q in enumerate(Q):
        one = synthesize(an.model, control, q, lever, solver="exact")
        assert one.feasible
        np.testing.assert_allclose(one.u, batch.u[n], atol=1e-9)
        ref = synthesize(an.model, control, q, lever, solver="clarabel")
        assert ref.feasible
        # both lost pairs separate along the command (a W^-1 . u < 0 is separating for h)
        cos = float(np.dot(ref.u, batch.u[n]))
        assert cos > np.cos(np.radians(2.0)), f"clarabel and exact differ by > 2 deg at {q}"
    rates = np.einsum("nki,ni->nk", batch_rows(an, control, Q), batch.qdot)
    assert (rates > 0).all(), "every lost pair opens (h grows) under the command"


def batch_rows(an, control, Q):
    idx = [an.model.index[p] for p in sorted(control.chosen.pairs)]
    return an.model.evaluate(Q, which=idx)["a"]


def test_table_file_keeps_the_pairs(tmp_path, tight):
    from compiler.compile import compile_task, write_result
    from compiler.tables.tablefile import read_table_file

    an, _ = tight
    result = compile_task(an.task, grid=(6, 6, 6), workers=1)
    path = tmp_path / "tight.h5"
    write_result(path, result)
    tf = read_table_file(path)
    net: PetriNet = tf.net.petri()
    by_name = {t.name: t for t in an.net.transitions}
    assert any(t.multi for t in net.transitions)
    for t in net.transitions:
        assert t.pairs == by_name[t.name].pairs


def test_executor_carries_a_multi_pair_event_through_its_intermediate_state(compiled_table):
    """The block flush on the floor lands flush on the wall with one corner first:
    {a-12, a-13, b-12} is not a state of the net but the planned two-pair gain {a-12, b-12}
    -> {a-12, a-13, b-12, d-13} under way; the executor goes on with that gain's command
    (event in_progress) instead of treating the marking as unknown."""
    from runtime.executor import Observation, table_controller
    from runtime.tableset import TableSet

    ts = TableSet.load(compiled_table("corner_block", 8))
    src = frozenset({"a-12", "b-12"})
    mid = frozenset({"a-12", "a-13", "b-12"})
    assert ts.targets[ts.policy[src]] == frozenset({"a-12", "a-13", "b-12", "d-13"})
    assert mid not in ts.policy
    an = analyse(load_task(TASKS / "corner_block.yaml"))
    q = tuple(float(v) for v in an.space.samples[src][0])
    c = table_controller(ts, speed=100.0)
    first = c.decide(Observation(src, q, 0.0))
    during = c.decide(Observation(mid, q, 0.001))
    assert during.mode == "in_progress" and c.events.get("in_progress") == 1
    assert during.transition == first.transition == ts.policy[src]
    np.testing.assert_allclose(during.qdot, first.qdot, atol=1e-12)
    # without the event under way the same marking is not in progress
    fresh = table_controller(ts, speed=100.0)
    assert fresh.decide(Observation(mid, q, 0.0)).mode != "in_progress"
