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
    vmax: float = float("inf")  # mm/s, approach-speed cap (compiler/synthesis/approach.py): the
    #                              smallest of the cell's corners, or the node used


class Table:
    """One (marking, transition) velocity field, prepared for fast single lookups."""

    def __init__(self, lo, hi, u, t, feasible, dropped, smooth, vmax=None):
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.shape = np.array(u.shape[:3])
        self.step = (self.hi - self.lo) / (self.shape - 1)
        self.u = np.ascontiguousarray(u, dtype=np.float64).reshape(-1, 3)
        self.t = np.asarray(t, float).ravel()
        self.feasible = np.asarray(feasible, bool).ravel()
        self.dropped = np.asarray(dropped).ravel()
        self.smooth = np.asarray(smooth, bool)
        self.vmax = (np.full(self.t.shape, np.inf) if vmax is None
                     else np.asarray(vmax, float).ravel())
        ny, na = int(self.shape[1]), int(self.shape[2])
        # flat offsets of a cell's 8 corners, in the order of the weights below
        self._offsets = np.array([i * ny * na + j * na + k
                                  for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        self._strides = np.array([ny * na, na, 1])
        self._lo = [float(v) for v in self.lo]
        self._inv = [1.0 / float(v) for v in self.step]
        self._top = [int(n) - 1 for n in self.shape]
        self._sx, self._sy = ny * na, na

    @classmethod
    def from_arrays(cls, lo, hi, arrays) -> "Table":
        a = arrays
        return cls(lo, hi, a["u"], a["t"], a["feasible"], a["dropped"], a["smooth"],
                   a.get("vmax"))

    def lookup(self, q) -> Lookup:
        # scalar arithmetic in Python floats: for one query it beats numpy's per-call overhead
        clamped = False
        cell, frac = [], []
        for k in range(3):
            f = (float(q[k]) - self._lo[k]) * self._inv[k]
            top = self._top[k]
            if f < -1e-9 or f > top + 1e-9:     # nodes on the edge are inside
                clamped = True
            f = 0.0 if f < 0.0 else (top if f > top else f)
            i = int(f)
            if i > top - 1:
                i = top - 1
            cell.append(i)
            frac.append(f - i)
        i0 = cell
        wx, wy, wa = frac
        base = i0[0] * self._sx + i0[1] * self._sy + i0[2]
        idx = self._offsets + base
        ux, uy, ua = 1.0 - wx, 1.0 - wy, 1.0 - wa
        weights = np.array([ux * uy * ua, ux * uy * wa, ux * wy * ua, ux * wy * wa,
                            wx * uy * ua, wx * uy * wa, wx * wy * ua, wx * wy * wa])
        if self.smooth[i0[0], i0[1], i0[2]]:
            u = weights @ self.u[idx]
            n = np.sqrt(u @ u)
            return Lookup(u / n, float(weights @ self.t[idx]), INTERP, clamped,
                          int(self.dropped[idx[0]]), float(self.vmax[idx].min()))
        ok = self.feasible[idx]
        if not ok.any():
            return Lookup(np.zeros(3), 0.0, NONE, clamped, 0)
        best = idx[np.argmax(np.where(ok, weights, -1.0))]
        return Lookup(self.u[best].copy(), float(self.t[best]), NEAREST, clamped,
                      int(self.dropped[best]), float(self.vmax[best]))
