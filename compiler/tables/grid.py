"""Velocity tables: the optimal command over a grid of q for each (marking, next transition).

For each pair the grid covers the configurations where the marking occurs (the state
search's samples), padded, inside the compile region. At every node the max-min problem is
solved exactly (synthesis.synthesize_batch, relaxing when infeasible); the node stores the
unit command u = W qdot, the margin t, feasibility and which disabling rows were dropped.
Each grid cell also gets a `smooth` flag: its eight corners are feasible, were relaxed the
same way, and point within JUMP_DEG of each other. The runtime interpolates only inside
smooth cells and takes the nearest valid node elsewhere (near t = 0 the optimal direction
is ill-conditioned and can jump).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compiler.synthesis.approach import STORED_CAP, speed_cap
from compiler.synthesis.controls import DiscreteControl
from compiler.synthesis.pipeline import synthesize_batch

JUMP_DEG = 20.0


@dataclass(frozen=True)
class GridSpec:
    lo: tuple        # (x mm, y mm, alpha rad) of the first node
    hi: tuple        # of the last node
    shape: tuple     # (nx, ny, nalpha)

    def axes(self):
        return [np.linspace(lo, hi, n) for lo, hi, n in zip(self.lo, self.hi, self.shape)]

    def nodes(self) -> np.ndarray:
        X, Y, A = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([X.ravel(), Y.ravel(), A.ravel()], 1)


def grid_for(samples: np.ndarray, region, shape, uncertainty) -> GridSpec:
    """A box around a marking's sample configurations, padded, clipped to the region."""
    lo, hi = samples.min(0), samples.max(0)
    span = np.array([r[1] - r[0] for r in region])
    floor = np.maximum(np.asarray(uncertainty, float), 0.02 * span)  # never a flat box
    pad = np.maximum(0.1 * (hi - lo), floor)
    lo = np.maximum(lo - pad, [r[0] for r in region])
    hi = np.minimum(hi + pad, [r[1] for r in region])
    return GridSpec(tuple(lo.tolist()), tuple(hi.tolist()), tuple(int(n) for n in shape))


def compute_block(model, control: DiscreteControl, grid: GridSpec, lever: float,
                  recoverable=frozenset(), pairs=None, x_range=None, distinct=True) -> dict:
    """The nodes of grid x-slices x_range = (i0, i1) (default all): arrays u (n, ny, na, 3),
    t, feasible, dropped, vmax, and the rows used. A block is the compiler's work unit;
    blocks of one table are put together by `assemble`.

    pairs: the contact pairs the approach-speed cap checks (compiler/synthesis/approach.py).
    distinct: solve each distinct projected configuration once (False: every node; the
    same arrays, slower -- the reference for tests and benchmarks).
    """
    i0, i1 = x_range if x_range is not None else (0, grid.shape[0])
    ax, ay, aa = grid.axes()
    X, Y, A = np.meshgrid(ax[i0:i1], ay, aa, indexing="ij")
    nodes = np.stack([X.ravel(), Y.ravel(), A.ravel()], 1)
    # a state occurs only on its contact manifold: each node gets the command of its
    # projection onto it, so the field is smooth across the manifold (a node just inside
    # a surface and one just outside would otherwise see different guard decisions)
    Q = model.project(control.marking, nodes)
    # on a contact manifold of lower dimension many nodes project onto the same q (a
    # single contact's table: one axis collapses; dual peg 32^3: 950k nodes, 227k distinct
    # q): solve each distinct q once. Every step is row-wise, so the arrays are the same
    # bit for bit (tools/same_tables.py)
    Qu, back = _distinct_rows(Q) if distinct else (Q, np.arange(len(Q)))
    res = synthesize_batch(model, control, Qu, lever, recoverable=recoverable)
    task = model.task
    vmax = np.minimum(speed_cap(model, control.marking, Qu, res.qdot, task.touch_speed,
                                task.brake_time, pairs), STORED_CAP)
    shape = (i1 - i0,) + tuple(grid.shape[1:])
    bits = (res.dropped.astype(np.uint32) << np.arange(res.dropped.shape[1], dtype=np.uint32)).sum(1)
    return {"u": res.u.astype(np.float32)[back].reshape(shape + (3,)),
            "t": res.t.astype(np.float32)[back].reshape(shape),
            "feasible": res.feasible[back].reshape(shape),
            "dropped": bits.astype(np.uint32)[back].reshape(shape),
            "vmax": vmax.astype(np.float32)[back].reshape(shape),
            "rows": res.rows}


def _distinct_rows(Q: np.ndarray):
    """(distinct rows of Q, in first-occurrence order; for every row of Q, its index among
    them). Rows are equal when their bytes are (so -0.0 and 0.0 stay apart)."""
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    keys = Q.view(np.dtype((np.void, Q.dtype.itemsize * Q.shape[1]))).ravel()
    _, first, back = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")          # first-occurrence order
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return Q[first[order]], rank[back.ravel()]


def assemble(blocks) -> dict:
    """Blocks of one table, in x order -> its arrays, with the smooth flags."""
    arrays = {k: np.concatenate([b[k] for b in blocks], 0)
              for k in ("u", "t", "feasible", "dropped", "vmax")}
    arrays["smooth"] = smooth_cells(arrays["u"], arrays["feasible"], arrays["dropped"])
    return arrays


def smooth_cells(u, feasible, dropped, jump_deg: float = JUMP_DEG) -> np.ndarray:
    """Cells whose 8 corners are feasible, equally relaxed and within jump_deg of each other."""
    corners = [(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)]

    def sl(a, c):
        nx, ny, na = a.shape[:3]
        return a[c[0]:nx - 1 + c[0], c[1]:ny - 1 + c[1], c[2]:na - 1 + c[2]]

    ok = np.ones(tuple(n - 1 for n in feasible.shape), bool)
    d0 = sl(dropped, corners[0])
    mean = np.zeros(ok.shape + (3,))
    for c in corners:
        ok &= sl(feasible, c) & (sl(dropped, c) == d0)
        mean += sl(u, c)
    norm = np.linalg.norm(mean, axis=-1, keepdims=True)
    mean = mean / np.maximum(norm, 1e-12)
    cos_half = np.cos(np.radians(jump_deg) / 2)
    for c in corners:
        ok &= np.einsum("...i,...i->...", sl(u, c), mean) >= cos_half
    return ok
