"""The posture step's solver, compiler.synthesis.posture.best_direction:
maximise c . u s.t. g_k . u >= d (k valid), ||u|| <= 1, against cvxpy + Clarabel."""
from __future__ import annotations

import numpy as np
import pytest

from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.posture import best_direction


def test_best_direction_toward_the_enabling_row_matches_clarabel():
    """c = g_0 (the enabling row), every disabling row at margin d = min(0.1, t*/2): the
    problem is feasible (u* satisfies it), its optimum is on the sphere."""
    cp = pytest.importorskip("cvxpy")
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(250):
        m = int(rng.integers(1, 7))
        G = rng.normal(size=(1, m, 3))
        G /= np.linalg.norm(G, axis=-1, keepdims=True)
        t, _ = maxmin_exact(G)
        if t[0] <= 1e-6:
            continue
        d = np.minimum(0.1, 0.5 * t)
        valid = np.ones((1, m), bool)
        valid[:, 0] = False                      # the objective row is not a constraint
        u = best_direction(G[:, 0], G, valid, d)
        # every disabling row keeps its margin d
        assert (G[0, 1:] @ u[0] >= d[0] - 1e-9).all()
        x = cp.Variable(3)
        cons = [cp.norm(x, 2) <= 1] + [G[0, k] @ x >= d[0] for k in range(1, m)]
        cp.Problem(cp.Maximize(G[0, 0] @ x), cons).solve(solver=cp.CLARABEL)
        ref = x.value / np.linalg.norm(x.value)
        # same objective to 1e-6 (Clarabel's default accuracy), ours never worse
        assert G[0, 0] @ u[0] >= G[0, 0] @ ref - 1e-6
        checked += 1
    assert checked > 150
