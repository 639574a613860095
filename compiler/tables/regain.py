"""The regain cap of a contact state: how fast the part may move back onto it.

After an unplanned loss of contact the executor makes a guarded move back onto the last
contact state's pairs (runtime/executor.py, `regain_move`): along the sum of the unit
directions (in u-space) that close each pair's segment distance fastest, at the
approach-speed cap over every pair (none of them is in contact then). The direction costs
the runtime one segment distance per lost pair; the cap, every pair's geometry at q and at
the delay's landing point (~25 us per decision in Python: the table decision's p99). Both
depend only on the state and q, so the cap is tabulated on the state's table grid --
at the nodes themselves, not projected: the part is off the manifold by definition -- and
the runtime looks it up, the smallest of a cell's corners, as for a command's cap.
numpy only.
"""
from __future__ import annotations

from math import cos, sin, sqrt

import numpy as np

from compiler.synthesis.approach import STORED_CAP, speed_cap

_NOTHING = frozenset()


def regain_direction_one(geom, marking, x: float, y: float, a: float, lever: float):
    """The unit regain direction in u-space at one configuration, in Python floats
    (geom: compiler.synthesis.scalar.geometry of the contact model): the sum of the unit
    directions that close each of `marking`'s pairs' segment distance fastest, normalised;
    None where they cancel. What the executor's regain_move follows; regain_direction is
    the same, vectorised. Summed in sorted-label order: a set's iteration order changes
    with the process's string hashing, and the sum's last bits with it (the exported C
    rule, export/, sums in the same order)."""
    c, s = cos(a), sin(a)
    ux = uy = ua = 0.0
    for i in geom.sorted_pairs(marking):
        _, g = geom.segment(i, c, s, x, y)
        gx, gy, ga = g[0], g[1], g[2] / lever                  # d dist / du
        n = sqrt(gx * gx + gy * gy + ga * ga) or 1e-12
        ux, uy, ua = ux - gx / n, uy - gy / n, ua - ga / n
    n = sqrt(ux * ux + uy * uy + ua * ua)
    if n <= 1e-9:
        return None
    return ux / n, uy / n, ua / n


def regain_direction(model, marking, nodes, lever: float) -> np.ndarray:
    """(N, 3) unit regain directions in u-space at configurations `nodes` (N, 3), zero
    where the closing directions cancel: regain_direction_one, vectorised."""
    nodes = np.atleast_2d(np.asarray(nodes, float))
    idx = [model.index[p] for p in sorted(marking)]
    if not idx:                                                  # no contact: nothing to regain
        return np.zeros((len(nodes), 3))
    _, grad = model.segment_gradients(nodes, idx)                # (N, P, 3)
    g = grad.copy()
    g[..., 2] /= lever                                           # d dist / du
    n = np.linalg.norm(g, axis=-1, keepdims=True)
    u = -(g / np.where(n > 0.0, n, 1e-12)).sum(1)
    norm = np.linalg.norm(u, axis=-1)
    return np.where((norm > 1e-9)[:, None], u / np.maximum(norm, 1e-300)[:, None], 0.0)


def regain_nodes(model, marking, nodes, lever: float, pairs=None) -> dict:
    """At configurations `nodes`: `regain_feasible` (N,) where the regain direction is
    defined, and `regain_vmax` (N,) mm/s, its approach-speed cap for the pairs `pairs`
    (compiler/synthesis/approach.py; no pair in contact)."""
    u = regain_direction(model, marking, nodes, lever)
    feasible = np.any(u != 0.0, axis=1)
    if not feasible.any():                  # no contact to regain (the null state's table)
        return {"regain_feasible": feasible,
                "regain_vmax": np.full(len(u), STORED_CAP, np.float32)}
    unit = u.copy()
    unit[:, 2] /= lever                                          # qdot per unit speed
    task = model.task
    vmax = np.minimum(speed_cap(model, _NOTHING, nodes, unit, task.touch_speed,
                                task.brake_time, pairs), STORED_CAP)
    return {"regain_feasible": feasible, "regain_vmax": vmax.astype(np.float32)}


def corner_cells(feasible: np.ndarray) -> np.ndarray:
    """(nx-1, ny-1, na-1): cells whose 8 corners are feasible (their cap is the corners'
    smallest; any other cell takes its nearest feasible node's)."""
    nx, ny, na = feasible.shape
    ok = np.ones((nx - 1, ny - 1, na - 1), bool)
    for i in (0, 1):
        for j in (0, 1):
            for k in (0, 1):
                ok &= feasible[i:nx - 1 + i, j:ny - 1 + j, k:na - 1 + k]
    return ok
