"""The calibration error's map (runtime/calibration.py): compose / invert, rotate, the seeded
draw of per-trial errors, and the loop's CalibrationFrame between the world and the robot."""
from __future__ import annotations

from dataclasses import replace
from math import cos, hypot, radians, sin

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.calibration import CalibrationFrame, compose, draw_errors, invert, rotate
from runtime.world import Sensed

TOL = 1e-9                  # mm and rad: a round trip's rounding error
MM, DEG = 10.0, radians(5.0)
errors = st.tuples(st.floats(-MM, MM), st.floats(-MM, MM), st.floats(-DEG, DEG))
configs = st.tuples(st.floats(-200.0, 200.0), st.floats(-200.0, 200.0),
                    st.floats(-np.pi, np.pi))
vectors = st.tuples(*(st.floats(-1e3, 1e3) for _ in range(3)))
angles = st.floats(-np.pi, np.pi)
boxes = st.tuples(st.floats(0.0, 10.0), st.floats(0.0, 10.0), st.floats(0.0, DEG))
seeds = st.integers(0, 2 ** 32 - 1)


@settings(max_examples=200, deadline=None)
@given(errors, configs)
def test_invert_undoes_compose(e, q):
    """invert(e, compose(e, q)) == q and compose(e, invert(e, q)) == q, within 1e-9 mm/rad,
    for |ex|, |ey| <= 10 mm, |ea| <= 5 deg and q in a +-200 mm box."""
    assert invert(e, compose(e, q)) == pytest.approx(q, abs=TOL)
    assert compose(e, invert(e, q)) == pytest.approx(q, abs=TOL)


@settings(max_examples=100, deadline=None)
@given(errors, configs)
def test_compose_is_the_stated_map(e, q):
    """p_bel = R(ea) p + (ex, ey), alpha_bel = alpha + ea (the module docstring), 1e-9 mm."""
    x, y, a = compose(e, q)
    c, s = cos(e[2]), sin(e[2])
    assert (x, y, a) == pytest.approx(
        (c * q[0] - s * q[1] + e[0], s * q[0] + c * q[1] + e[1], q[2] + e[2]), abs=TOL)


@settings(max_examples=200, deadline=None)
@given(angles, vectors)
def test_rotate_keeps_the_norm_and_the_angular_part(angle, v):
    """|(x, y)| preserved (1e-9 relative to the vector's size), the third component exactly."""
    r = rotate(angle, v)
    assert hypot(r[0], r[1]) == pytest.approx(hypot(v[0], v[1]), abs=1e-9 * (1 + hypot(*v[:2])))
    assert r[2] == v[2]
    back = rotate(-angle, r)
    assert back == pytest.approx(v, abs=1e-9 * (1 + max(map(abs, v))))


@settings(max_examples=100, deadline=None)
@given(boxes, st.integers(1, 50), seeds)
def test_draw_errors_seeded_and_within_the_box(box, n, seed):
    """Same seed: the same rows (bit-identical); shape (n, 3); every |row_i| <= box_i."""
    a, b = draw_errors(box, n, seed), draw_errors(box, n, seed)
    assert a.shape == (n, 3)
    assert np.array_equal(a, b)
    assert np.all(np.abs(a) <= np.asarray(box))


@settings(max_examples=100, deadline=None)
@given(boxes, st.integers(1, 20), st.integers(1, 20), seeds)
def test_draw_errors_row_k_does_not_depend_on_n(box, n, m, seed):
    """Trial k meets the same error however many trials are drawn: the first min(n, m)
    rows of two draws agree bit for bit (the generator fills rows in order)."""
    k = min(n, m)
    assert np.array_equal(draw_errors(box, n, seed)[:k], draw_errors(box, m, seed)[:k])


def test_draw_errors_is_uniform_over_the_box():
    """10^4 rows in (2 mm, 1 mm, 1 deg): every row inside, each coordinate's mean within
    0.03 half-widths of 0 and its variance within 5 % of box^2 / 3 (a uniform's); both
    signs near the ends (the draw reaches within 1 % of each face); another seed, other rows."""
    box = np.array([2.0, 1.0, radians(1.0)])
    d = draw_errors(box, 10_000, 7)
    u = d / box
    assert np.all(np.abs(u) <= 1.0)
    assert np.all(np.abs(u.mean(0)) < 0.03)
    assert np.allclose(u.var(0), 1.0 / 3.0, rtol=0.05)
    assert np.all(u.max(0) > 0.99) and np.all(u.min(0) < -0.99)
    hist = np.histogram(u[:, 0], bins=10, range=(-1, 1))[0]
    assert hist.min() > 0.8 * 1000 and hist.max() < 1.2 * 1000     # 1000 per bin expected
    assert not np.array_equal(d[:5], draw_errors(box, 5, 8))


def test_draw_errors_zero_box_is_zero():
    assert np.array_equal(draw_errors((0.0, 0.0, 0.0), 4, 3), np.zeros((4, 3)))


# --- CalibrationFrame ----------------------------------------------------------------------
def _sensed(q=(-22.5, -69.0, 0.5), qdot=(10.0, 370.0, -0.2), wrench=(1.5, -20.0, 300.0)):
    return Sensed(t=0.125, q=q, qdot=qdot, q_robot=(q[0] + 0.1, q[1] - 0.2, q[2] + 0.01),
                  wrench=wrench, contacts=frozenset({"a-10"}),
                  contact_forces={"a-10": 20.0}, peak_force=25.0)


@settings(max_examples=100, deadline=None)
@given(errors, configs, vectors, vectors)
def test_belief_sample_composes_q_and_rotates_vectors(e, q, qdot, wrench):
    """q and q_robot by compose(e, .); qdot and the wrench rotated by ea, their angular
    component (rad/s, the moment in N mm) unchanged; t, contacts, forces untouched."""
    s = _sensed(q, qdot, wrench)
    b = CalibrationFrame(e).belief_sample(s)
    assert b.q == pytest.approx(compose(e, s.q), abs=TOL)
    assert b.q_robot == pytest.approx(compose(e, s.q_robot), abs=TOL)
    assert b.qdot == rotate(e[2], qdot) and b.wrench == rotate(e[2], wrench)
    assert b.qdot[2] == qdot[2] and b.wrench[2] == wrench[2]
    assert hypot(*b.wrench[:2]) == pytest.approx(hypot(*wrench[:2]), abs=1e-9 * (1 + hypot(*wrench[:2])))
    assert (b.t, b.contacts, b.contact_forces, b.peak_force) == \
        (s.t, s.contacts, s.contact_forces, s.peak_force)
    assert b == replace(s, q=b.q, q_robot=b.q_robot, qdot=b.qdot, wrench=b.wrench)


@settings(max_examples=100, deadline=None)
@given(errors, vectors)
def test_true_velocity_inverts_the_rotation(e, v):
    """true_velocity(rotate(ea, v)) == v (1e-9 relative): a command in the believed frame,
    turned back into the world's."""
    frame = CalibrationFrame(e)
    scale = 1e-9 * (1 + max(map(abs, v)))
    if frame.active:
        assert frame.true_velocity(v) == rotate(-e[2], v)
    assert frame.true_velocity(rotate(e[2], v)) == pytest.approx(v, abs=scale)


@pytest.mark.parametrize("error", [None, (0.0, 0.0, 0.0), (0, 0, 0), (-0.0, 0.0, 0.0)],
                         ids=["none", "zeros", "int-zeros", "negative-zero"])
def test_inactive_frame_is_the_identity(error):
    frame = CalibrationFrame(error)
    s, v = _sensed(), (1.0, -2.0, 0.3)
    assert not frame.active
    assert frame.belief_sample(s) is s
    assert frame.true_velocity(v) is v


def test_a_pure_rotation_or_translation_is_active():
    assert CalibrationFrame((0.0, 0.0, 1e-6)).active
    assert CalibrationFrame((1e-6, 0.0, 0.0)).active
    s = _sensed()
    b = CalibrationFrame((2.0, -1.0, 0.0)).belief_sample(s)
    assert b.q == pytest.approx((s.q[0] + 2.0, s.q[1] - 1.0, s.q[2]), abs=TOL)
    assert b.qdot == s.qdot and b.wrench == s.wrench           # no rotation: same vectors
