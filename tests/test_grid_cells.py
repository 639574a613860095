"""A state's grid gets more nodes where its cells would be longer than half the touch
speed's travel over the brake time (compiler/tables/grid.py grid_for, cell_length).

- the law (hypothesis): never fewer nodes than the task's grid nor more than REFINE_MAX x
  it per axis, and on every axis either the cell is within the bound (u-space: angles x
  the lever) or the axis has its most nodes; without a bound the grid is the task's;
- the dual peg: touch 100 mm/s x 21.65 ms / 2 = 1.08 mm, its {2-e} table (the whole
  region) refined on every axis, and a task whose cells are short already unchanged.
"""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from compiler.tables.grid import REFINE_MAX, cell_length, grid_for
from runtime.tableset import TableSet

REGION = ((-80.0, 20.0), (-60.0, 40.0), (-1.0, 1.0))


def _cells(g, lever):
    return (np.array(g.hi) - np.array(g.lo)) / (np.array(g.shape) - 1) * [1.0, 1.0, lever]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-70, 10), st.floats(-50, 30), st.floats(-0.9, 0.9)),
                min_size=2, max_size=20),
       st.tuples(*[st.integers(2, 24)] * 3), st.floats(0.05, 20.0), st.floats(5.0, 120.0))
def test_cells_are_within_the_bound_or_at_the_most_nodes(samples, base, cell, lever):
    pts = np.array(samples)
    plain = grid_for(pts, REGION, base, (0.5, 0.5, 0.01))
    g = grid_for(pts, REGION, base, (0.5, 0.5, 0.01), lever, cell)
    assert plain.shape == tuple(base)
    assert (g.lo, g.hi) == (plain.lo, plain.hi)              # the box is the same
    shape, most = np.array(g.shape), REFINE_MAX * np.array(base)
    assert (shape >= base).all() and (shape <= most).all()
    lengths = _cells(g, lever)
    assert all(lengths[k] <= cell * (1 + 1e-9) or shape[k] == most[k] for k in range(3))
    # and no more nodes than the bound needs
    assert all(shape[k] == base[k] or _cells(g, lever)[k] * (shape[k] - 1) / (shape[k] - 2)
               > cell for k in range(3))


def test_the_dual_peg_wide_state_is_refined_and_its_bound_is_the_task_s(dual_table_8):
    tables = TableSet.load(dual_table_8)
    task = tables.task
    assert abs(cell_length(task) - 0.5 * 100.0 * task.brake_time) < 1e-12
    assert abs(cell_length(task) - 1.0825) < 1e-3           # mm: 21.65 ms at 100 mm/s
    t = tables.entries[frozenset({"2-e"})].table
    assert all(int(n) > 8 for n in t.shape)                  # the task file's grid is 8
    lengths = _cells(t, tables.lever)
    assert all(lengths[k] <= cell_length(task) * (1 + 1e-9) or int(t.shape[k]) == 16
               for k in range(3))


def test_a_task_with_short_cells_keeps_its_grid(compiled_table):
    # the corner block at its own 16^3: cells of 5 mm are allowed (touch 500 mm/s, 20 ms),
    # and none is longer
    tables = TableSet.load(compiled_table("corner_block", 16))
    assert tables.task.grid == (16, 16, 16)
    assert all(tuple(int(n) for n in e.table.shape) == (16, 16, 16)
               for e in tables.entries.values())
