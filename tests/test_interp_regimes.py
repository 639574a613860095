"""Where a table's nodes are solved (grid.Manifold) and where it interpolates (smooth cells
of one regime): issue 13 item 4.

A flush state occurs at one angle only, on a line in (x, y); a three-pair state at one
configuration; a single contact on its surface segment. Nodes solved anywhere else gave
the single peg's flush and three-pair tables a command that is not the state's (p95 90 deg).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compiler.compile import compile_task
from compiler.model.analysis import analyse
from compiler.plan.planner import plan as make_plan
from compiler.tables.grid import (CONTACT, JUMP_DEG, LINE, POINT, Manifold,
                                  manifold_of, smooth_cells)
from compiler.task.load import load_task

ROOT = Path(__file__).resolve().parents[1]
SINGLE = ROOT / "tasks" / "single_peg.yaml"


@pytest.fixture(scope="module")
def single():
    task = load_task(SINGLE)
    an = analyse(task)
    return task, an, make_plan(an)


def _where(single, *pairs):
    task, an, plan = single
    m = frozenset(pairs)
    return m, manifold_of(an.model, m, plan.support[m], task.lever)


@pytest.mark.parametrize("pairs,kind", [
    (("b-5",), CONTACT), (("c-7",), CONTACT),
    (("b-5", "1-e"), CONTACT), (("c-7", "1-e"), CONTACT),          # alpha parametrises them
    (("b-5", "1-f"), LINE), (("c-8", "2-f"), LINE), (("c-7", "2-h"), LINE),   # flush
    (("b-6", "d-6"), LINE),
    (("b-6", "d-6", "1-e"), POINT),       # rank 2, but 1-e holds only at the segments' ends
    (("c-7", "1-e", "2-f"), POINT),       # rank 3
])
def test_each_state_gets_its_manifold(single, pairs, kind):
    _, where = _where(single, *pairs)
    assert where.kind == kind
    assert Manifold.of_plain(where.plain()) == where


def _grid_around(samples, alpha_pad=np.radians(2.0), n=5):
    lo, hi = samples.min(0) - [1.0, 1.0, alpha_pad], samples.max(0) + [1.0, 1.0, alpha_pad]
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi)]
    X, Y, A = np.meshgrid(*axes, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), A.ravel()], 1)


@pytest.mark.parametrize("pairs", [("b-5", "1-f"), ("c-7", "2-h"), ("b-6", "d-6")])
def test_a_flush_state_is_tabulated_at_its_angle_on_its_segments(single, pairs):
    """Every node, at any alpha of the grid, is solved at the flush angle with every pair in
    contact on its segment (ContactModel.project, keeping alpha, took nodes off the flush
    angle to the corner-on-corner solution of the same two line equations)."""
    task, an, plan = single
    m, where = _where(single, *pairs)
    S = plan.support[m]
    Q = where.project(an.model, m, _grid_around(S))
    idx = [an.model.index[p] for p in sorted(m)]
    ev = an.model.evaluate(Q, idx)
    assert np.abs(ev.h).max() < 1e-9
    assert np.all((ev.t >= 0.0) & (ev.t <= 1.0))
    np.testing.assert_allclose(Q[:, 2], S[0, 2], atol=1e-12)
    # the realizable line is covered: the samples' own positions are reproduced
    np.testing.assert_allclose(where.project(an.model, m, S), S, atol=1e-9)


def test_a_point_state_is_one_configuration(single):
    task, an, plan = single
    m, where = _where(single, "b-6", "d-6", "1-e")
    Q = where.project(an.model, m, _grid_around(plan.support[m]))
    assert len(np.unique(Q, axis=0)) == 1
    np.testing.assert_array_equal(Q[0], plan.support[m][0])


# --- smooth cells: one regime --------------------------------------------------------------

def _field(n=3, spread_deg=0.0):
    """A 3x3x3 table turning by spread_deg across each cell along x."""
    ang = np.radians(spread_deg) * np.arange(n)
    u = np.zeros((n, n, n, 3))
    u[..., 0] = np.cos(ang)[:, None, None]
    u[..., 1] = np.sin(ang)[:, None, None]
    ok = np.ones((n, n, n), bool)
    zero = np.zeros((n, n, n), np.uint32)
    return u, ok, zero


def test_a_cell_mixing_guard_regimes_is_not_smooth():
    u, ok, dropped = _field()
    aside = dropped.copy()
    aside[2, 2, 2] = 0b10                  # one node: a disabling row set aside by the guard
    s = smooth_cells(u, ok, dropped, aside=aside)
    assert not s[1, 1, 1] and s[0, 0, 0]
    assert smooth_cells(u, ok, dropped).all()       # without the labels it would interpolate
    d = dropped.copy()
    d[0, 0, 0] = 1
    assert not smooth_cells(u, ok, d, aside=aside)[0, 0, 0]


def test_within_one_regime_a_steep_field_interpolates_and_a_jump_does_not():
    assert smooth_cells(*_field(spread_deg=0.8 * JUMP_DEG)).all()
    assert not smooth_cells(*_field(spread_deg=1.2 * JUMP_DEG)).any()


# --- the compiled single peg ---------------------------------------------------------------

@pytest.fixture(scope="module")
def compiled():
    return compile_task(load_task(SINGLE), workers=2)      # the task's grid, 24^3 (~8 s)


def test_flush_and_three_pair_tables_command_what_the_state_needs(compiled):
    """Issue 13 item 4 (a), (b): no table where the exact command is feasible at the
    state's configurations but no node is, and the flush tables agree with the exact
    command at their samples."""
    an, plan = compiled.analysis, compiled.plan
    acc = {(tuple(t["from"]), t["transition"]): t for t in compiled.accuracy["tables"]}
    kinds = set()
    for rec in compiled.tables:
        kind = manifold_of(an.model, rec.marking, plan.support[rec.marking],
                           compiled.task.lever).kind
        if kind == CONTACT:
            continue
        kinds.add(kind)
        row = next(v for (m, tr), v in acc.items() if set(m) == set(rec.marking)
                   and tr == rec.transition)
        if row["n"]:                        # well-conditioned samples: a feasible exact command
            assert rec.arrays["feasible"].any(), sorted(rec.marking)
            assert row["p95"] < 1.0, (sorted(rec.marking), row)
    assert kinds == {LINE, POINT}


def test_single_peg_accuracy_at_its_grid(compiled):
    """Issue 13 item 4: p95 <= 5 deg on every task at its grid (0.6 deg when written; it
    was 90 deg, the flush and three-pair tables')."""
    acc = compiled.accuracy["overall"]
    assert acc["n"] > 1000 and acc["p95"] < 5.0
