"""approach.beside_the_end: a vertex beyond a segment's end, in front of its line, with the
part pinned by two kept contacts -- where its path crosses the line decides whether it
passes beside the segment, lands on its face, or may strike its end.

Checked: the crossing it predicts is where a translation really crosses the line (the
contact model's h and t of eq. (6), evaluated apart); the online cap (cap_one) applies the
same rule as the tables' (speed_cap); and the dual peg's descent with leg 1 pinned in hole 1,
where leg 2's corners pass hole 2's.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from compiler.model.contact import ContactModel, closing_rate
from compiler.synthesis.approach import MISS, beside_the_end, speed_cap
from compiler.synthesis.scalar_cap import cap_one
from compiler.synthesis.scalar_geometry import geometry
from compiler.task.load import load_task

TASKS = Path(__file__).resolve().parents[1] / "tasks"
PINNED_AT = frozenset({"2-e", "b-12"})     # leg 1 in hole 1: side e on corner 2, b on wall 12


@pytest.fixture(scope="module")
def dual():
    task = load_task(TASKS / "dual_peg.yaml")
    return task, ContactModel(task)


def _descent(task, model, q_guess):
    """A configuration of {2-e, b-12} near q_guess and the unit (u-space) command along
    its one free direction, downward, as q-velocity per unit speed."""
    q = model.project(PINNED_AT, np.asarray(q_guess, float)[None])[0]
    A = model.constraint_matrix(q, sorted(PINNED_AT)) / np.array([1.0, 1.0, task.lever])
    u = np.linalg.svd(A)[2][-1]
    u = u if u[1] > 0 else -u                               # y is down: into the holes
    return q, u / np.array([1.0, 1.0, task.lever])


def _past_the_end(model, q, k, _=None):
    """mm the vertex of pair k projects past its segment's nearer end at q (< 0: inside
    the segment), and its line distance h, from the contact model's evaluate (eq. (6))."""
    ev = model.evaluate(np.asarray(q, float)[None], [k])
    L = float(model.segment_lengths([k])[0])
    t = float(ev.t[0, 0])
    return max(-t * L, (t - 1.0) * L), float(ev.h[0, 0])


@settings(max_examples=150, deadline=None, derandomize=True)
@given(x=st.floats(-80, 5), y=st.floats(-80, -15), a=st.floats(-0.05, 0.8),
       heading=st.floats(0, 2 * np.pi))
def test_the_predicted_crossing_is_where_a_translation_crosses_the_line(dual, x, y, a,
                                                                        heading):
    """For a pure translation the vertex's path relative to the segment is straight: the
    crossing beside_the_end predicts (mm past the end where the line distance reaches 0)
    is where the model's h vanishes along q + s qdot, to 1e-6 mm."""
    task, model = dual
    q = np.array([x, y, a])
    qd = np.array([np.cos(heading), np.sin(heading), 0.0])
    assume(model.separation(q[None])[0] > 0.0)
    g = model.closing_geometry(q[None])
    L = model.segment_lengths()[:, None]
    g2, miss = beside_the_end(g, qd[None], L, MISS)
    toward = closing_rate(g2, qd[None])[:, 0]
    checked = 0
    for k in range(len(model.labels)):
        outside = g.dist[k, 0] - g.line[k, 0] > 1e-9 and g.line[k, 0] > 0.0
        V = g.sign[k, 0] * qd[:2]
        nears = float(V @ [g.n0[k, 0], g.n1[k, 0]])            # the line distance's rate
        if not outside or nears <= 1e-9:
            continue
        s = g.line[k, 0] / nears                                # mm of travel to the line
        past, h = _past_the_end(model, q + s * qd, k)
        assert abs(h) < 1e-6
        if past > MISS + 1e-6:                                  # beside either end
            assert miss[k, 0]
        elif past < -MISS - 1e-6:                               # lands on the face
            assert not miss[k, 0]
            assert g2.dist[k, 0] == g.line[k, 0] and toward[k] == pytest.approx(nears)
        checked += 1
    assume(checked)


@settings(max_examples=120, deadline=None, derandomize=True)
@given(dx=st.floats(-3, 3), dy=st.floats(-12, 6), da=st.floats(-0.05, 0.05),
       turn=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)))
def test_the_online_cap_applies_the_rule_as_the_tables_do(dual, dx, dy, da, turn):
    """cap_one (plain floats, the online controllers') equals speed_cap (the tables') with
    the part pinned by two kept contacts, the force bound included, to 1e-9."""
    task, model = dual
    q, qd = _descent(task, model, (-54.8 + dx, -40.1 + dy, np.radians(8.3) + da))
    qd = qd + np.array(turn) * [0.3, 0.3, 0.3 / task.lever]
    qd /= np.linalg.norm(qd * [1.0, 1.0, task.lever])
    ref = speed_cap(model, PINNED_AT, q[None], qd[None], task.touch_speed, task.brake_time)[0]
    got = cap_one(geometry(model), PINNED_AT, tuple(q), tuple(qd), task.touch_speed,
                  task.brake_time)
    assert (np.isinf(ref) and np.isinf(got)) or got == pytest.approx(ref, rel=1e-9)


def test_leg_2_passing_hole_2_with_leg_1_pinned_in_hole_1(dual):
    """Descending along {2-e, b-12}, leg 2's corners pass hole 2's 7 mm above it: corner 7
    closes on leg 2's side h at 6 % of the speed (the end's rate: 106 %), so it lands on
    the face, and on the tip p it passes beside; the cap they allow is the face's."""
    task, model = dual
    q, qd = _descent(task, model, (-54.8, -40.1, np.radians(8.3)))
    assert model.marking_at(q) == PINNED_AT
    idx = [model.index[p] for p in ("7-h", "7-p", "c-14")]
    g = model.closing_geometry(q[None], which=idx)
    end_rate = closing_rate(g, qd[None])[:, 0]
    g2, miss = beside_the_end(g, qd[None], model.segment_lengths(idx)[:, None], MISS)
    rate = closing_rate(g2, qd[None])[:, 0]
    assert end_rate[0] > 1.0 and rate[0] < 0.1 and not miss[0, 0]
    assert g2.dist[0, 0] == g.line[0, 0] == pytest.approx(1.02, abs=0.01)
    assert miss[1, 0] and miss[2, 0]
    cap = speed_cap(model, PINNED_AT, q[None], qd[None], task.touch_speed, task.brake_time,
                    pairs=["7-h", "7-p", "c-14"], force=False)[0]
    assert cap == pytest.approx((task.touch_speed + g.line[0, 0] / task.brake_time) / rate[0],
                                rel=1e-12)
    endpoint = (task.touch_speed + g.dist[0, 0] / task.brake_time) / end_rate[0]
    assert cap > 5 * endpoint             # 2,035 against 258 mm/s
