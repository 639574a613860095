"""First contacts of guarded moves: which contact state a straight motion meets first.

From no contact every single-contact state is geometrically adjacent, so the Petri net
allows null -> X for every X. Where the part actually starts decides which X a motion can
reach first (the paper's Table 3 lists only t1: no contact -> (a-10)). For the planner,
deca casts straight motions q(s) = q0 + s W^-1 u from configurations q0 of the initial
uncertainty box in directions u spread over the unit sphere of u-space, advances each
conservatively (a step no longer than the current separation / sqrt(2) cannot make the
bodies overlap: every point of the part moves at most sqrt(2) |u| per unit s when
|u| = 1 and l bounds the lever arms), bisects to the first touching configuration and
labels it with its active pairs.
"""
from __future__ import annotations

import numpy as np


def sphere_directions(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (Fibonacci sphere)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5 ** 0.5) * k
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def initial_box(task, n: int, seed: int = 0) -> np.ndarray:
    """The initial pose and n - 1 seeded samples of its uncertainty box."""
    rng = np.random.default_rng(seed)
    q0 = np.asarray(task.initial_pose, float)
    half = np.asarray(task.initial_uncertainty, float)
    extra = q0 + half * (2 * rng.random((max(n - 1, 0), 3)) - 1)
    return np.vstack([q0[None], extra])


def first_contacts(model, starts, directions, lever, max_travel=None, tol=1e-6):
    """For each (start, direction): the configuration of first contact and its marking.

    Returns (q_contact (K, 3), markings list of frozensets, ray (K,) flat index
    start * len(directions) + direction), skipping motions that leave the compile region
    or travel max_travel (mm) without touching anything.
    """
    task = model.task
    region = np.array(task.region)
    span = region[:, 1] - region[:, 0]
    if max_travel is None:
        max_travel = float(np.hypot(span[0], span[1]) + lever * span[2])
    W_inv = np.array([1.0, 1.0, 1.0 / lever])
    q0 = np.repeat(starts, len(directions), 0)
    qd = np.tile(directions * W_inv, (len(starts), 1))
    s = np.zeros(len(q0))
    alive = model.separation(q0) > tol
    hit = np.zeros(len(q0), bool)
    for _ in range(400):
        idx = np.flatnonzero(alive & ~hit)
        if not len(idx):
            break
        q = q0[idx] + s[idx, None] * qd[idx]
        sep = model.separation(q)
        touching = sep <= tol
        hit[idx[touching]] = True
        step = np.maximum(sep / np.sqrt(2.0), 0.25 * tol)
        s[idx[~touching]] += step[~touching]
        q_next = q0[idx] + s[idx, None] * qd[idx]
        gone = ((q_next < region[:, 0]) | (q_next > region[:, 1])).any(1) | (s[idx] > max_travel)
        alive[idx[gone & ~touching]] = False
    idx = np.flatnonzero(hit)
    # the conservative advance stops within tol of contact; refine onto the contact surface
    lo, hi = s[idx] - 4 * tol, s[idx] + 4 * tol
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        sep = model.separation(q0[idx] + mid[:, None] * qd[idx])
        over = sep < 0
        hi = np.where(over, mid, hi)
        lo = np.where(over, lo, mid)
    qc = q0[idx] + lo[:, None] * qd[idx]
    act = model.active(qc, tol_h=10 * tol)
    markings = [frozenset(model.labels[i] for i in np.flatnonzero(row)) for row in act]
    return qc, markings, idx
