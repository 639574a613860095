"""Keeping the current contacts: eq. (12) instead of the loss rows of (19), plus a preload.

The disabling rows of (19) for *losing* a contact that should be kept ask for a large
margin a_k qdot << 0: pushing into the contact. A velocity-controlled robot behind a
compliant wrist cannot move into a rigid constraint; the push only winds up the wrist and
the contact force grows as long as the state lasts (past the damage limit at low speed).
With contacts="keep" (the default) deca imposes eq. (12), Gamma A qdot = 0, for every
contact the chosen transition keeps: the max-min is solved in the tangent space of those
constraints (rows projected onto it and renormalised), their loss rows are replaced by the
equality, and a small preload `press` (a fraction of the speed) is added along the inward
normals so the contacts are not lost to compliance. contacts="rows" is (17)-(20) as written.
"""
from __future__ import annotations

import numpy as np

from compiler.synthesis.controls import ENABLING, DiscreteControl, rows_and_segments, w_inverse
from compiler.synthesis.tolerances import INWARD_ZERO, PROJ_ZERO, RANK_SV, TINY

PRESS = 0.1


def keeping_contacts(control: DiscreteControl) -> DiscreteControl:
    """The control without the loss rows of the contacts the chosen transition keeps."""
    kept = kept_pairs(control)
    rows = tuple(r for r in control.rows
                 if not (r.kind != ENABLING and r.delta < 0 and r.pair in kept))
    return DiscreteControl(control.marking, control.chosen, control.B, rows)


def kept_pairs(control: DiscreteControl) -> tuple:
    """The pairs of the current marking that the chosen transition does not lose (all the
    pairs of a multi-pair loss are lost)."""
    lost = control.chosen.pairs if control.chosen.delta < 0 else frozenset()
    return tuple(sorted(p for p in control.marking if p not in lost))


# The kept contacts' unit normals n_k (rows a_k W^-1 normalised, u-space) span the normal
# space; with V an orthonormal basis of their row space (SVD, rank by RANK_SV),
#     P = I - V^T V          projects onto the tangent space {u : n_k . u = 0} (eq. 12),
#     inward = (I - P)(-sum_k n_k) / ||.||    points into every kept contact.
def tangent(model, control, Q, lever):
    """Projector onto the tangent space of the kept contacts in u-space (N, 3, 3) and the
    unit inward direction (N, 3) along their normals; (None, None) without kept contacts."""
    N = len(Q)
    kept = kept_pairs(control)
    if not kept:
        return None, None
    idx = [model.index[p] for p in kept]
    a = model.gradients(Q, which=idx) * w_inverse(lever)          # (N, k, 3): a W^-1
    n = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), TINY)
    _, sv, vt = np.linalg.svd(n, full_matrices=True)
    rank = (sv > RANK_SV).sum(-1)
    P = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    for r in range(1, 4):
        sel = rank == r
        if sel.any():
            V = vt[sel, :r, :]                                      # row space basis
            P[sel] -= np.einsum("nki,nkj->nij", V, V)
    inward = -n.sum(1)
    inward = np.einsum("nij,nj->ni", np.eye(3) - P, inward)        # normal part only
    norm = np.linalg.norm(inward, axis=-1, keepdims=True)
    inward = np.where(norm > INWARD_ZERO, inward / np.maximum(norm, TINY), 0.0)
    return P, inward


def keep_rows(model, control, Q, lever, orientation):
    """(kc, A, G, inward, P, seg): the control without the kept contacts' loss rows, its raw
    rows A (N, m, 3), its unit rows G projected onto the tangent space P and renormalised (a
    row with no tangent component is a zero row), the inward preload direction, and the
    rows' segment distances (controls.rows_and_segments)."""
    kc = keeping_contacts(control)
    A, G, seg = rows_and_segments(model, kc, Q, lever, orientation=orientation)
    P, inward = tangent(model, control, Q, lever)
    if P is not None:
        G = np.einsum("nij,nmj->nmi", P, G)
        norm = np.linalg.norm(G, axis=-1, keepdims=True)
        G = np.where(norm > PROJ_ZERO, G / np.maximum(norm, TINY), 0.0)
    return kc, A, G, inward, P, seg


# The preload: v = u + press * inward (only where a command exists), rescaled to unit
# length; the margin scales with it (t / ||v||), the commanded direction stays a unit u.
def add_press(u, t, inward, press):
    """(u, t) with the preload added; unchanged without kept contacts or with press <= 0."""
    if inward is None or press <= 0:
        return u, t
    on = np.linalg.norm(u, axis=-1) > 0
    v = u + press * inward * on[:, None]
    norm = np.linalg.norm(v, axis=-1)
    scale = np.where(norm > 0, 1.0 / np.maximum(norm, TINY), 0.0)
    return v * scale[:, None], t * np.where(on, scale, 1.0)
