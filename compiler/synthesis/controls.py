"""Discrete controls (§3, eqs. (17)-(19)) and the inequality rows they put on the velocity.

For the current marking gamma and a chosen next transition t_i (place-enabled in gamma):

  B:           b_i = 1 for the chosen transition, b_j = 0 for every other transition
               (net.controls); only the place-enabled ones put a row on q-dot.
  enabling:    Delta gamma_i a_i q-dot <  0                      (17)
  disabling:   Delta gamma_j a_j q-dot >= 0   for every other place-enabled j   (18), (19)

a_k = dh_k/dq (eq. 10) of the pair the transition gains or loses, evaluated at q.

In u-space, u = W q-dot with W = diag(1, 1, l) (so that ||u||^2 = x'^2 + y'^2 + (l alpha')^2
is eq. (21)), a q-dot = (a W^-1) u, and every row becomes "g_k . u >= t" with

  enabling:    g = -Delta gamma_i a_i W^-1 / ||a_i W^-1||
  disabling:   g = +Delta gamma_j a_j W^-1 / ||a_j W^-1||

normalised, because the max-min of (20) measures the *distance* of the command to each
hyperplane, and the distance of a unit u to {v : g.v = 0} is g.u when ||g|| = 1.
A row whose a W^-1 vanishes (no first-order effect of q-dot on that pair) cannot be
normalised; its g is returned as zeros and the solver treats it as degenerate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compiler.model.petri import PetriNet, Transition
from compiler.model.states import natural_key

ENABLING = "enabling"
DISABLING = "disabling"

# ||a W^-1|| at or below this (in units of 1, a is dimensionless in x and y) is a zero row.
ZERO_ROW = 1e-12


@dataclass(frozen=True)
class ControlRow:
    """One inequality of (17)-(19): a transition, the pair it changes, and its role."""

    transition: str      # transition name, e.g. "t40"
    pair: str            # the contact pair it gains or loses, e.g. "1-e"
    delta: int           # Delta gamma: +1 gain, -1 loss (eqs. (14), (16))
    kind: str            # ENABLING (17, the chosen one) or DISABLING (18, 19)
    target: frozenset    # the marking the transition leads to

    @property
    def sign(self) -> int:
        """s_k in g_k = s_k a_k W^-1: -Delta gamma for enabling, +Delta gamma for disabling."""
        return -self.delta if self.kind == ENABLING else self.delta


@dataclass(frozen=True)
class DiscreteControl:
    """The discrete control of one decision: marking, chosen transition, B and its rows."""

    marking: frozenset   # current contact state gamma
    chosen: Transition   # the transition to fire next (b = 1)
    B: np.ndarray        # (T,) int8, one entry per transition of the net, in net order
    rows: tuple          # (ControlRow, ...): the enabling rows (rows[0] the chosen
                         #   transition's `pair`; one per pair of a multi-pair event), then
                         #   one disabling row per other place-enabled transition

    @property
    def n_enabling(self) -> int:
        """The enabling rows: one per pair of the chosen transition, first in `rows`
        (a multi-pair event gains or loses all of its pairs, each row must hold)."""
        return len(self.chosen.pairs)

    @property
    def disabling(self) -> tuple:
        return self.rows[self.n_enabling:]

    def row(self, transition: str) -> ControlRow:
        for r in self.rows:
            if r.transition == transition:
                return r
        raise KeyError(transition)


def discrete_control(net: PetriNet, marking, chosen: Transition) -> DiscreteControl:
    """B and the labelled inequality rows for firing `chosen` next from `marking`."""
    marking = frozenset(marking)
    enabled = net.place_enabled(marking)
    if chosen not in enabled:
        names = ", ".join(t.name for t in enabled) or "none"
        raise ValueError(f"{chosen.name} is not place-enabled in this marking "
                         f"(place-enabled: {names})")
    B = net.controls(marking, chosen)
    rows = [ControlRow(chosen.name, p, chosen.delta, ENABLING, chosen.target)
            for p in (chosen.pair, *sorted(chosen.pairs - {chosen.pair}, key=natural_key))]
    for t in enabled:
        if t == chosen:
            continue
        # A multi-pair event: the pairs the chosen transition does not change itself. The
        # row of one of them is sufficient to disable it (the event needs all its pairs);
        # none left means the event is part of the chosen one (a flush edge's loss of one
        # end while the chosen transition loses both), which the enabling rows make happen.
        rest = t.pairs - chosen.pairs
        if not rest:
            continue
        pair = t.pair if t.pair in rest else min(rest, key=natural_key)
        rows.append(ControlRow(t.name, pair, t.delta, DISABLING, t.target))
    return DiscreteControl(marking, chosen, B, tuple(rows))


def w_inverse(lever: float) -> np.ndarray:
    """diag(W^-1) = (1, 1, 1/l), l in mm: maps u (mm/s) back to q-dot (mm/s, rad/s)."""
    if not lever > 0:
        raise ValueError(f"the lever l of eq. (21) must be positive, got {lever}")
    return np.array([1.0, 1.0, 1.0 / lever])


def normalise_rows(A, signs, lever):
    """g_k = s_k a_k W^-1 / ||a_k W^-1|| for raw rows A (..., m, 3); zero rows stay zero."""
    A = np.asarray(A, float)
    Gu = A * w_inverse(lever) * np.asarray(signs, float)[:, None]
    norm = np.linalg.norm(Gu, axis=-1, keepdims=True)
    return np.divide(Gu, norm, out=np.zeros_like(Gu), where=norm > ZERO_ROW)


def row_vectors(model, control: DiscreteControl, Q, lever, *, orientation="segment"):
    """(A, G): see rows_and_segments."""
    A, G, _ = rows_and_segments(model, control, Q, lever, orientation=orientation)
    return A, G


def rows_and_segments(model, control: DiscreteControl, Q, lever, *, orientation="segment"):
    """Raw and normalised rows at configurations Q (N, 3) in mm, rad; lever l in mm.

    Returns (A, G, seg). A, G (N, m, 3): A[n, k] = a_k(q_n) (dimensionless in x and y,
    mm/rad in alpha), G[n, k] the unit row in u-space; the requirement is G[n, k] . u >= t.

    orientation "segment" (the default, used by the compiler and the runtime) uses, for
    pairs not in the current marking, the gradient of the vertex's distance to the surface
    *segment* (ContactModel.segment_gradients): a_k itself while the vertex projects inside
    the segment, the gradient of the distance to the nearest end beyond it.
    orientation "paper" is eq. (17)-(19) on h as printed, a_k = dh_k/dq for every row: for
    the paper-example checks only (tests/test_paper_example.py, paper_rows.py). It assumes,
    as eq. (13) says, that a pair not yet in contact has h > 0; a pair whose vertex lies
    behind the surface's line, beyond the end of the surface segment, has h < 0 without
    overlap -- that is how a corner-on-corner contact such as {b-5, 1-e} is approached (at
    Table 1's pose h(1-e) = -4.57 mm) -- and there (17) points the wrong way.

    seg: with "segment" rows, ContactModel.segment_gradients of the rows' pairs not in the
    marking, (dist (N, m), grad (N, m, 3)), NaN in the columns of pairs in the marking (the
    guard reuses it for the gains, all apart); None otherwise. Each pair is evaluated once:
    a_k for the pairs in the marking, the segment gradient for the others.
    """
    Q = np.atleast_2d(np.asarray(Q, float))
    idx = [model.index[r.pair] for r in control.rows]
    signs = np.array([r.sign for r in control.rows], float)
    if orientation not in ("segment", "paper"):
        raise ValueError(f"unknown orientation {orientation!r} (use 'segment' or 'paper')")
    apart = np.array([orientation == "segment" and r.pair not in control.marking
                      for r in control.rows], bool)
    if not apart.any():
        A = model.evaluate(Q, which=idx)["a"]
        return A, normalise_rows(A, signs, lever), None
    N, m = len(Q), len(idx)
    A = np.empty((N, m, 3))
    inside = np.flatnonzero(~apart)
    if len(inside):
        A[:, inside] = model.evaluate(Q, which=[idx[k] for k in inside])["a"]
    out = np.flatnonzero(apart)
    dist, grad = model.segment_gradients(Q, which=[idx[k] for k in out])
    A[:, out] = grad
    seg = (np.full((N, m), np.nan), np.full((N, m, 3), np.nan))
    seg[0][:, out], seg[1][:, out] = dist, grad
    return A, normalise_rows(A, signs, lever), seg
