"""§4.2 of the paper: events 1-3 from the rows as printed (22)-(36) with Table 1, and the
same three events from our own single-peg geometry. See docs/paper_example.md.

Tolerances: a solution satisfies a row with margin t when g.u >= t - 1e-12; the exact and
Clarabel answers agree to |dt| <= 1e-8, |du| <= 1e-5 (all margins here are >= 1e-3).
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from compiler.model.analysis import analyse
from compiler.synthesis.controls import DISABLING, ENABLING, discrete_control, row_vectors
from compiler.synthesis.paper_rows import LEVER, PRINTED, TABLE1, check, event_rows, printed_rows
from compiler.synthesis.maxmin import maxmin_exact
from compiler.synthesis.pipeline import synthesize
from compiler.synthesis.reference import TIGHT, ClarabelMaxMin
from compiler.task.load import load_task

TASK = Path(__file__).resolve().parents[1] / "tasks" / "single_peg.yaml"
FEAS = 1e-12


def _solve(G):
    t, u = maxmin_exact(G[None])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tc, uc, _ = ClarabelMaxMin(len(G), **TIGHT).solve(G)
    assert abs(t[0] - tc) <= 1e-8
    np.testing.assert_allclose(u[0], uc, atol=1e-5)
    return float(t[0]), u[0]


@pytest.mark.parametrize("lever", [LEVER, 1.0])
@pytest.mark.parametrize("event", [1, 2, 3])
def test_printed_rows_solved(event, lever):
    eqs, R, G = event_rows(event, lever)
    t, u = _solve(G)
    assert t > 1e-3                          # every event is strictly feasible as printed
    _, aq, gu, ok = check(event, u, lever)
    assert ok.all()                          # (17) strict, (18)/(19) non-strict, as printed
    assert (gu >= t - FEAS).all()            # with the margin reported
    assert gu.min() == pytest.approx(t, abs=1e-12)


def test_event3_conflict_reported_by_the_paper_is_not_in_the_printed_rows():
    # "Due to a conflict between inequalities (34) and (35), there is no feasible solution":
    # as printed, (34) and (35) are compatible on their own and with all the others.
    rows = printed_rows(**TABLE1)
    W = np.array([1, 1, 1 / LEVER])
    pair = np.array([rows[34] * W, rows[35] * W])
    t, _ = maxmin_exact((pair / np.linalg.norm(pair, axis=1, keepdims=True))[None])
    assert t[0] > 0.9
    _, _, G = event_rows(3)
    assert _solve(G)[0] == pytest.approx(0.0240, abs=5e-5)
    # with (35) removed, as the paper does, the margin grows
    eqs, _, G35 = event_rows(3, drop=(35,))
    assert eqs == [32, 33, 34, 36]
    t35, u35 = _solve(G35)
    assert t35 == pytest.approx(0.0291, abs=5e-5)
    _, _, gu, ok = check(3, u35, drop=(35,))
    assert ok.all() and (gu >= t35 - FEAS).all()


def test_printed_solutions_against_printed_rows():
    # (27) violates (23) (a1 q' = -0.042 at l = 1 cm, see docs/paper_example.md; -0.028 at
    # l = 3.16 cm) and (37) violates (36); (31) satisfies (28)-(29) but far from the
    # max-min optimum.
    for lever, a1q in ((1.0, -0.0420), (LEVER, -0.0276)):
        _, aq, _, ok = check(1, PRINTED[1], lever)
        assert not ok[1] and aq[1] == pytest.approx(a1q, abs=5e-5)
        _, aq, _, ok = check(3, PRINTED[3], lever)
        assert not ok[4] and aq[4] < -0.4
        _, aq, gu, ok = check(2, PRINTED[2], lever)
        assert ok.all()
        t_ours = _solve(event_rows(2, lever)[2])[0]
        assert gu.min() < 0.2 * t_ours
    # the printed rows disagree with each other: a1 is printed three ways
    rows = printed_rows(**TABLE1)
    np.testing.assert_allclose(rows[28], -rows[23])            # (28) = Delta gamma a1, a1 of (23)
    np.testing.assert_allclose(rows[34][:2], rows[23][:2])
    assert rows[34][2] == pytest.approx(-rows[23][2])          # (34) flips (23)'s 3rd entry
    np.testing.assert_allclose(rows[24], rows[35])             # a4 and a6 printed identical


# --- the same three events in our own geometry -------------------------------------------
PATH = [frozenset({"b-5"}), frozenset({"1-e", "b-5"}), frozenset({"1-e"}),
        frozenset({"1-e", "b-6"})]


@pytest.fixture(scope="module")
def single_peg():
    task = load_task(TASK)
    return task, analyse(task)


def test_single_peg_events(single_peg):
    task, an = single_peg
    assert an.initial == PATH[0]
    for k, (src, dst) in enumerate(zip(PATH, PATH[1:]), start=1):
        tr = an.net.between(src, dst)
        assert tr is not None, (src, dst)
        c = discrete_control(an.net, src, tr)
        assert c.rows[0].kind == ENABLING and all(r.kind == DISABLING for r in c.rows[1:])
        assert c.B.sum() == 1 and c.B[an.net.transitions.index(tr)] == 1
        Q = an.space.samples[src]
        if k == 1:   # Table 1's configuration is the initial pose
            Q = np.concatenate([np.array(task.initial_pose)[None], Q])
        for q in Q[:: max(1, len(Q) // 6)]:
            assert an.model.marking_at(q) == src
            ex = synthesize(an.model, c, q, task.lever, "exact", orientation="paper", contacts="rows")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cl = synthesize(an.model, c, q, task.lever, "clarabel", orientation="paper",
                                contacts="rows")
            assert ex.feasible and ex.dropped == () and ex.t > 1e-3, (k, q)
            assert abs(ex.t - cl.t) <= 1e-8
            np.testing.assert_allclose(ex.u, cl.u, atol=1e-5)
            # the raw conditions (17)-(19) on q-dot itself
            aq = ex.A @ ex.qdot
            deltas = np.array([r.delta for r in c.rows])
            assert deltas[0] * aq[0] < 0 and (deltas[1:] * aq[1:] >= 0).all()
            np.testing.assert_allclose(ex.qdot * [1, 1, task.lever], ex.u, atol=1e-15)


def test_row_vectors_units(single_peg):
    task, an = single_peg
    tr = an.net.between(PATH[0], PATH[1])
    c = discrete_control(an.net, PATH[0], tr)
    q = np.array(task.initial_pose)
    A, G = row_vectors(an.model, c, q[None], task.lever, orientation="paper")
    assert A.shape == G.shape == (1, len(c.rows), 3)
    np.testing.assert_allclose(np.linalg.norm(G, axis=2), 1.0, atol=1e-12)
    s = np.array([r.sign for r in c.rows], float)
    Gu = A[0] * [1, 1, 1 / task.lever] * s[:, None]
    np.testing.assert_allclose(G[0], Gu / np.linalg.norm(Gu, axis=1, keepdims=True))
    assert math.isclose(task.lever, math.hypot(10.0, 30.0))      # mm: vertex b = (1, 3) cm


def test_orientation_of_rows_for_pairs_behind_a_surface_line(single_peg):
    # In {1-e} with the peg's corner b inside the hole, b is 'behind' surface 5's line
    # (h(b-5) < 0, no overlap). (18) as written ("paper") then forbids b going deeper, and
    # the max-min command of t18 lifts the peg (u_y < 0, y points down); the default
    # "segment" rows (the distance to the surface *segment*) let it go down into the hole.
    task, an = single_peg
    src, dst = PATH[2], PATH[3]
    c = discrete_control(an.net, src, an.net.between(src, dst))
    Q = an.space.samples[src]
    h = an.model.h(Q, [an.model.index["b-5"]])[:, 0]
    deep = Q[h < -10.0]                        # mm: b 1 cm or more inside the hole
    assert len(deep) >= 3
    for q in deep[:5]:
        paper = synthesize(an.model, c, q, task.lever, orientation="paper", contacts="rows")
        seg = synthesize(an.model, c, q, task.lever, orientation="segment", contacts="rows")
        assert paper.feasible and seg.feasible
        assert paper.u[1] < 0 < seg.u[1]
        # rows of pairs in contact are unchanged; rows of pairs well behind their
        # surface's line (h < -1 mm) point the other way
        hk = an.model.h(q[None], [an.model.index[r.pair] for r in c.rows])[0]
        for k, r in enumerate(c.rows):
            if r.pair in src:
                np.testing.assert_allclose(seg.G[k], paper.G[k])
            elif hk[k] < -1.0:
                assert seg.G[k] @ paper.G[k] < 0
