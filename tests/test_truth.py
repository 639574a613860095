"""The geometric truth (runtime/labels.py truth_marking, the Judge's contact state) in a
flush contact: a vertex whose edge dips into the surface counts while the overlap it makes
is within the truth's tolerance, as pymunk's contact does."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.model import geometry
from compiler.model.contact import ContactModel
from compiler.task.load import load_task
from runtime.labels import truth_marking
from runtime.outcome import Judge
from runtime.world import WorldSettings

TRUTH = WorldSettings()


@pytest.fixture(scope="module")
def single():
    task = load_task("tasks/single_peg.yaml")
    return task, ContactModel(task)


def _flush_on_wall(tilt_rad, depth_mm=1.68):
    """The single peg's corner b on the hole's right wall (x = 20 mm) depth_mm below its top
    (y = 51.2807 mm), tilted by tilt_rad about b: positive tilts swing side e (b -> d) into
    the wall, so it overlaps the wall's top corner 1 by depth_mm * sin(tilt)."""
    b = np.array([20.0, 51.2807144 + depth_mm])
    R = geometry.rotation(np.array([tilt_rad]))[0]
    p = b - R @ np.array([10.0, 30.0])
    return np.array([p[0], p[1], tilt_rad])


def _truth(model, q):
    return truth_marking(model, q, TRUTH.truth_tol, TRUTH.truth_gap)


def test_the_overlapping_tilt_is_the_one_the_cone_test_rejected(single):
    """The construction: at +0.06 deg corner 1 lies 1.76 um inside side e (h = -1.76e-3 mm,
    to 1e-5) and b's edge e dips into wall 6 (cone margin -sin(0.06 deg) = -1.05e-3, below the
    1e-3 every cone test accepts)."""
    task, model = single
    q = _flush_on_wall(math.radians(0.06))
    ev = model.evaluate(q[None])
    i1, ib = model.index["1-e"], model.index["b-6"]
    assert ev.h[0, i1] == pytest.approx(-1.68 * math.sin(math.radians(0.06)), abs=1e-5)
    assert abs(ev.h[0, ib]) < 1e-9
    assert ev.cone[0, ib] == pytest.approx(-math.sin(math.radians(0.06)), abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.0))
def test_a_flush_side_tilted_into_the_wall_is_the_goal_contact(single, tilt_deg):
    """Side e flush on the wall from corner 1 to b, tilted into it by up to 1 deg (overlap
    1.68 mm x sin 1 deg = 29 um, inside the 50 um truth tolerance): both goal pairs are made,
    and inside the task's goal tolerance (0.5 deg) the Judge reads the goal. Before, the cone
    test read b-6 open from 0.057 deg on, while pymunk pressed b on the wall (the gallery's
    single peg at 10 cm/s: the executor stopped at the goal, the Judge waited forever)."""
    task, model = single
    q = _flush_on_wall(math.radians(tilt_deg))
    truth = _truth(model, q)
    assert {"1-e", "b-6"} <= truth
    in_box = all(abs(q[i] - task.goal_pose[i]) <= task.goal_tolerance[i] for i in range(3))
    assert Judge(task).in_goal(q, truth) == in_box


def test_an_overlap_beyond_the_tolerance_is_not_a_contact(single):
    """Tilted 3 deg into the wall the side overlaps it by 88 um: neither b-6 (its cone) nor
    1-e (its h) is a contact; tilted 3 deg away, b-6 is (its cone holds) and 1-e is open."""
    task, model = single
    truth = _truth(model, _flush_on_wall(math.radians(3.0)))
    assert not {"1-e", "b-6"} & truth
    truth = _truth(model, _flush_on_wall(math.radians(-3.0)))
    assert "b-6" in truth and "1-e" not in truth
