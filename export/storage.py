"""How a state's table is stored in the export: its precision, and which nodes are kept.

Precision (the C's DECA_U / DECA_V decode each stored value to a double):
  float64, float32  exact: the compiler stores commands and caps as float32, so both hold
                    the Python executor's values bit for bit;
  int16             a command component as round(u * 32767) (error <= 0.5 / 32767 =
                    1.5e-5 per component), a cap as floor(v / 0.1 mm/s) in 16 bits
                    (0.1 mm/s below the true cap, never above it; caps beyond 6553.5 mm/s
                    -- the tables' 'no cap' is 1e5 mm/s -- are stored as 6553.5).

Storage:
  dense   every node, in the Python executor's order;
  sparse  the table near the state's contact manifold: the nodes where the state can be
          recognised -- every pair of its marking within `band` mm of its surface segment
          (the null state: no pair deeper than `band` inside a body), kept as one interval
          per line of nodes along the axis that crosses the manifold (the axis giving the
          fewest nodes; the band grown by a node across it, and each column's interval to
          its neighbours' hull, so that a cell's four columns hold its two nodes along the
          axis): a column's first node and count, its nodes contiguous. A query whose cell lies beyond the stored interval along that axis is
          moved onto its edge, as a query beyond the grid is moved onto the grid's
          (deca_lookup.c, counted `outside_band`, status DECA_CLAMPED): the command of the
          nearest configuration on the band. Where the four columns of a cell share no
          interval (the manifold's own end), the cell is not stored: no command.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PRECISIONS = ("float64", "float32", "int16")
STORAGES = ("sparse", "dense")
U_SCALE = 32767.0
V_STEP = 0.1                 # mm/s per count of an int16 export's caps
V_MAX = 65535 * V_STEP


@dataclass(frozen=True)
class Stored:
    """A grid's arrays as the C reads them."""

    u: np.ndarray            # (M, 3) in the precision's type
    v: np.ndarray            # (M,)
    rv: np.ndarray           # (M,)
    flags: np.ndarray        # (M,) uint8
    axis: int                # sparse: the column axis (0 x, 1 y, 2 alpha); -1: dense
    col_lo: np.ndarray | None    # (columns,) uint8: first stored node along the axis
    col_n: np.ndarray | None     # (columns,) uint8: stored nodes (0: none)
    col_start: np.ndarray | None  # (columns,) uint16 | uint32: index of the first one
    kept_cells: float        # share of the grid's cells stored whole

    @property
    def nbytes(self) -> int:
        extra = 0 if self.axis < 0 else (self.col_lo.nbytes + self.col_n.nbytes
                                         + self.col_start.nbytes)
        return self.u.nbytes + self.v.nbytes + self.rv.nbytes + self.flags.nbytes + extra


def encode(precision: str, u, v, rv):
    """(u, v, rv) in the stored types."""
    if precision == "float64":
        return (np.asarray(u, np.float64), np.asarray(v, np.float64),
                np.asarray(rv, np.float64))
    if precision == "float32":
        return (np.asarray(u, np.float32), np.asarray(v, np.float32),
                np.asarray(rv, np.float32))
    if precision == "int16":
        qu = np.clip(np.rint(np.asarray(u, float) * U_SCALE), -32767, 32767).astype(np.int16)

        def cap(x):
            return np.floor(np.clip(np.asarray(x, float), 0.0, V_MAX) / V_STEP).astype(np.uint16)
        return qu, cap(v), cap(rv)
    raise ValueError(f"unknown precision '{precision}' ({', '.join(PRECISIONS)})")


def _grow(keep: np.ndarray, axes=(0, 1, 2)) -> np.ndarray:
    """keep and its neighbours (one node along each of `axes`)."""
    need = keep.copy()
    for axis in axes:
        grown = need.copy()
        lo, hi = [slice(None)] * 3, [slice(None)] * 3
        lo[axis], hi[axis] = slice(1, None), slice(None, -1)
        grown[tuple(lo)] |= need[tuple(hi)]
        grown[tuple(hi)] |= need[tuple(lo)]
        need = grown
    return need


def _intervals(need: np.ndarray, axis: int):
    """(lo, n) per column along `axis` (the other two axes in order, C order): each
    column's kept nodes' hull."""
    moved = np.moveaxis(need, axis, -1)
    cols = moved.reshape(-1, moved.shape[-1])
    any_ = cols.any(axis=1)
    first = np.where(any_, cols.argmax(axis=1), 0)
    last = np.where(any_, cols.shape[1] - 1 - cols[:, ::-1].argmax(axis=1), -1)
    return first, np.where(any_, last - first + 1, 0)


def _cover(lo, n, shape, axis):
    """The intervals grown so that every cell has its two nodes along the axis in all four
    of its columns: each column takes the hull of its 3 x 3 neighbours' (a manifold that
    slopes across the axis shifts the interval from one column to the next; without this a
    thin band left cells whose columns shared no node -- the dual peg at 0.5 mm: 1,800 of
    11,000 decisions without a command), and at least two nodes."""
    others = [shape[b] for b in range(3) if b != axis]
    top = shape[axis] - 1
    first = np.where(n > 0, lo, top + 1).reshape(others).astype(np.int64)
    last = np.where(n > 0, lo + n - 1, -1).reshape(others).astype(np.int64)
    pad_f = np.pad(first, 1, constant_values=top + 1)
    pad_l = np.pad(last, 1, constant_values=-1)
    P, R = others
    f = np.min([pad_f[i:i + P, j:j + R] for i in range(3) for j in range(3)], axis=0)
    l_ = np.max([pad_l[i:i + P, j:j + R] for i in range(3) for j in range(3)], axis=0)
    some = l_ >= f
    l_ = np.where(some & (l_ == f), np.minimum(l_ + 1, top), l_)
    f = np.where(some & (l_ == f), f - 1, f)            # a one-node column at the top
    return (np.where(some, f, 0).reshape(-1), np.where(some, l_ - f + 1, 0).reshape(-1))


def store(grid, precision: str, keep: np.ndarray | None) -> Stored:
    """The grid (export/data.py Grid) in `precision`; keep: (nx, ny, na) bool nodes the
    state can occur at (sparse), None for dense."""
    u, v, rv = encode(precision, grid.u, grid.v, grid.rv)
    nx, ny, na = shape = grid.shape
    if keep is None:
        return Stored(u, v, rv, grid.flags, -1, None, None, None, 1.0)
    if max(shape) > 255:
        raise ValueError(f"sparse storage takes grids of at most 255 nodes per axis "
                         f"(got {shape}); export this one dense")
    # along the column axis the lookup moves a query onto the band; across it the four
    # columns of a cell must overlap, so the band grows by a node across the axis only
    axis = min(range(3), key=lambda a: int(_intervals(
        _grow(keep, [b for b in range(3) if b != a]), a)[1].sum()))
    need = _grow(keep, [b for b in range(3) if b != axis])
    lo, n = _cover(*_intervals(need, axis), shape, axis)
    start = np.concatenate([[0], np.cumsum(n)[:-1]]).astype(np.int64)
    total = int(n.sum())
    # the stored nodes: column by column (the other axes in C order), along the axis
    moved_index = np.moveaxis(np.arange(nx * ny * na).reshape(shape), axis, -1)
    moved_index = moved_index.reshape(-1, shape[axis])
    order = np.concatenate([moved_index[c, lo[c]:lo[c] + n[c]] for c in range(len(n))]
                           ) if total else np.zeros(0, np.int64)
    stored = np.zeros(nx * ny * na, bool)
    stored[order] = True
    stored = stored.reshape(shape)
    cells = stored[:-1, :-1, :-1].copy()
    for di in (0, 1):
        for dj in (0, 1):
            for dk in (0, 1):
                cells &= stored[di:nx - 1 + di, dj:ny - 1 + dj, dk:na - 1 + dk]
    sparse = Stored(u[order], v[order], rv[order], grid.flags[order], axis,
                    lo.astype(np.uint8), n.astype(np.uint8),
                    start.astype(np.uint16 if total < 2 ** 16 else np.uint32),
                    float(cells.mean()) if cells.size else 1.0)
    dense = Stored(u, v, rv, grid.flags, -1, None, None, None, 1.0)
    return sparse if sparse.nbytes < dense.nbytes else dense   # the columns cost 4 B each


def occurs(model, marking_pairs, labels, grid, band: float) -> np.ndarray:
    """(nx, ny, na) bool: the nodes where a state can be recognised (the module's
    docstring): every pair of the marking within `band` mm of its segment, or for no
    contact no pair deeper than `band`."""
    nx, ny, na = grid.shape
    axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(grid.lo, grid.hi, grid.shape)]
    Q = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    if marking_pairs:
        idx = [model.index[labels[i]] for i in marking_pairs]
        dist, _ = model.segment_gradients(Q, idx)            # (N, P)
        ok = np.all(np.abs(dist) <= band, axis=1)
    else:
        ok = np.asarray(model.separation(Q)) >= -band
    return ok.reshape(nx, ny, na)
