"""Velocity tables: the optimal command over a grid of q for each (marking, next transition).

For each pair the grid covers the configurations where the marking occurs (the state
search's samples), padded, inside the compile region. At every node the max-min problem is
solved exactly (synthesis.synthesize_batch's pipeline, relaxing when infeasible) at the
node's image on the state's manifold (`Manifold`: where the state can occur); the node
stores the unit command u = W qdot, the margin t, feasibility, which disabling rows were
dropped, and the approach-speed cap vmax of that command; and the cap of the state's
regain move at the node itself (compiler/tables/regain.py). Each grid cell also gets a `smooth` flag: its eight corners are feasible and in
the same regime -- relaxed the same way (`dropped`) and with the same rows set aside by the
time-to-event guard (`aside`, not stored: the optimum jumps where either changes) -- and
point within JUMP_DEG of each other (a backstop for jumps inside one regime: a vertex
passing close to a surface's end turns a segment-distance row quickly). The runtime
interpolates only inside smooth cells and takes the nearest valid node elsewhere.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compiler.synthesis.approach import STORED_CAP, speed_cap
from compiler.synthesis.controls import DiscreteControl, w_inverse
from compiler.synthesis.pipeline import ExactBatch, run
from compiler.tables.regain import corner_cells, regain_nodes

REGAIN = ("regain_feasible", "regain_vmax")     # compiler/tables/regain.py
JUMP_DEG = 20.0          # 60 was tried as a backstop only: the single peg's insertions fell
#                          (interpolating across a jump of 20-60 deg averages two commands)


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


# --- where a state occurs: the manifold a table's nodes are mapped onto ------------------

CONTACT, LINE, POINT = "contact", "line", "point"
RANK_TOL = 1e-6          # relative singular value below which constraint rows are dependent
END_MARGIN = 1e-3        # fraction of a line state's realizable length kept off its ends
POINT_LENGTH = 1e-6      # mm: a realizable interval shorter than this is a point


@dataclass(frozen=True)
class Manifold:
    """The configurations where a marking can occur, as its table's nodes are mapped onto
    them (plain data: it travels in a TableUnit and is part of its key).

    CONTACT: every pair's h = 0 by ContactModel.project (alpha kept for one or two pairs):
      the state's manifold is parametrised by alpha (and a slide for one pair). A single
      contact's nodes stay on its contact *line*, past the surface segment's ends too:
      moving them back onto the segment improved the accuracy at realizable samples
      (single peg p95 1.2 -> 0.6 deg) but the runtime queries there (a vertex sliding off
      its surface's end) and insertions fell from 57 to 41 of 60 (10/37/150 cm/s).
    LINE: the contact normals are parallel (a flush edge, two collinear contacts): the state
      occurs at one angle alpha* only, on a straight line in (x, y); `q` is a point of it,
      `d` its unit direction in (x, y), `s` the realizable interval (mm along d from q:
      every pair's contact point on its segment). A node maps to alpha*, its foot on the
      line, clamped to the interval. ContactModel.project keeps alpha, so it took a node
      at alpha != alpha* to the other solution of the two line equations (corner on
      corner), never to the flush state.
    POINT: the constraints fix q (rank 3), or the line's realizable interval is a single
      configuration (a third contact collinear with a flush pair, met at segment ends),
      or three or more dependent contacts whose samples are all one configuration (a
      vertex at a fixture corner with a third contact at a segment's end): every node
      gets the command at `q`, the state's one configuration.
    """

    kind: str = CONTACT
    q: tuple = ()
    d: tuple = ()
    s: tuple = ()

    def project(self, model, marking, nodes) -> np.ndarray:
        nodes = np.atleast_2d(np.asarray(nodes, float))
        if self.kind == POINT:
            return np.broadcast_to(np.asarray(self.q, float), nodes.shape).copy()
        if self.kind == LINE:
            q0, d = np.asarray(self.q, float), np.asarray(self.d, float)
            s = np.clip((nodes[:, :2] - q0[:2]) @ d, *self.s)
            out = np.empty_like(nodes)
            out[:, :2] = q0[:2] + s[:, None] * d
            out[:, 2] = q0[2]
            return out
        return model.project(marking, nodes)

    def plain(self) -> tuple:
        return (self.kind, tuple(map(float, self.q)), tuple(map(float, self.d)),
                tuple(map(float, self.s)))

    @classmethod
    def of_plain(cls, t) -> "Manifold":
        return cls(str(t[0]), tuple(t[1]), tuple(t[2]), tuple(t[3]))


def manifold_of(model, marking, samples, lever: float) -> Manifold:
    """Which Manifold a marking's table is tabulated on, from the constraint rows at its
    sample configurations (the state search's, on the manifold)."""
    if len(marking) < 2 or len(samples) == 0:
        return Manifold()
    idx = [model.index[p] for p in sorted(marking)]
    S = np.atleast_2d(np.asarray(samples, float))
    q0 = S[0]
    A = model.evaluate(q0[None], idx).a[0]                       # (k, 3)
    W = np.array([1.0, 1.0, lever])
    sv = np.linalg.svd(A / W, compute_uv=False)
    rank = int((sv > RANK_TOL * sv[0]).sum())
    if rank >= 3:
        return Manifold(POINT, tuple(map(float, q0)))
    if rank < len(idx) and len(idx) >= 3 and np.ptp(S * W, axis=0).max() < POINT_LENGTH:
        # a dependent third contact (a vertex at a fixture corner, on both of its
        # surfaces, with a corner on the edge's end): it holds only where segments end,
        # and every sample found is that one configuration
        return Manifold(POINT, tuple(map(float, q0)))
    axy = A[:, :2]
    sxy = np.linalg.svd(axy, compute_uv=False)
    if (sxy > RANK_TOL * sxy[0]).sum() >= 2:
        return Manifold()
    n = axy[np.argmax(np.linalg.norm(axy, axis=1))]
    n = n / np.linalg.norm(n)
    d = np.array([-n[1], n[0]])
    # at fixed alpha every pair's contact fraction t is affine along the line
    ends = np.array([q0, q0 + np.r_[d, 0.0]])
    t = model.evaluate(ends, idx).t                              # (2, k)
    t0, dt = t[0], t[1] - t[0]
    lo, hi = -np.inf, np.inf
    for a, b in zip(t0, dt):
        if abs(b) < 1e-12:
            continue
        s0, s1 = sorted(((0.0 - a) / b, (1.0 - a) / b))
        lo, hi = max(lo, s0), min(hi, s1)
    if not np.isfinite(lo) or not np.isfinite(hi):
        return Manifold(LINE, tuple(map(float, q0)), tuple(map(float, d)), (lo, hi))
    if hi - lo < POINT_LENGTH:
        return Manifold(POINT, tuple(map(float, q0)))
    pad = END_MARGIN * (hi - lo)
    return Manifold(LINE, tuple(map(float, q0)), tuple(map(float, d)),
                    (float(lo + pad), float(hi - pad)))


def compute_block(model, control: DiscreteControl, grid: GridSpec, lever: float,
                  recoverable=frozenset(), pairs=None, x_range=None, distinct=True,
                  manifold: Manifold | None = None) -> dict:
    """The nodes of grid x-slices x_range = (i0, i1) (default all): arrays u (n, ny, na, 3),
    t, feasible, dropped, vmax, and the rows used. A block is the compiler's work unit;
    blocks of one table are put together by `assemble`.

    pairs: the contact pairs the approach-speed cap checks (compiler/synthesis/approach.py).
    distinct: solve each distinct projected configuration once (False: every node; the
    same arrays, slower -- the reference for tests and benchmarks).
    manifold: where the marking occurs (manifold_of); default CONTACT, ContactModel.project.
    """
    i0, i1 = x_range if x_range is not None else (0, grid.shape[0])
    ax, ay, aa = grid.axes()
    X, Y, A = np.meshgrid(ax[i0:i1], ay, aa, indexing="ij")
    nodes = np.stack([X.ravel(), Y.ravel(), A.ravel()], 1)
    # a state occurs only on its contact manifold: each node gets the command of its
    # projection onto it, so the field is smooth across the manifold (a node just inside
    # a surface and one just outside would otherwise see different guard decisions)
    Q = (manifold or Manifold()).project(model, control.marking, nodes)
    # on a contact manifold of lower dimension many nodes project onto the same q (a
    # single contact's table: one axis collapses; dual peg 32^3: 950k nodes, 227k distinct
    # q): solve each distinct q once. Every step is row-wise, so the arrays are the same
    # bit for bit (tools/same_tables.py)
    Qu, back = _distinct_rows(Q) if distinct else (Q, np.arange(len(Q)))
    # synthesize_batch's pipeline run, kept whole for the rows the guard set aside (zero
    # rows of o.G): with the dropped rows they are the node's regime (smooth_cells)
    res = run(model, control, Qu, lever, ExactBatch, recoverable)
    qdot = res.u * w_inverse(lever)
    task = model.task
    # the cap at the image, like the command (the lower of it and the cap at the node itself
    # was measured: the single peg unchanged, the dual peg 84 + 85 of 90 instead of 90 + 90
    # at 37 and 150 cm/s -- slower in {a-11}, it landed flat on three pairs at once)
    vmax = np.minimum(speed_cap(model, control.marking, Qu, qdot, task.touch_speed,
                                task.brake_time, pairs), STORED_CAP)[back]
    shape = (i1 - i0,) + tuple(grid.shape[1:])
    regain = {k: v.reshape(shape + v.shape[1:])
              for k, v in regain_nodes(model, control.marking, nodes, lever, pairs).items()}
    bits = _bits(res.dropped)
    aside = _bits(~np.any(res.G != 0.0, axis=-1))
    return {"u": res.u.astype(np.float32)[back].reshape(shape + (3,)),
            "t": res.t.astype(np.float32)[back].reshape(shape),
            "feasible": res.feasible[back].reshape(shape),
            "dropped": bits[back].reshape(shape),
            "vmax": vmax.astype(np.float32).reshape(shape),
            "aside": aside[back].reshape(shape),
            **regain,
            "rows": res.control.rows}


def _bits(mask: np.ndarray) -> np.ndarray:
    """(N, m) bool -> (N,) uint32, bit k for column k."""
    return (mask.astype(np.uint32) << np.arange(mask.shape[1], dtype=np.uint32)).sum(1).astype(np.uint32)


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
    keys = ("u", "t", "feasible", "dropped", "vmax") + (("aside",) if all("aside" in b for b in blocks) else ())
    keys += REGAIN if all(REGAIN[0] in b for b in blocks) else ()
    arrays = {k: np.concatenate([b[k] for b in blocks], 0) for k in keys}
    arrays["smooth"] = smooth_cells(arrays["u"], arrays["feasible"], arrays["dropped"],
                                    aside=arrays.get("aside"))
    if REGAIN[0] in arrays:
        arrays["regain_smooth"] = corner_cells(arrays["regain_feasible"])
    return arrays


def smooth_cells(u, feasible, dropped, jump_deg: float = JUMP_DEG, aside=None) -> np.ndarray:
    """Cells whose 8 corners are feasible, equally relaxed (and with the same rows set aside
    by the guard, given `aside`) and within jump_deg of each other."""
    corners = [(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)]

    def sl(a, c):
        nx, ny, na = a.shape[:3]
        return a[c[0]:nx - 1 + c[0], c[1]:ny - 1 + c[1], c[2]:na - 1 + c[2]]

    ok = np.ones(tuple(n - 1 for n in feasible.shape), bool)
    d0 = sl(dropped, corners[0])
    mean = np.zeros(ok.shape + (3,))
    s0 = None if aside is None else sl(aside, corners[0])
    for c in corners:
        ok &= sl(feasible, c) & (sl(dropped, c) == d0)
        if aside is not None:
            ok &= sl(aside, c) == s0
        mean += sl(u, c)
    norm = np.linalg.norm(mean, axis=-1, keepdims=True)
    mean = mean / np.maximum(norm, 1e-12)
    cos_half = np.cos(np.radians(jump_deg) / 2)
    for c in corners:
        ok &= np.einsum("...i,...i->...", sl(u, c), mean) >= cos_half
    return ok
