"""The free-space components next to many states' samples at once (freespace.py's
neighbour_components for several markings, batched).

Each sample is pushed off its contacts (PUSH) and the pushed points' components looked
up; the pushes of every marking go to one FreeSpace.component_many call per step, whose
overlap checks and slice lookups are row-wise: the same components as marking by marking,
with one lookup per slice instead of one per slice and marking (the state search's
samples of 80 markings lie on the same ~130 angles).
"""
from __future__ import annotations

import numpy as np

from compiler.model.freespace import PUSH, push_directions


def neighbour_components_many(model, space, items) -> list:
    """[neighbour_components(model, space, marking, Q) for marking, Q in items], every
    marking non-empty."""
    outs, pending = [], []
    for j, (marking, Q) in enumerate(items):
        Q = np.asarray(Q, float)
        dirs, todo = push_directions(model, marking, Q)
        outs.append([None] * len(Q))
        pending.append((j, Q, dirs, todo))
    for step in PUSH:
        points, owners = [], []
        for j, Q, dirs, todo in pending:
            if todo:
                P = Q[todo].copy()
                P[:, :2] += step * dirs[todo]
                points.append(P)
                owners += [(j, r) for r in todo]
        if not owners:
            break
        left: dict = {}
        for (j, r), k in zip(owners, space.component_many(np.concatenate(points))):
            if k is None:
                left.setdefault(j, []).append(r)
            else:
                outs[j][r] = k
        pending = [(j, Q, dirs, left.get(j, [])) for j, Q, dirs, _ in pending]
    return outs
