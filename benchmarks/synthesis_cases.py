"""The measured instances of benchmarks/bench_synthesis.py: the dual peg's max-min problems.

Imported by bench_synthesis.py (which pins the BLAS threads to one before numpy loads) and
by synthesis_online.py, its online section.
"""
from __future__ import annotations

import numpy as np

from compiler.synthesis.controls import discrete_control, row_vectors

TOL = 1e-9          # t > TOL: the max-min problem is feasible


def instances(an, task, rng, per_state=64):
    """{m: (G (N, m, 3), controls per instance index)} over the dual-peg net."""
    out = {}
    for marking in an.net.markings:
        S = an.space.samples.get(marking)
        if S is None or not len(S):
            continue
        for tr in an.net.place_enabled(marking):
            c = discrete_control(an.net, marking, tr)
            base = S[rng.integers(0, len(S), per_state)]
            jitter = rng.uniform(-1, 1, base.shape) * [2.0, 2.0, np.radians(2.0)]
            Q = np.concatenate([S, base + jitter])
            _, G = row_vectors(an.model, c, Q, task.lever)
            out.setdefault(len(c.rows), []).append((c, G))
    return out


def control_jobs(an):
    """[(control, state samples)] for every (marking, enabled transition) with samples."""
    return [(discrete_control(an.net, mk, tr), an.space.samples[mk]) for mk in an.net.markings
            if len(an.space.samples.get(mk, ())) for tr in an.net.place_enabled(mk)]
