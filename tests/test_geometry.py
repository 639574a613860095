"""Planar geometry: convex decomposition, SAT separation, self-intersection."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.model import geometry
from compiler.task.load import load_task

TASKS = Path(__file__).parent.parent / "tasks"


def star_polygon(radii):
    """A simple CCW polygon: vertex k at angle 2 pi k / n, radius radii[k] (star-shaped)."""
    n = len(radii)
    ang = 2 * math.pi * np.arange(n) / n
    return np.column_stack([np.cos(ang), np.sin(ang)]) * np.asarray(radii)[:, None]


def convex_polygon(angles, scale, centre):
    """Points on an ellipse at sorted distinct angles: a convex CCW polygon."""
    a = np.sort(np.asarray(angles))
    return np.column_stack([scale[0] * np.cos(a), scale[1] * np.sin(a)]) + np.asarray(centre)


def inside(pts, p) -> bool:
    """Winding-number point-in-polygon test (brute force, for checking)."""
    wn = 0
    for i in range(len(pts)):
        a, b = pts[i], pts[(i + 1) % len(pts)]
        cross = (b[0] - a[0]) * (p[1] - a[1]) - (p[0] - a[0]) * (b[1] - a[1])
        if a[1] <= p[1] < b[1] and cross > 0:
            wn += 1
        elif b[1] <= p[1] < a[1] and cross < 0:
            wn -= 1
    return wn != 0


def check_decomposition(pts, rng):
    pieces = geometry.convex_decomposition(pts)
    area = geometry.signed_area(pts)
    total = 0.0
    for idx in pieces:
        piece = pts[idx]
        assert len(set(idx)) == len(idx) >= 3
        # convex: every turn left or straight (cross >= -1e-12 in the polygon's units^2)
        e1 = piece - np.roll(piece, 1, 0)
        e2 = np.roll(piece, -1, 0) - piece
        assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] >= -1e-12)
        total += geometry.signed_area(piece)
    assert total == pytest.approx(area, rel=1e-9)
    lo, hi = pts.min(0), pts.max(0)
    for p in lo + (hi - lo) * rng.random((200, 2)):
        if inside(pts, p):
            assert any(inside(pts[idx], p) or _on_boundary(pts[idx], p) for idx in pieces)
    return pieces


def _on_boundary(piece, p, tol=1e-9):
    for i in range(len(piece)):
        a, b = piece[i], piece[(i + 1) % len(piece)]
        ab, ap = b - a, p - a
        t = np.clip(ap @ ab / (ab @ ab), 0, 1)
        if np.linalg.norm(ap - t * ab) < tol:
            return True
    return False


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.2, 2.0), min_size=3, max_size=14), st.integers(0, 2**31))
def test_convex_decomposition_of_star_polygons(radii, seed):
    check_decomposition(star_polygon(radii), np.random.default_rng(seed))


@pytest.mark.parametrize("name", ["single_peg", "dual_peg"])
def test_convex_decomposition_of_task_bodies(name):
    task = load_task(TASKS / f"{name}.yaml")
    rng = np.random.default_rng(1)
    for body in (task.workpiece, task.fixture):
        for poly in body.polygons:
            pieces = check_decomposition(np.array(poly.vertices), rng)
            assert len(pieces) <= 8       # Hertel-Mehlhorn: at most 4x the optimum (2-4 here)
    # the single peg is a rectangle: one piece; the hole fixture is not convex
    if name == "single_peg":
        assert len(geometry.convex_decomposition(np.array(task.workpiece.polygons[0].vertices))) == 1


def test_convex_polygon_is_one_piece():
    square = np.array([[0, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]], float)  # collinear vertex
    assert geometry.convex_decomposition(square) == [[0, 1, 2, 3, 4]]


def _seg_dist(p, a, b):
    ab = b - a
    t = np.clip((p - a) @ ab / (ab @ ab), 0, 1)
    return float(np.linalg.norm(p - a - t * ab))


def _intersect(P, Q) -> bool:
    if any(inside(Q, p) for p in P) or any(inside(P, q) for q in Q):
        return True
    for i in range(len(P)):
        for j in range(len(Q)):
            if geometry._segments_intersect(P[i], P[(i + 1) % len(P)], Q[j], Q[(j + 1) % len(Q)]):
                return True
    return False


def _distance(P, Q) -> float:
    d = [_seg_dist(p, Q[j], Q[(j + 1) % len(Q)]) for p in P for j in range(len(Q))]
    d += [_seg_dist(q, P[i], P[(i + 1) % len(P)]) for q in Q for i in range(len(P))]
    return min(d)


def _min_overlap(P, Q, n=20000) -> float:
    """Smallest overlap of the projections over n directions (>= the penetration depth)."""
    th = np.linspace(0, np.pi, n, endpoint=False)
    u = np.column_stack([np.cos(th), np.sin(th)])
    pp, qq = P @ u.T, Q @ u.T
    return float(np.min(np.minimum(pp.max(0) - qq.min(0), qq.max(0) - pp.min(0))))


# 2 pi excluded: with 0 it would be one vertex twice, an edge of zero length (no normal)
angles = st.lists(st.floats(0, 2 * math.pi, exclude_max=True), min_size=3, max_size=8,
                  unique_by=lambda a: round(a, 2))


@settings(max_examples=80, deadline=None)
@given(angles, angles, st.tuples(st.floats(0.3, 2), st.floats(0.3, 2)),
       st.tuples(st.floats(0.3, 2), st.floats(0.3, 2)),
       st.tuples(st.floats(-4, 4), st.floats(-4, 4)), st.floats(-math.pi, math.pi))
def test_separation_against_brute_force(a1, a2, s1, s2, centre, alpha):
    P = convex_polygon(a1, s1, (0, 0))          # workpiece piece, frame b
    Q = convex_polygon(a2, s2, centre)          # fixture piece, frame a
    if min(abs(geometry.signed_area(P)), abs(geometry.signed_area(Q))) < 1e-3:
        return                                   # degenerate sliver
    q = np.array([[0.3, -0.2, alpha]])
    Pw = geometry.transform(P, q)[0]
    sep = float(geometry.separation([P], [Q], q)[0])
    if sep > 1e-9:
        assert not _intersect(Pw, Q)
        # the largest gap along an edge normal never exceeds the true distance
        assert sep <= _distance(Pw, Q) + 1e-9
    elif sep < -1e-9:
        assert _intersect(Pw, Q)
        # SAT in 2-D: the deepest overlap is along an edge normal, so the minimum over all
        # directions (sampled: error <= ~size * pi / 20000 ~ 1e-3) equals -sep
        m = _min_overlap(Pw, Q)
        assert -sep <= m + 1e-9
        assert m - (-sep) < 2e-3


def test_separation_of_touching_squares_is_zero():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    q = np.array([[1.0, 0.0, 0.0], [1.5, 0.0, 0.0], [0.75, 0.0, 0.0]])
    assert np.allclose(geometry.separation([sq], [sq], q), [0.0, 0.5, -0.25], atol=1e-12)


def test_self_intersection():
    bowtie = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float)
    assert geometry.self_intersection(bowtie) is not None
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert geometry.self_intersection(square) is None
    # a vertex touching a non-adjacent edge is not simple either
    touching = np.array([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]], float)
    assert geometry.self_intersection(touching) is not None


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.2, 2.0), min_size=3, max_size=12))
def test_star_polygons_are_simple(radii):
    assert geometry.self_intersection(star_polygon(radii)) is None
    assert geometry.signed_area(star_polygon(radii)) > 0


def test_outward_normals_and_convex_flags():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert np.allclose(geometry.outward_normals(square), [[0, -1], [1, 0], [0, 1], [-1, 0]])
    notch = np.array([[0, 0], [3, 0], [3, 2], [2, 2], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    assert geometry.convex_flags(notch).tolist() == [True, True, True, True, False, False,
                                                     True, True]
