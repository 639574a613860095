"""Interpolating a velocity table at a configuration: the executor's per-tick lookup.

Shared by the runtime executor and the compiler's accuracy report; numpy only, so the
executor can run it without cvxpy.

numpy only. Trilinear interpolation of the unit command inside cells flagged smooth at
compile time, renormalised; elsewhere (infeasible or relaxed corners, a jump of the
optimal direction) the nearest feasible node -- of the corners solved with every row
(nothing dropped, `full`) where one weighs above FULL_WEIGHT (on a relaxed node itself, its
own exact command). Queries outside the grid are clamped to its edge and flagged.

Why the full corners first: a relaxed node is where the max-min problem could not disable
every unwanted transition; its optimum may be a retreat along which no pair closes, so
uncapped. On the dual peg's {2-e} tabulated at 1 mm cells (a trial of finer grids), a cell
with six full corners (the command down into the hole, 143-223 mm/s) and two relaxed ones
(the retreat) answered the retreat where it was nearest: 1 ms pulses of 1.5 m/s against
the descent wound the wrist to 1,660 N mm and landed b on wall 12 at 248 N (wrench monitor,
150 cm/s, seed 12); with the full corner, 90 of 90. On its 32^3 tables, seeds 0-89 at
150 cm/s: 0.340 -> 0.334 s (contact), 0.362 -> 0.355 s (wrench, 88 of 90 both;
docs/results.md).
"""
from __future__ import annotations

from dataclasses import dataclass
import struct
from math import inf as INF, sqrt

import numpy as np

INTERP, NEAREST, NONE = "interp", "nearest", "none"
FULL_WEIGHT = 1e-6   # the least weight of a full corner preferred to a relaxed nearest:
#                      a query on a relaxed node (1e-16 of a cell off) keeps its own command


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
        self.full = self.feasible & (self.dropped == 0)   # solved with every row
        self.smooth = np.asarray(smooth, bool)
        self.vmax = (np.full(self.t.shape, np.inf) if vmax is None
                     else np.asarray(vmax, float).ravel())
        ny, na = int(self.shape[1]), int(self.shape[2])
        # flat offsets of a cell's 8 corners, in the order of the weights below
        self._offsets = np.array([i * ny * na + j * na + k
                                  for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        self._strides = np.array([ny * na, na, 1])
        self._lo = [float(v) for v in self.lo]
        self._hi = [float(v) for v in self.hi]
        self._inv = [1.0 / float(v) for v in self.step]
        self._top = [int(n) - 1 for n in self.shape]
        self._sx, self._sy = ny * na, na
        self._prepare_scalar()

    def _prepare_scalar(self):
        """command_at and cap_at: lookup() for one query in Python floats (_scalar_queries)."""
        self.command_at, self.cap_at = _scalar_queries(self)

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["command_at"], state["cap_at"]       # closures over memoryviews
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._prepare_scalar()

    def covers(self, x, y, a) -> bool:
        """Whether (x, y, a) is on the grid (lookup() would not clamp it)."""
        (lx, ly, la), (hx, hy, ha) = self._lo, self._hi
        return lx <= x <= hx and ly <= y <= hy and la <= a <= ha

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
        full = self.full[idx] & (weights > FULL_WEIGHT)
        best = idx[np.argmax(np.where(full if full.any() else ok, weights, -1.0))]
        return Lookup(self.u[best].copy(), float(self.t[best]), NEAREST, clamped,
                      int(self.dropped[best]), float(self.vmax[best]))

    def corners_at(self, x, y, a) -> list:
        """The feasible corners of lookup()'s cell at (x, y, a), heaviest first (the first
        of equal weights in lookup()'s corner order): [(ux, uy, ua, vmax)], Python floats.
        The executor's choice in a cell of two regimes (runtime/executor.py)."""
        cell, frac = [], []
        for k, v in enumerate((x, y, a)):
            f = (float(v) - self._lo[k]) * self._inv[k]
            top = self._top[k]
            f = 0.0 if f < 0.0 else (top if f > top else f)
            i = min(int(f), top - 1)
            cell.append(i)
            frac.append(f - i)
        wx, wy, wa = frac
        vx, vy, va = 1.0 - wx, 1.0 - wy, 1.0 - wa
        weights = (vx * vy * va, vx * vy * wa, vx * wy * va, vx * wy * wa,
                   wx * vy * va, wx * vy * wa, wx * wy * va, wx * wy * wa)
        base = cell[0] * self._sx + cell[1] * self._sy + cell[2]
        order = sorted(range(8), key=lambda c: -weights[c])          # stable: corner order
        out = []
        for c in order:
            n = int(self._offsets[c]) + base
            if self.feasible[n]:
                u = self.u[n]
                out.append((float(u[0]), float(u[1]), float(u[2]), float(self.vmax[n])))
        return out

# --- the executor's single queries, in Python floats ---------------------------------------

def _scalar_queries(table: Table):
    """(command_at, cap_at) of a table: lookup()'s decision for one query without numpy or
    a Lookup record -- the same cell, weights (the same products in the same order), smooth
    / nearest / none choice and cap; the interpolated u differs from lookup()'s only in the
    summation order of the weighted corners (a few ulp; tests/test_fast_decision.py).

    A numpy call on a 3-vector costs ~1 us, so a query is written out in scalars (~1 us):
    closures over the table's constants and flat buffers (a memoryview or bytes item is
    ~30 ns), floats throughout (a float compared with or added to an int takes CPython's
    slow path; cell indices are exact as floats). A cell is indexed by its first corner's
    node; a query never reads cells past the last node of an axis.

        command_at(x, y, a, px=None, py=None, pa=None)
                -> (ux, uy, ua, vmax, mode, clamped, vmax_p) | None
            u the unit command, vmax the approach-speed cap, mode INTERP or NEAREST,
            Python floats; None where lookup()'s mode is NONE. vmax_p: cap_at(px, py, pa)
            (inf without p), the cap at a second configuration (the executor's predicted
            one), in the same call.
        cap_at(x, y, a, ux=None, uy=None, ua=None) -> mm/s
            lookup(q).vmax (inf where its mode is NONE); the cap is stored per node with
            the node's own command, so the command (u) is not needed.
    """
    nx, ny, na = (int(n) for n in table.shape)
    U = memoryview(table.u.reshape(-1))                      # node n's u at 3n .. 3n + 2
    V = memoryview(np.ascontiguousarray(table.vmax, float))
    # per cell: bit c set when its corner c (lookup()'s order) is feasible (fmask), and
    # when it is full, solved with every row (umask)
    fmask = _corner_mask(table.feasible, (nx, ny, na)).tobytes()
    umask = _corner_mask(table.full, (nx, ny, na)).tobytes()
    smooth = np.zeros((nx, ny, na), np.uint8)
    vmin = np.full((nx, ny, na), np.inf)
    if min(nx, ny, na) > 1:
        smooth[:-1, :-1, :-1] = table.smooth
        v = table.vmax.reshape(nx, ny, na)
        cell = v[:-1, :-1, :-1].copy()
        for i, j, k in ((0, 0, 1), (0, 1, 0), (0, 1, 1), (1, 0, 0), (1, 0, 1), (1, 1, 0),
                        (1, 1, 1)):
            np.minimum(cell, v[i:nx - 1 + i, j:ny - 1 + j, k:na - 1 + k], out=cell)
        vmin[:-1, :-1, :-1] = cell                           # the cell's smallest cap
    smooth = smooth.tobytes()
    vmin = memoryview(vmin.reshape(-1))
    offsets = tuple(int(o) for o in table._offsets)
    lx, ly, la = table._lo
    ix, iy, ia = table._inv
    tx, ty, ta = (float(t) for t in table._top)
    sx, sy = float(table._sx), float(table._sy)
    # a cell's 8 corners' u in one read of the node-major (n, 3) buffer: the corner pairs
    # (k, k + 1) at nodes 0, na, ny na, ny na + na of the cell, 6 contiguous doubles each,
    # the bytes between them skipped (native order, no alignment: numpy's float64 layout)
    gap1, gap2 = 24 * (na - 2), 24 * (ny * na - na - 2)
    corners = struct.Struct(f"=6d{gap1}x6d{gap2}x6d{gap1}x6d").unpack_from

    o1, o2, o3, o4, o5, o6, o7 = offsets[1:]

    def heaviest(m, base, wx, wy, wa, top) -> int:
        # the corner of bits m (lookup()'s order) of largest weight above top, the first
        # of equal ones; -1 when none is
        vx, vy, va = 1.0 - wx, 1.0 - wy, 1.0 - wa
        best = -1
        p = vx * vy
        if m & 1 and p * va > top:
            best, top = base, p * va
        if m & 2 and p * wa > top:
            best, top = base + o1, p * wa
        p = vx * wy
        if m & 4 and p * va > top:
            best, top = base + o2, p * va
        if m & 8 and p * wa > top:
            best, top = base + o3, p * wa
        p = wx * vy
        if m & 16 and p * va > top:
            best, top = base + o4, p * va
        if m & 32 and p * wa > top:
            best, top = base + o5, p * wa
        p = wx * wy
        if m & 64 and p * va > top:
            best, top = base + o6, p * va
        if m & 128 and p * wa > top:
            best = base + o7
        return best

    def nearest(base, wx, wy, wa) -> int:
        # lookup()'s nearest node: the full corner of largest weight above FULL_WEIGHT,
        # else the feasible corner of largest weight; -1 when no corner is feasible
        m = fmask[base]
        if not m:
            return -1
        full = umask[base]
        if full:
            best = heaviest(full, base, wx, wy, wa, FULL_WEIGHT)
            if best >= 0:
                return best
        return heaviest(m, base, wx, wy, wa, -1.0)

    # command_at and cap_at repeat the per-axis cell location on purpose: a Python call
    # (or a loop over the three axes) costs about as much as one axis's arithmetic, and
    # the whole decision's budget is ~3 us; tests/test_fast_decision.py checks both
    # against lookup() inside, on nodes, on faces and outside the grid.
    def command_at(x, y, a, px=None, py=None, pa=None):
        # per axis: f in steps from the first node; inside [0, top) its cell is floor(f)
        # = f - f % 1.0 and the fraction f % 1.0, exactly lookup()'s int(f) and f - int(f)
        clamped = False
        f = (x - lx) * ix
        if 0.0 <= f < tx:
            wx = f % 1.0
            ci = f - wx
        elif f < 0.0:
            ci, wx = 0.0, 0.0
            clamped = f < -1e-9 or clamped
        elif f >= tx:
            ci, wx = tx - 1.0, 1.0
            clamped = f > tx + 1e-9 or clamped
        else:                             # NaN: lookup()'s error
            ci, wx = _edge(f, tx)
            clamped = f < -1e-9 or f > tx + 1e-9
        f = (y - ly) * iy
        if 0.0 <= f < ty:
            wy = f % 1.0
            cj = f - wy
        elif f < 0.0:
            cj, wy = 0.0, 0.0
            clamped = f < -1e-9 or clamped
        elif f >= ty:
            cj, wy = ty - 1.0, 1.0
            clamped = f > ty + 1e-9 or clamped
        else:                             # NaN: lookup()'s error
            cj, wy = _edge(f, ty)
            clamped = clamped or f < -1e-9 or f > ty + 1e-9
        f = (a - la) * ia
        if 0.0 <= f < ta:
            wa = f % 1.0
            ck = f - wa
        elif f < 0.0:
            ck, wa = 0.0, 0.0
            clamped = f < -1e-9 or clamped
        elif f >= ta:
            ck, wa = ta - 1.0, 1.0
            clamped = f > ta + 1e-9 or clamped
        else:                             # NaN: lookup()'s error
            ck, wa = _edge(f, ta)
            clamped = clamped or f < -1e-9 or f > ta + 1e-9
        base = int(ci * sx + cj * sy + ck)
        if smooth[base]:
            (x0, y0, a0, x1, y1, a1, x2, y2, a2, x3, y3, a3,
             x4, y4, a4, x5, y5, a5, x6, y6, a6, x7, y7, a7) = corners(U, 24 * base)
            vx, vy, va = 1.0 - wx, 1.0 - wy, 1.0 - wa
            p = vx * vy
            w0, w1 = p * va, p * wa
            p = vx * wy
            w2, w3 = p * va, p * wa
            p = wx * vy
            w4, w5 = p * va, p * wa
            p = wx * wy
            w6, w7 = p * va, p * wa
            ux = w0 * x0 + w1 * x1 + w2 * x2 + w3 * x3 + w4 * x4 + w5 * x5 + w6 * x6 + w7 * x7
            uy = w0 * y0 + w1 * y1 + w2 * y2 + w3 * y3 + w4 * y4 + w5 * y5 + w6 * y6 + w7 * y7
            ua = w0 * a0 + w1 * a1 + w2 * a2 + w3 * a3 + w4 * a4 + w5 * a5 + w6 * a6 + w7 * a7
            n = sqrt(ux * ux + uy * uy + ua * ua)
            ux, uy, ua, v, mode = ux / n, uy / n, ua / n, vmin[base], INTERP
        else:
            best = nearest(base, wx, wy, wa)
            if best < 0:
                return None
            b = 3 * best
            ux, uy, ua, v, mode = U[b], U[b + 1], U[b + 2], V[best], NEAREST
        if px is None:
            return ux, uy, ua, v, mode, clamped, INF
        # the cap at p: cap_at(px, py, pa), inline (a call costs as much as an axis)
        f = (px - lx) * ix
        if 0.0 <= f < tx:
            wx = f % 1.0
            ci = f - wx
        elif f < 0.0:
            ci, wx = 0.0, 0.0
        elif f >= tx:
            ci, wx = tx - 1.0, 1.0
        else:
            ci, wx = _edge(f, tx)
        f = (py - ly) * iy
        if 0.0 <= f < ty:
            wy = f % 1.0
            cj = f - wy
        elif f < 0.0:
            cj, wy = 0.0, 0.0
        elif f >= ty:
            cj, wy = ty - 1.0, 1.0
        else:
            cj, wy = _edge(f, ty)
        f = (pa - la) * ia
        if 0.0 <= f < ta:
            wa = f % 1.0
            ck = f - wa
        elif f < 0.0:
            ck, wa = 0.0, 0.0
        elif f >= ta:
            ck, wa = ta - 1.0, 1.0
        else:
            ck, wa = _edge(f, ta)
        base = int(ci * sx + cj * sy + ck)
        if smooth[base]:
            return ux, uy, ua, v, mode, clamped, vmin[base]
        best = nearest(base, wx, wy, wa)
        return ux, uy, ua, v, mode, clamped, (V[best] if best >= 0 else INF)

    def cap_at(x, y, a, ux=None, uy=None, ua=None):
        f = (x - lx) * ix
        if 0.0 <= f < tx:
            wx = f % 1.0
            ci = f - wx
        elif f < 0.0:
            ci, wx = 0.0, 0.0
        elif f >= tx:
            ci, wx = tx - 1.0, 1.0
        else:
            ci, wx = _edge(f, tx)
        f = (y - ly) * iy
        if 0.0 <= f < ty:
            wy = f % 1.0
            cj = f - wy
        elif f < 0.0:
            cj, wy = 0.0, 0.0
        elif f >= ty:
            cj, wy = ty - 1.0, 1.0
        else:
            cj, wy = _edge(f, ty)
        f = (a - la) * ia
        if 0.0 <= f < ta:
            wa = f % 1.0
            ck = f - wa
        elif f < 0.0:
            ck, wa = 0.0, 0.0
        elif f >= ta:
            ck, wa = ta - 1.0, 1.0
        else:
            ck, wa = _edge(f, ta)
        base = int(ci * sx + cj * sy + ck)
        if smooth[base]:
            return vmin[base]
        best = nearest(base, wx, wy, wa)
        return V[best] if best >= 0 else INF

    return command_at, cap_at


def _corner_mask(flags, shape) -> np.ndarray:
    """uint8 per cell (at its first corner): bit c set when corner c (lookup()'s order)
    has the per-node flag."""
    nx, ny, na = shape
    ok = np.asarray(flags, bool).reshape(nx, ny, na)
    mask = np.zeros((nx, ny, na), np.uint8)
    if min(nx, ny, na) > 1:
        for c, (i, j, k) in enumerate((i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)):
            mask[:-1, :-1, :-1] |= ok[i:nx - 1 + i, j:ny - 1 + j, k:na - 1 + k].astype(np.uint8) << c
    return mask


def _edge(f: float, top: float):
    """lookup()'s cell index (a float) and fraction along one axis for f (in steps from the
    first node) outside [0, top): clamped to the grid, the last node in the last cell."""
    f = 0.0 if f < 0.0 else (top if f > top else f)
    i = float(int(f))
    if i > top - 1.0:
        i = top - 1.0
    return i, f - i
