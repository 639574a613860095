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
  sparse  blocks of 4 x 4 x 4 nodes, kept where the state can occur: within `band` mm of
          its contact manifold (every pair of the marking within `band` of its surface
          segment), for the null state where no pair is deeper than `band` inside; a cell
          whose corners are not all kept answers 'not stored' (deca_lookup.c). The band
          covers what moves a query off the manifold: the estimate's error (the
          calibration box's reach at the part), the lost contact's travel before the
          regain move (2 mm), and a cell.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PRECISIONS = ("float64", "float32", "int16")
STORAGES = ("sparse", "dense")
BLOCK = 4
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
    blocks: np.ndarray | None   # (bx, by, ba) int32 block numbers, -1 not stored; None dense
    kept_cells: float        # share of the grid's cells whose corners are all stored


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


def decode(precision: str, u, v):
    """The doubles the C computes from stored (u, v) (for the bound's measurement)."""
    if precision == "int16":
        return np.asarray(u, float) * (1.0 / U_SCALE), np.asarray(v, float) * V_STEP
    return np.asarray(u, float), np.asarray(v, float)


def store(grid, precision: str, keep: np.ndarray | None) -> Stored:
    """The grid (export/data.py Grid) in `precision`; keep: (nx, ny, na) bool nodes the
    state can occur at (sparse), None for dense."""
    u, v, rv = encode(precision, grid.u, grid.v, grid.rv)
    nx, ny, na = grid.shape
    if keep is None:
        return Stored(u, v, rv, grid.flags, None, 1.0)
    # every corner of a cell that touches a kept node is needed: dilate by one node
    need = keep.copy()
    for axis in range(3):
        grown = need.copy()
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(1, None), slice(None, -1)
        grown[tuple(lo)] |= need[tuple(hi)]
        grown[tuple(hi)] |= need[tuple(lo)]
        need = grown
    nb = tuple(-(-n // BLOCK) for n in (nx, ny, na))
    padded = np.zeros(tuple(b * BLOCK for b in nb), bool)
    padded[:nx, :ny, :na] = need
    by_block = padded.reshape(nb[0], BLOCK, nb[1], BLOCK, nb[2], BLOCK).any(axis=(1, 3, 5))
    blocks = np.full(nb, -1, np.int32)
    blocks[by_block] = np.arange(int(by_block.sum()), dtype=np.int32)
    # node (i, j, k) of block b is stored at b * 64 + (i % 4) * 16 + (j % 4) * 4 + k % 4
    order = np.full((int(by_block.sum()), BLOCK ** 3), -1, np.int64)
    ii, jj, kk = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(na), indexing="ij")
    b = blocks[ii // BLOCK, jj // BLOCK, kk // BLOCK]
    slot = (ii % BLOCK) * 16 + (jj % BLOCK) * 4 + kk % BLOCK
    flat = (ii * ny + jj) * na + kk
    sel = b >= 0
    order[b[sel], slot[sel]] = flat[sel]
    order = order.reshape(-1)
    src = np.where(order >= 0, order, 0)
    pad = order < 0

    def pick(a, fill):
        out = a[src].copy()
        out[pad] = fill
        return out
    stored = np.zeros((nx, ny, na), bool)
    stored[sel] = True
    cells = stored[:-1, :-1, :-1].copy()
    for di in (0, 1):
        for dj in (0, 1):
            for dk in (0, 1):
                cells &= stored[di:nx - 1 + di, dj:ny - 1 + dj, dk:na - 1 + dk]
    return Stored(pick(u, 0), pick(v, 0), pick(rv, 0), pick(grid.flags, 0), blocks,
                  float(cells.mean()) if cells.size else 1.0)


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
