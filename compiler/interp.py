"""Interpolating a velocity table at a configuration: the executor's per-tick lookup.

Shared by the runtime executor and the compiler's accuracy report; numpy only, so the
executor can run it without cvxpy.

numpy only. Trilinear interpolation of the unit command inside cells flagged smooth at
compile time, renormalised; elsewhere (infeasible or relaxed corners, a jump of the
optimal direction) the nearest feasible node. Queries outside the grid are clamped to its
edge and flagged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INTERP, NEAREST, NONE = "interp", "nearest", "none"


@dataclass(frozen=True)
class Lookup:
    u: np.ndarray        # (3,) unit command in u-space (zeros when mode is NONE)
    t: float             # margin at the node(s) used
    mode: str            # INTERP, NEAREST or NONE (no feasible node nearby)
    clamped: bool        # q was outside the grid and was clamped to its edge
    dropped: int         # bitmask of disabling rows dropped at the node(s) used


class Table:
    """One (marking, transition) velocity field, prepared for fast single lookups."""

    def __init__(self, lo, hi, u, t, feasible, dropped, smooth):
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.shape = np.array(u.shape[:3])
        self.step = (self.hi - self.lo) / (self.shape - 1)
        self.u = np.ascontiguousarray(u, dtype=np.float64).reshape(-1, 3)
        self.t = np.asarray(t, float).ravel()
        self.feasible = np.asarray(feasible, bool).ravel()
        self.dropped = np.asarray(dropped).ravel()
        self.smooth = np.asarray(smooth, bool)
        ny, na = int(self.shape[1]), int(self.shape[2])
        # flat offsets of a cell's 8 corners, in the order of the weights below
        self._offsets = np.array([i * ny * na + j * na + k
                                  for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        self._strides = np.array([ny * na, na, 1])

    def lookup(self, q) -> Lookup:
        f = (np.asarray(q, float) - self.lo) / self.step
        top = self.shape - 1
        clamped = bool((f < -1e-9).any() or (f > top + 1e-9).any())  # nodes on the edge are in
        f = np.clip(f, 0, top)
        i0 = np.minimum(f.astype(np.int64), top - 1)
        w = f - i0
        base = int(i0 @ self._strides)
        idx = base + self._offsets
        wx, wy, wa = w
        weights = np.array([(1 - wx) * (1 - wy) * (1 - wa), (1 - wx) * (1 - wy) * wa,
                            (1 - wx) * wy * (1 - wa), (1 - wx) * wy * wa,
                            wx * (1 - wy) * (1 - wa), wx * (1 - wy) * wa,
                            wx * wy * (1 - wa), wx * wy * wa])
        if self.smooth[i0[0], i0[1], i0[2]]:
            u = weights @ self.u[idx]
            n = np.sqrt(u @ u)
            return Lookup(u / n, float(weights @ self.t[idx]), INTERP, clamped,
                          int(self.dropped[idx[0]]))
        ok = self.feasible[idx]
        if not ok.any():
            return Lookup(np.zeros(3), 0.0, NONE, clamped, 0)
        best = idx[np.argmax(np.where(ok, weights, -1.0))]
        return Lookup(self.u[best].copy(), float(self.t[best]), NEAREST, clamped,
                      int(self.dropped[best]))
