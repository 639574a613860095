"""The progress-first direction (compiler/synthesis/progress.py) and the time-to-event guard."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compiler.synthesis.progress import progress_direction
from compiler.synthesis.solve import maxmin_exact


def test_progress_direction_matches_clarabel_on_random_instances():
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
        u, d = progress_direction(G, np.ones((1, m), bool), t)
        # every disabling row keeps its margin delta
        assert (G[0, 1:] @ u[0] >= d[0] - 1e-9).all()
        x = cp.Variable(3)
        cons = [cp.norm(x, 2) <= 1] + [G[0, k] @ x >= d[0] for k in range(1, m)]
        cp.Problem(cp.Maximize(G[0, 0] @ x), cons).solve(solver=cp.CLARABEL)
        ref = x.value / np.linalg.norm(x.value)
        # same objective to 1e-6 (Clarabel's default accuracy), ours never worse
        assert G[0, 0] @ u[0] >= G[0, 0] @ ref - 1e-6
        checked += 1
    assert checked > 150


def test_guard_sets_aside_the_bottom_face_of_a_sliding_peg():
    """{b-5} -> {b-5, 1-e} at Table 1's pose: sliding b toward corner 1 brings the bottom face
    f toward corner 1 exactly as fast; 1-f cannot close first, so the guard sets it aside."""
    from compiler.model.analysis import analyse
    from compiler.synthesis.controls import discrete_control
    from compiler.synthesis.solve import synthesize
    from compiler.task.load import load_task
    task = load_task(Path(__file__).resolve().parents[1] / "tasks" / "single_peg.yaml")
    an = analyse(task)
    src, dst = frozenset({"b-5"}), frozenset({"b-5", "1-e"})
    c = discrete_control(an.net, src, an.net.between(src, dst))
    q = np.array(task.initial_pose)
    plain = synthesize(an.model, c, q, task.lever, objective="maxmin", guard=False)
    guarded = synthesize(an.model, c, q, task.lever, objective="maxmin", guard=True)
    assert guarded.feasible and guarded.dropped == ()
    assert guarded.t > plain.t                 # the conservative row no longer binds
    i = [r.pair for r in guarded.control.rows].index("1-f")
    assert not np.any(guarded.G[i])            # set aside, not relaxed
