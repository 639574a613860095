"""The contact model: h(q) of eq. (6), a_i(q) of eq. (10), A and Gamma of (11)-(12).

Internal units: mm, rad. Tolerances are stated at each assertion.
"""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from compiler.model.contact import ContactModel
from compiler.model.geometry import rotation
from compiler.task.records import Body, Polygon
from compiler.model.states import enumerate_states
from compiler.task.load import load_task

TASKS = Path(__file__).parent.parent / "tasks"
SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module", params=["single_peg", "dual_peg"])
def scene(request):
    """(task, model, contact configurations): one sample q of every realizable marking."""
    task = load_task(TASKS / f"{request.param}.yaml")
    model = ContactModel(task)
    space = enumerate_states(model, n_alpha=41, max_samples=4)
    contacts = np.array([s[len(s) // 2] for m, s in space.samples.items() if m])
    return task, model, contacts


def q_in_region(task):
    (xlo, xhi), (ylo, yhi), (alo, ahi) = task.region
    return st.tuples(st.floats(xlo, xhi), st.floats(ylo, yhi), st.floats(alo, ahi))


def test_gradients_match_central_differences(scene):
    """a_i = dh_i/dq for every pair, at random q in the region (hypothesis)."""
    task, model, _ = scene

    @SETTINGS
    @given(q_in_region(task))
    def check(q):
        q = np.array(q)
        a = model.gradients(q[None])[0]                      # (P, 3)
        eps = 1e-5                                           # mm and rad
        fd = np.empty_like(a)
        for k in range(3):
            dq = np.zeros(3)
            dq[k] = eps
            fd[:, k] = (model.h((q + dq)[None])[0] - model.h((q - dq)[None])[0]) / (2 * eps)
        # truncation ~ eps^2 * 200 mm, round-off ~ 1e-16 * 200 mm / eps: both << 1e-6
        assert_allclose(a, fd, rtol=1e-7, atol=1e-6)

    check()


def moved_task(task, tx, ty, theta):
    """The same scene seen from a frame moved by g = (tx, ty, theta): fixture polygons
    transformed by g; a workpiece pose q becomes g o q."""
    R = rotation(theta)
    polys = []
    for poly in task.fixture.polygons:
        pts = np.array(poly.vertices) @ R.T + np.array([tx, ty])
        polys.append(Polygon(tuple(map(tuple, pts.tolist())), poly.vertex_labels,
                             poly.surface_labels))
    return replace(task, fixture=Body(task.fixture.name, tuple(polys)))


def compose(g, q):
    tx, ty, theta = g
    q = np.atleast_2d(q)
    p = q[:, :2] @ rotation(theta).T + np.array([tx, ty])
    return np.column_stack([p, q[:, 2] + theta])


@SETTINGS
@given(tx=st.floats(-500, 500), ty=st.floats(-500, 500), theta=st.floats(-math.pi, math.pi),
       qs=st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1)),
                   min_size=1, max_size=4))
def test_rigid_motion_of_the_whole_scene(scene, tx, ty, theta, qs):
    """h, the active set and the separation do not depend on where the scene stands."""
    task, model, contacts = scene
    lo = np.array([r[0] for r in task.region])
    hi = np.array([r[1] for r in task.region])
    q = np.concatenate([contacts, lo + (hi - lo) * np.array(qs)])
    g = (tx, ty, theta)
    moved = ContactModel(moved_task(task, *g))
    assert moved.labels == model.labels
    q2 = compose(g, q)
    # coordinates up to ~700 mm: round-off in h stays below 1e-9 mm
    assert_allclose(moved.h(q2), model.h(q), atol=1e-9, rtol=0)
    assert_allclose(moved.gradients(q2)[..., :2] @ rotation(theta),
                    model.gradients(q)[..., :2], atol=1e-9)
    assert_allclose(moved.separation(q2), model.separation(q), atol=1e-9, rtol=0)
    assert np.array_equal(moved.active(q2), model.active(q))
    for k in range(len(contacts)):
        assert moved.marking_at(q2[k]) == model.marking_at(q[k])


def test_constraint_matrix_and_gamma(scene):
    """A (11) stacks a_i of the places; Gamma A qdot = 0 (12) keeps the active contacts."""
    task, model, contacts = scene
    places = model.labels
    for q in contacts:
        A = model.constraint_matrix(q, places)
        assert A.shape == (len(places), 3)
        assert_allclose(A, model.gradients(q[None])[0], atol=0)
        marking = model.marking_at(q)
        G = model.gamma(marking, places)
        assert_allclose(np.diag(G), [1.0 if p in marking else 0.0 for p in places])
        assert_allclose(G @ G, G)
        # any qdot in the null space of Gamma A moves along the active constraints:
        # h of the active pairs changes only at second order
        _, sv, vt = np.linalg.svd(G @ A)
        rank = int((sv > 1e-9).sum())
        idx = [model.index[p] for p in sorted(marking)]
        for qdot in vt[rank:]:
            qdot = qdot / np.linalg.norm(qdot)
            for s in (1e-3, -1e-3):
                h = model.h((q + s * qdot)[None], idx)[0]
                assert np.all(np.abs(h) < 1e-3), (marking, h)   # O(s^2 * 200 mm)
    sub = ["b-5", "1-e"] if task.name == "single_peg" else ["a-10", "2-e"]
    A = model.constraint_matrix(contacts[0], sub)
    assert_allclose(A, model.gradients(contacts[0][None], [model.index[p] for p in sub])[0])


def test_hand_computed_single_peg_at_table_1():
    """Table 1's configuration x = y = 2.0 cm, alpha = 10 deg: b rests on surface 5."""
    task = load_task(TASKS / "single_peg.yaml")
    model = ContactModel(task)
    q = np.array([[20.0, 20.0, math.radians(10.0)]])             # mm, mm, rad
    h = dict(zip(model.labels, model.h(q)[0]))
    a = dict(zip(model.labels, model.gradients(q)[0]))
    ca, sa = math.cos(math.radians(10)), math.sin(math.radians(10))
    r1, r2 = 10.0, 15.0                                          # mm
    # top surface at y = 20 + 10 sin + 30 cos (mm), rounded to 1e-7 cm in the file
    assert abs(h["b-5"]) < 1e-6                                  # mm
    # c lies 2 r1 from b along x_b: it is 2 r1 sin(alpha) higher (y down), above surface 5
    assert h["c-5"] == pytest.approx(2 * r1 * sa, abs=1e-6)
    # surface 5's outward normal points up, n = (0, -1) with y down:
    # a = [n_x, n_y, (J R b) . n] with (J R b) . n = -(R b)_x = -(r1 cos - 2 r2 sin)
    assert_allclose(a["b-5"], [0.0, -1.0, -(r1 * ca - 2 * r2 * sa)], atol=1e-12)
    # fixture corner 1 = (20, 51.28...) mm against the peg's right side e (normal R x_b)
    w = np.array([20.0, 51.2807144])
    p = np.array([20.0, 20.0])
    m = np.array([ca, sa])
    d = np.array([ca * 10.0, sa * 10.0])                         # R (r1, 0)
    assert h["1-e"] == pytest.approx(float((w - p - d) @ m), abs=1e-9)
    assert_allclose(a["1-e"], [-ca, -sa, float((w - p) @ np.array([-sa, ca]))], atol=1e-9)
    assert model.marking_at(q[0]) == frozenset({"b-5"})
