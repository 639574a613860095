"""Multi-pair events: pairs of realizable contact states joined by one event that gains
(or loses) several pairs at once -- an edge landing flush. A marking is joined to a larger
one when, a step MULTI_STEP off the larger's samples in some direction, exactly the smaller
marking's pairs remain active (compiler/model/petri.py builds their transitions).
numpy only.
"""
from __future__ import annotations

import numpy as np

from compiler.model.contact import ContactModel
from compiler.model.freespace import separation as _separation

MULTI_STEP = 1e-4          # mm (and mm of l alpha): the step off a marking that tests an event


def multi_pair_events(model: ContactModel, markings, samples) -> list:
    """(smaller, larger) pairs of realizable markings joined by one event that gains (or,
    backwards, loses) two or more pairs at once: an edge landing flush on a surface, a
    vertex entering a concave corner, a flush part reaching a second surface.

    Such an event is kept where the geometry makes it the only way between the two: no
    realizable marking lies strictly between them (when one does, single-pair transitions
    through it already join them, the special case that stays), and at some configuration
    of the larger marking a motion keeps the smaller marking's pairs in contact while all
    the others separate (q + s d with A_small d = 0 and a_j . d > 0 for the pairs lost,
    checked to first order and then classified at s = MULTI_STEP)."""
    known = set(markings)
    out = []
    lever = model.task.lever
    w = np.array([1.0, 1.0, lever])
    dirs = _sphere(160)
    for big in markings:
        if len(big) < 2:
            continue
        for small in markings:
            if len(big) - len(small) < 2 or not small < big:
                continue
            if any(small < m < big for m in known):
                continue
            Q = np.asarray(samples[big])
            if _event_at(model, small, big, Q, dirs, w):
                out.append((small, big))
    return sorted(out, key=lambda sb: (len(sb[0]), sorted(sb[0]), len(sb[1]), sorted(sb[1])))


def _sphere(n):
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5 ** 0.5) * k
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def _event_at(model, small, big, Q, dirs, w) -> bool:
    keep = [model.index[p] for p in sorted(small)]
    lose = [model.index[p] for p in sorted(big - small)]
    # every sample's trial steps first (the gradients of all samples at once), then all
    # the trials projected and classified together (each row as on its own)
    g_keep = model.gradients(Q, keep) / w if keep else None
    g_lose = model.gradients(Q, lose) / w
    trials = []
    for r, q in enumerate(Q):
        a_keep = g_keep[r] if keep else np.zeros((0, 3))
        a_lose = g_lose[r]
        # directions (in u = W q) along the kept pairs' manifold: project the sphere
        if len(keep):
            basis = np.linalg.svd(a_keep)[2][np.linalg.matrix_rank(a_keep):]
            if not len(basis):
                continue
            cand = dirs[:, :len(basis)] @ basis if len(basis) < 3 else dirs
            cand = cand / np.maximum(np.linalg.norm(cand, axis=1, keepdims=True), 1e-300)
        else:
            cand = dirs
        margin = (cand @ a_lose.T).min(1)
        order = np.argsort(-margin)[:8]
        for i in order:
            if margin[i] <= 1e-9:
                break
            trials.append(q + MULTI_STEP * cand[i] / w)
    if not trials:
        return False
    q1 = model.project(small, np.array(trials), rowwise=True)
    target = np.array([lab in small for lab in model.labels])
    same = (model.active(q1) == target).all(1)
    return bool((same & (_separation(model, q1) >= -model.tol_overlap)).any())
