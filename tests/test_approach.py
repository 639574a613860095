"""The posture objective, the approach-speed cap and the contact-manifold projection."""
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.synthesis.approach import default_touch_speed, speed_cap
from compiler.model.contact import ContactModel
from compiler.synthesis.posture import best_direction
from compiler.task.load import load_task

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def dual():
    task = load_task(TASKS / "dual_peg.yaml")
    return task, ContactModel(task)


def test_closing_rate_equals_the_segment_gradient_along_the_command(dual):
    """Two ways: the direct point-velocity rate vs -grad(dist) . qdot (to 1e-9 mm/s)."""
    _, model = dual
    rng = np.random.default_rng(3)
    Q = rng.uniform([-80, -80, -0.1], [5, -15, 0.8], (3000, 3))
    V = rng.normal(size=(3000, 3))
    d1, g = model.segment_gradients(Q)
    d2, r2 = model.closing(Q, V)
    np.testing.assert_allclose(d2, d1, atol=1e-9)
    np.testing.assert_allclose(r2, -np.einsum("npi,ni->np", g, V), atol=1e-9)
    which = [5, 0, 70, 3]
    d3, r3 = model.closing(Q, V, which=which)
    np.testing.assert_allclose(d3, d1[:, which], atol=1e-9)
    np.testing.assert_allclose(r3, r2[:, which], atol=1e-9)


def test_closing_rate_matches_a_finite_difference_of_the_distance(dual):
    _, model = dual
    rng = np.random.default_rng(4)
    Q = rng.uniform([-80, -80, -0.1], [5, -15, 0.8], (400, 3))
    V = rng.normal(size=(400, 3))
    h = 1e-6
    d0, rate = model.closing(Q, V)
    d1, _ = model.closing(Q + h * V, V)
    fd = -(d1 - d0) / h
    ok = np.abs(fd - rate) < 1e-4 * (1 + np.abs(rate))
    assert ok.mean() > 0.99          # the kinks (a segment's end) are measure zero


def test_speed_cap_is_the_barrier_bound_of_the_closest_pair(dual):
    """V r <= touch + d / brake for every closing pair in front of its surface's line
    (the contact model's h of eq. (10), computed apart from the closing geometry), with
    equality for the binding one."""
    task, model = dual
    rng = np.random.default_rng(5)
    Q = rng.uniform([-80, -75, 0.0], [5, -40, 0.8], (200, 3))
    V = rng.normal(size=(200, 3))
    touch, brake = 100.0, 0.02
    cap = speed_cap(model, frozenset(), Q, V, touch, brake)
    d, r = model.closing(Q, V)
    front = model.h(Q) > -0.05
    bound = np.where((r > 1e-9) & front, (touch + np.maximum(d, 0) / brake) / r, np.inf)
    np.testing.assert_allclose(cap, bound.min(1), rtol=1e-12)
    assert np.all(cap > 0)


def _corner_a_at(point, alpha):
    """q putting the dual peg's corner a (60, 39) mm in the part's frame at `point` (mm,
    fixture frame) with the part at `alpha` (rad)."""
    c, s = np.cos(alpha), np.sin(alpha)
    ax, ay = 60.0, 39.0
    return np.array([point[0] - (c * ax - s * ay), point[1] - (s * ax + c * ay), alpha])


def test_a_vertex_behind_a_surfaces_line_is_not_approaching_it_beyond_its_end(dual):
    """Corner a sliding along surface 10 toward corner 2 is behind wall 13's line, and
    corner 2 behind a's side e: neither pair caps the slide (each could meet the other
    only at the corner, in front of its other surface). Corner 2 on the tip n, in front
    of n's line, still does, by the barrier bound; and a vertex in front of a line beyond
    its end (a above the hole, closing on corner 2) is capped as before."""
    task, model = dual
    touch, brake = task.touch_speed, task.brake_time
    slide = np.array([[-1.0, 0.0, 0.0]])
    for gap in (0.2, 1.0, 3.0, 8.0):               # mm from corner 2, a on surface 10
        q = _corner_a_at((gap, 0.0), np.radians(20.0))[None]
        for pair in ("a-13", "2-e"):
            assert speed_cap(model, frozenset({"a-10"}), q, slide, touch, brake,
                             pairs=[pair], force=False)[0] == np.inf
        d, r = model.closing(q, slide, which=[model.index["2-n"]])
        assert r[0, 0] > 0.3                       # 2 closes on the tip at ~sin 20 deg
        cap = speed_cap(model, frozenset({"a-10"}), q, slide, touch, brake,
                        pairs=["2-n"], force=False)[0]
        assert cap == pytest.approx((touch + d[0, 0] / brake) / r[0, 0], rel=1e-12)
    # in front of 13's line, above its top end, moving toward corner 2 (right and down)
    q = _corner_a_at((-1.0, -1.0), np.radians(20.0))[None]
    toward = np.array([[1.0, 1.0, 0.0]]) / np.sqrt(2.0)
    d, r = model.closing(q, toward, which=[model.index["a-13"]])
    assert d[0, 0] == pytest.approx(np.sqrt(2.0), rel=1e-9) and r[0, 0] == pytest.approx(1.0)
    cap = speed_cap(model, frozenset(), q, toward, touch, brake, pairs=["a-13"], force=False)
    assert cap[0] == pytest.approx(touch + np.sqrt(2.0) / brake, rel=1e-9)


def test_default_touch_speed_keeps_an_impact_at_half_the_damage_force():
    # 0.5 kg stopped within 1 ms from v: F = m v / 1 ms; half of 100 N at 100 mm/s
    assert default_touch_speed(100.0, 0.5) == pytest.approx(100.0)
    task = load_task(TASKS / "dual_peg.yaml")
    assert task.touch_speed == pytest.approx(100.0)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000))
def test_best_direction_matches_clarabel(seed):
    """maximise c.u s.t. G u >= d, |u| <= 1: the closed-form enumeration vs cvxpy + Clarabel.

    As in the posture objective (c = u* + a rotation, u* feasible, c . u* >= 0) the
    optimum is positive, so it lies on the sphere and the returned unit direction is it."""
    import cvxpy as cp
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 6))
    u0 = rng.normal(size=3)
    u0 /= np.linalg.norm(u0)
    G = rng.normal(size=(m, 3))
    G /= np.linalg.norm(G, axis=1, keepdims=True)
    G[G @ u0 < 0] *= -1                       # u0 strictly inside every half-space
    d = 0.5 * float((G @ u0).min())
    c = rng.normal(size=3)
    c = c if c @ u0 > 0 else -c
    u = best_direction(c[None], G[None], np.ones((1, m), bool), np.array([d]))[0]
    x = cp.Variable(3)
    cp.Problem(cp.Maximize(c @ x), [cp.norm(x, 2) <= 1, G @ x >= d]).solve(solver=cp.CLARABEL)
    assert np.all(G @ u >= d - 1e-9) and np.linalg.norm(u) == pytest.approx(1.0)
    assert c @ u >= c @ x.value - 1e-6 * (1 + np.linalg.norm(c))


def test_projection_puts_grid_nodes_on_the_contact_manifold(dual):
    """Every pair of the state has h = 0 after projection (1e-9 mm), near realizable samples."""
    from compiler.model.analysis import analyse
    task, model = dual
    an = analyse(task)
    rng = np.random.default_rng(6)
    for m, samples in an.space.samples.items():
        if not m or len(m) > 2:
            continue
        Q = samples[:20] + rng.normal(scale=[0.5, 0.5, 0.0], size=(min(20, len(samples)), 3))
        P = model.project(m, Q)
        h = model.evaluate(P, [model.index[p] for p in sorted(m)]).h
        assert np.abs(h).max() < 1e-9, sorted(m)
        np.testing.assert_array_equal(P[:, 2], Q[:, 2])     # alpha kept for 1-2 contacts
