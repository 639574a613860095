"""The time-to-event guard: disabling gains that cannot happen before the wanted event.

The disabling condition (18) excludes an unwanted gain to first order, whatever its
distance. Along the command, an unwanted contact whose distance closes no sooner than the
wanted one's cannot happen first: at the moment both would close, the contact geometry
(the corner rule of compiler/model/contact.py) decides. A sliding peg's bottom face nears
the hole's corner exactly as fast as the peg's corner does; its row would otherwise force
ever faster rotation. Such rows are set aside (not reported as dropped: they are not
relaxed, they are not at risk) and the problem re-solved, at most GUARD_PASSES times (the
rows set aside accumulate over the passes; see pipeline.py).

With q-dot = W^-1 u, d_k the segment distance of pair k (mm) and r_k = -grad d_k . q-dot its
closing rate, the time to contact is tau_k = d_k / r_k (inf when not closing); row k is set
aside when tau_k >= (1 - GUARD_SLACK) tau_0, tau_0 the wanted contact's (0 for a loss: a
loss happens at once, no gain at a distance comes first).
"""
from __future__ import annotations

import numpy as np

from compiler.synthesis.controls import w_inverse
from compiler.synthesis.tolerances import TINY

GUARD_SLACK = 0.05
GUARD_PASSES = 2


def not_first(model, control, Q, lever, u, seg=None):
    """(N, m) bool: disabling gain rows whose contact cannot close before the enabling one,
    along the commands u (N, 3) at Q (N, 3). seg: (dist (N, m), grad (N, m, 3)), the
    segment distances of every row's pair at Q when already computed (same values)."""
    rows = control.rows
    ne = control.n_enabling
    gains = [k for k, r in enumerate(rows) if k >= ne and r.delta > 0]
    out = np.zeros((len(Q), len(rows)), bool)
    if not gains:
        return out
    qdot = u * w_inverse(lever)
    if rows[0].delta < 0:        # a loss happens at once: no gain at a distance comes first
        tau0 = np.zeros(len(Q))
    else:
        # the wanted event begins with the first of its pairs to close (a multi-pair gain)
        d0, g0 = (model.segment_gradients(Q, which=[model.index[r.pair] for r in rows[:ne]])
                  if seg is None else (seg[0][:, :ne], seg[1][:, :ne]))
        rate0 = -np.einsum("nki,ni->nk", g0, qdot)
        tau0 = np.where(rate0 > 0, d0 / np.maximum(rate0, TINY), np.inf).min(axis=1)
    if seg is None:
        dk, gk = model.segment_gradients(Q, which=[model.index[rows[k].pair] for k in gains])
    else:
        dk, gk = seg[0][:, gains], seg[1][:, gains]
    rate = -np.einsum("nki,ni->nk", gk, qdot)
    tau = np.where(rate > 0, np.maximum(dk, 0.0) / np.maximum(rate, TINY), np.inf)
    late = (tau >= (1 - GUARD_SLACK) * tau0[:, None]) & np.isfinite(tau0)[:, None] & (dk > 0)
    late &= (np.linalg.norm(u, axis=-1) > 0)[:, None]
    out[:, gains] = late
    return out
