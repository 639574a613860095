"""A cell of two regimes answers with its nearest corner solved with every row
(compiler/tables/interp.py): a relaxed corner only where the cell has no full one.

- the law, for every flag pattern and weight of one cell (hypothesis): lookup() and the
  scalar command_at / cap_at choose the heaviest full corner above FULL_WEIGHT, else the
  heaviest feasible (on a relaxed node itself: that node), else none, and agree;
- the exported C chooses the same corner, to the bit, in every such cell of the dual peg's
  {2-e} table where the rule changes the answer (the retreat that wound the wrist up to
  1,660 N mm on the way into the hole, docs/results.md).
"""
from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from compiler.tables.interp import FULL_WEIGHT, NEAREST, NONE, Table
from export.ffi import CController, compiler, load_rule
from export.write import build_export
from runtime.executor import Observation, Plan
from runtime.run import LatencyConfig, RunConfig, build_controller, setup_of
from runtime.tableset import TableSet

CORNERS = [(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)]   # lookup()'s order


def _one_cell(feasible, dropped) -> Table:
    """A 2 x 2 x 2 grid (one cell, not smooth): corner c commands unit axis c % 3, signed by
    c, at a cap of 100 + c mm/s."""
    u = np.zeros((2, 2, 2, 3))
    t = np.ones((2, 2, 2))
    for c, (i, j, k) in enumerate(CORNERS):
        u[i, j, k, c % 3] = 1.0 if c < 4 else -1.0
    vmax = 100.0 + np.arange(8, dtype=float).reshape(2, 2, 2)
    return Table((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), u, t, np.reshape(feasible, (2, 2, 2)),
                 np.reshape(dropped, (2, 2, 2)).astype(np.uint32),
                 np.zeros((1, 1, 1), bool), vmax)


def _expected(feasible, dropped, q):
    w = [(q[0] if i else 1 - q[0]) * (q[1] if j else 1 - q[1]) * (q[2] if k else 1 - q[2])
         for i, j, k in CORNERS]
    full = [c for c in range(8) if feasible[c] and not dropped[c] and w[c] > FULL_WEIGHT]
    pool = full or [c for c in range(8) if feasible[c]]
    if not pool:
        return None
    top = max(w[c] for c in pool)
    return next(c for c in pool if w[c] == top)        # the first of equal weights


@settings(max_examples=300, deadline=None)
@given(st.lists(st.booleans(), min_size=8, max_size=8),
       st.lists(st.sampled_from([0, 0, 1, 8]), min_size=8, max_size=8),
       st.tuples(*[st.sampled_from([0.0, 1.0]) | st.floats(0.0, 1.0) for _ in range(3)]))
def test_the_nearest_corner_is_the_heaviest_full_one(feasible, dropped, q):
    table = _one_cell(feasible, dropped)
    want = _expected(feasible, dropped, q)
    look = table.lookup(q)
    fast = table.command_at(*q)
    if want is None:
        assert look.mode == NONE and fast is None
        assert table.cap_at(*q) == float("inf")
        return
    node = int(np.ravel_multi_index(CORNERS[want], (2, 2, 2)))
    assert look.mode == NEAREST
    assert np.array_equal(look.u, table.u[node])
    assert look.vmax == table.vmax[node] == fast[3] == table.cap_at(*q)
    assert fast[:3] == tuple(table.u[node]) and fast[4] == NEAREST


def _changed_cells(table, limit: int) -> list:
    """Queries (x, y, a) near a relaxed feasible corner of a non-smooth cell that has a full
    one, where that relaxed corner is the heaviest feasible: the rule changes the answer."""
    nx, ny, na = (int(n) for n in table.shape)
    feas = table.feasible.reshape(nx, ny, na)
    full = table.full.reshape(nx, ny, na)
    out = []
    for i, j, k in zip(*np.nonzero(~table.smooth)):
        f = feas[i:i + 2, j:j + 2, k:k + 2].reshape(-1)
        g = full[i:i + 2, j:j + 2, k:k + 2].reshape(-1)
        relaxed = [c for c in range(8) if f[c] and not g[c]]
        if not g.any() or not relaxed:
            continue
        ci, cj, ck = CORNERS[relaxed[0]]
        frac = (0.1 + 0.8 * ci, 0.1 + 0.8 * cj, 0.1 + 0.8 * ck)   # that corner is heaviest
        q = tuple(float(table.lo[d] + ([i, j, k][d] + frac[d]) * table.step[d])
                  for d in range(3))
        out.append(q)
        if len(out) == limit:
            break
    return out


@pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
def test_the_c_takes_the_same_full_corner_to_the_bit(dual_table_8):
    tables = TableSet.load(dual_table_8)
    setup = setup_of(tables)
    cfg = RunConfig(speed=1500.0, latency=LatencyConfig(fixed=3e-6),
                    calibration_box=(0.0, 0.0, 0.0))          # the rule at q itself
    rule = load_rule(build_export(tables, setup, "float64", "dense").files)
    marking = frozenset({"2-e"})
    table = tables.entries[marking].table
    queries = _changed_cells(table, 12)
    assert len(queries) >= 5
    for q in queries:
        assert table.lookup(q).dropped == 0                # the full corner answers
        py = build_controller("table", setup, cfg, 0.0)
        c = CController(rule, Plan.of(tables), cfg.speed, lead=0.0, box=(0.0, 0.0, 0.0))
        py.reset()
        c.reset()
        obs = [Observation(marking, q, 0.0)]
        want = [py.decide(o) for o in obs]
        got, _ = c.replay(obs)
        for a, b in zip(want, got):
            assert struct.pack("<3d", *a.qdot) == struct.pack("<3d", *b.qdot)
            assert a.mode == b.mode == NEAREST
