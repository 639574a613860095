"""The approach cap's wedge rule (compiler/synthesis/approach.py _wedge_cap): a landing that
closes a two-point wedge with the one kept contact stops its contact point whole, so the
point's full speed, not its normal closing rate, is held to touch_speed + d / brake_time.

Checked on the dual peg's own wedge: leg 1 in hole 1 with side e on corner 2, corner b
sliding down wall 12 (the planned landing {2-e} -> {2-e, b-12}).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from compiler.model.contact import closing_rate
from compiler.synthesis.approach import speed_cap
from compiler.synthesis.scalar_cap import cap_one
from compiler.synthesis.scalar_geometry import geometry
from compiler.synthesis.wedge import _null_vector, contact_rows, static_wedge
from compiler.synthesis.wedge_scalar import static_wedge_one

ROOT = Path(__file__).resolve().parents[1]
WALL_12 = -23.6            # mm: hole 1's left wall (tasks/dual_peg.yaml, x of vertices 3, 4)
GAP = 0.05                 # mm: b this far off the wall, as traced before its landing


@pytest.fixture(scope="module")
def dual():
    from compiler.model.contact import ContactModel
    from compiler.task.load import load_task
    return ContactModel(load_task(ROOT / "tasks" / "dual_peg.yaml"))


def _pose(model, depth):
    """(x, y, alpha): e on corner 2 and corner b GAP off wall 12, `depth` mm below the top
    (alpha by bisection on 2-e's distance)."""
    vb = model.w_v[model.index["b-12"]]
    k = model.index["2-e"]

    def pose(al):
        c, s = math.cos(al), math.sin(al)
        return (WALL_12 + GAP - (c * vb[0] - s * vb[1]), depth - (s * vb[0] + c * vb[1]), al)

    def gap(al):
        return float(model.closing_geometry(np.array([pose(al)]), which=[k]).dist[0, 0])

    lo, hi = math.radians(0.5), math.radians(30.0)
    assert gap(lo) * gap(hi) < 0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(lo) * gap(mid) > 0 else (lo, mid)
    return pose(0.5 * (lo + hi))


def _cone_wedge(model, q, mu):
    """Whitney's test by angles, independent of the rows: the line between the two contact
    points lies inside both friction cones (inward normals)."""
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    vb = model.w_v[model.index["b-12"]]
    pb = np.array([x + c * vb[0] - s * vb[1], y + s * vb[0] + c * vb[1]])
    p2 = np.array([0.0, 0.0])                       # corner 2
    n_b = np.array([1.0, 0.0])                      # wall 12 pushes b to the right
    side = np.array([c, s])                         # side e's outward normal: +x in frame b
    n_2 = -side                                     # corner 2 pushes e inward (left)
    half = math.atan(mu)
    line = (p2 - pb) / np.linalg.norm(p2 - pb)
    angle = lambda a, b: math.acos(max(-1.0, min(1.0, float(a @ b))))
    return angle(line, n_b) <= half and angle(-line, n_2) <= half


@pytest.mark.parametrize("depth, wedged", [(0.5, True), (1.0, True), (2.0, True),
                                           (2.6, True), (4.0, False), (6.0, False),
                                           (10.0, False)])
def test_the_wedge_zone_is_the_friction_cones(dual, depth, wedged):
    q = _pose(dual, depth)
    g = dual.closing_geometry(np.array([q]), which=[dual.index["2-e"], dual.index["b-12"]])
    A, T = (np.swapaxes(r, 0, 1) for r in contact_rows(g))
    mu = dual.task.friction
    assert bool(static_wedge(A, T, mu)[0]) is wedged
    assert _cone_wedge(dual, q, mu) is wedged


@pytest.mark.parametrize("depth", [0.5, 1.0, 2.0, 2.6, 4.0, 6.0, 10.0])
@pytest.mark.parametrize("qd", [(-0.05, 1.0, 0.0), (-0.2, 1.0, -0.004)])
def test_a_wedging_landing_holds_the_points_full_speed(dual, depth, qd):
    """In the wedge zone cap x |v_b| = touch + d / T (the point's speed, computed from the
    rigid-body kinematics here); outside it cap x r_b = touch + d / T (the normal's). The
    scalar cap (online controllers, regain) is the batch cap to 1e-12."""
    task, k = dual.task, dual.index["b-12"]
    q = np.array(_pose(dual, depth))
    u = np.array(qd) / math.hypot(qd[0], qd[1], task.lever * qd[2])
    marking = frozenset({"2-e"})
    cap = float(speed_cap(dual, marking, q[None], u[None], task.touch_speed, task.brake_time,
                          pairs=["b-12"])[0])
    g = dual.closing_geometry(q[None], which=[k])
    dist, rate = float(g.dist[0, 0]), float(closing_rate(g, u[None])[0, 0])
    assert 0.0 < dist < 0.1 and rate > 0.0
    c, s = math.cos(q[2]), math.sin(q[2])
    v = dual.w_v[k]
    point = math.hypot(u[0] - u[2] * (s * v[0] + c * v[1]), u[1] + u[2] * (c * v[0] - s * v[1]))
    bound = task.touch_speed + dist / task.brake_time
    G = dual.closing_geometry(q[None], which=[dual.index["2-e"], k])
    A, T = (np.swapaxes(r, 0, 1) for r in contact_rows(G))
    if static_wedge(A, T, task.friction)[0]:
        assert cap * point == pytest.approx(bound, rel=1e-9)
        assert point > 5.0 * rate          # the rule binds: a grazing landing
    else:
        assert cap * rate == pytest.approx(bound, rel=1e-9)
    one = cap_one(geometry(dual), marking, tuple(q), tuple(u), task.touch_speed,
                  task.brake_time, pairs=["b-12"])
    assert one == pytest.approx(cap, rel=1e-12)


_rows = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)


@settings(max_examples=300, deadline=None)
@given(a0=_rows, a1=_rows, t0=_rows, t1=_rows, mu=st.floats(0.0, 1.0))
def test_the_scalar_wedge_test_is_the_batch_test(a0, a1, t0, t1, mu):
    A, T = np.array([[a0, a1]]), np.array([[t0, t1]])
    null = _null_vector(np.stack([A[:, 0], A[:, 1], T[:, 0], T[:, 1]], -1))[0]
    scale = np.abs(null).max()
    assume(scale > 1e-6)
    null = null * (1.0 if null[0] >= 0 else -1.0)
    margins = [null[0], null[1], mu * null[0] - abs(null[2]), mu * null[1] - abs(null[3])]
    assume(min(abs(m) for m in margins) > 1e-9 * scale)     # not on the cone's boundary
    assert static_wedge_one((tuple(a0), tuple(a1)), (tuple(t0), tuple(t1)), mu) is bool(
        static_wedge(A, T, mu)[0])


@pytest.fixture(scope="module")
def dual_brake_20(compiled_with_brake_time):
    """The dual peg compiled at its 32^3 grid with brake_time 20 ms (the rule's scenario)."""
    return compiled_with_brake_time("dual_peg", 32, 0.02)


def _online_runs(table, seeds):
    from runtime.run import LatencyConfig, MonitorConfig, RunConfig, run_insertion
    out = []
    for seed in seeds:
        cfg = RunConfig(speed=1500.0, seed=seed, controller="online-exact",
                        monitor=MonitorConfig(kind="contact"), latency=LatencyConfig(fixed=2e-5),
                        record=False)
        out.append(run_insertion(table, cfg))
    return out


def test_the_wedge_rule_keeps_a_short_brake_time_safe(dual_brake_20, monkeypatch):
    """online-exact (the exact cap at every decision), 150 cm/s, brake_time 20 ms, seeds
    1-6. Measured: with the rule 6 of 6 inserted (seeds 0-14: 15 of 15) before the first
    approach's brake (efcad88), 4 of 6 since (seeds 3 and 5 meet b's landing on wall 12 at
    103-105 N on the brake's path: online-exact has no cell margin there); with the rule
    patched out every one is damaged at 103-129 N as b lands on wall 12 in the wedge."""
    import compiler.synthesis.scalar_cap as scalar_cap
    seeds = range(1, 7)
    with_rule = _online_runs(dual_brake_20, seeds)
    assert sum(r.success for r in with_rule) >= 4, [(r.cause, r.peak_force_n)
                                                    for r in with_rule]
    monkeypatch.setattr(scalar_cap, "_wedge_cap_one", lambda geom, k, q, hits, cap, *a: cap)
    without = _online_runs(dual_brake_20, seeds)
    damaged = [r for r in without if r.cause == "damage"]
    assert len(damaged) >= 5, [(r.cause, r.peak_force_n) for r in without]
