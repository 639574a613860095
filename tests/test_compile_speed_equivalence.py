"""The compile's faster code paths against the plain code they replaced, to the bit.

Each reference below is the code as it was before it was made faster (issue 14); the
compiled markings and tables must not change, so the fast versions must agree exactly.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compiler.model import geometry
from compiler.model.contact import ContactModel
from compiler.task.load import load_task

TASKS = Path(__file__).resolve().parents[1] / "tasks"
NAMES = ("single_peg", "dual_peg", "tight_peg", "corner_block", "l_bracket",
         "chamfered_peg")


def _models():
    return [ContactModel(load_task(TASKS / f"{n}.yaml")) for n in NAMES]


MODELS = _models()


def _random_q(model, n, rng):
    (xlo, xhi), (ylo, yhi), (alo, ahi) = model.task.region
    return np.stack([rng.uniform(xlo, xhi, n), rng.uniform(ylo, yhi, n),
                     rng.uniform(alo, ahi, n)], 1)


def reference_separation(pieces_b, pieces_a, q):
    """geometry.separation as it was: a loop over piece pairs, einsum dot products."""
    q = np.atleast_2d(np.asarray(q, float))
    worst = np.full(len(q), np.inf)
    for pb in pieces_b:
        wb = geometry.transform(pb, q)
        nb = np.roll(wb, -1, 1) - wb
        nb = np.stack([nb[..., 1], -nb[..., 0]], -1)
        nb /= np.linalg.norm(nb, axis=-1, keepdims=True)
        for pa in pieces_a:
            na = geometry.outward_normals(pa)
            rel = pa[None, None, :, :] - wb[:, :, None, :]
            s1 = np.einsum("nkmd,nkd->nkm", rel, nb).min(-1).max(-1)
            rel2 = wb[:, None, :, :] - pa[None, :, None, :]
            s2 = np.einsum("nmkd,md->nmk", rel2, na).min(-1).max(-1)
            worst = np.minimum(worst, np.maximum(s1, s2))
    return worst


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_separation_is_the_reference_to_the_bit(model):
    rng = np.random.default_rng(3)
    q = _random_q(model, 5000, rng)
    want = reference_separation(model.pieces_b, model.pieces_a, q)
    assert np.array_equal(geometry.separation(model.pieces_b, model.pieces_a, q), want)
    assert np.array_equal(model.separation(q), want)
    assert np.array_equal(np.array([model.separation(qk)[0] for qk in q[:30]]), want[:30])


def _einsum_evaluate(model, q):
    """ContactModel.evaluate's h, a, t and cone in the einsum / matmul form they had."""
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    rot = lambda R, x: np.einsum("...ij,...j->...i", R, x)
    dot = lambda x, y: np.einsum("...i,...i->...", x, y)
    p, R = q[:, None, :2], geometry.rotation(q[:, 2])[:, None]
    # workpiece vertices
    Rv = rot(R, model.w_v)
    rel = p + Rv - model.w_d
    n = model.w_n
    edges = np.einsum("...ij,...kj->...ki", R, model.w_edges)
    JRv = rot(J @ R, model.w_v)
    aw = np.concatenate([np.broadcast_to(n, JRv.shape), dot(JRv, n)[..., None]], -1)
    w = (dot(rel, n), aw, dot(rel, model.w_u) / model.w_len,
         np.einsum("...ki,...i->...k", edges, n).min(-1))
    # fixture vertices
    n = rot(R, model.f_m)
    vertex = model.f_w - p
    rel = vertex - rot(R, model.f_d)
    JRm = rot(J @ R, model.f_m)
    af = np.concatenate([-n, dot(vertex, JRm)[..., None]], -1)
    f = (dot(rel, n), af, dot(rel, rot(R, model.f_u)) / model.f_len,
         np.einsum("...ki,...i->...k", np.broadcast_to(model.f_edges, n.shape[:2] + (2, 2)),
                   n).min(-1))
    return [np.concatenate([x, y], 1) for x, y in zip(w, f)]


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_evaluate_is_the_einsum_form_to_the_bit(model):
    q = _random_q(model, 400, np.random.default_rng(4))
    ev = model.evaluate(q)
    for got, want in zip((ev.h, ev.a, ev.t, ev.cone), _einsum_evaluate(model, q)):
        assert np.array_equal(got, want)


def _einsum_closing(model, q, qdot):
    """ContactModel.closing as it was (einsum, matmul by J^T, sums over the last axis)."""
    J = np.array([[0.0, -1.0], [1.0, 0.0]])

    def seg(rel, u, n, L, vel):
        t = (rel * u).sum(-1) / L
        h = (rel * n).sum(-1)
        tc = np.clip(t, 0.0, 1.0)
        r = rel - (tc * L)[..., None] * u
        norm = np.sqrt(np.einsum("npi,npi->np", r, r))
        inside = (t >= 0) & (t <= 1)
        rhat = np.where(inside[..., None], np.broadcast_to(n, r.shape),
                        r / np.maximum(norm, 1e-300)[..., None])
        return np.where(inside, h, norm), np.einsum("npi,npi->np", vel, rhat)

    pd, ad = qdot[:, None, :2], qdot[:, 2, None, None]
    wv, fv = model._kinds(q)
    dw, rw = seg(wv.rel(), wv.u, wv.n, wv.L, -(pd + ad * (wv.Rv @ J.T)))
    p = q[:, None, :2]
    D = p + fv.point()
    rel = fv.w - D
    s = np.clip(np.einsum("...i,...i->...", rel, fv.u) / fv.L, 0.0, 1.0)
    C = D + (s * fv.L)[..., None] * fv.u
    df, rf = seg(rel, fv.u, fv.n, fv.L, pd + ad * ((C - p) @ J.T))
    return np.concatenate([dw, df], 1), np.concatenate([rw, rf], 1)


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_closing_is_the_einsum_form_to_the_bit(model):
    rng = np.random.default_rng(6)
    q = _random_q(model, 400, rng)
    qdot = rng.normal(size=(400, 3)) * [1.0, 1.0, 0.01]
    dist, rate = model.closing(q, qdot)
    want_d, want_r = _einsum_closing(model, q, qdot)
    assert np.array_equal(dist, want_d) and np.array_equal(rate, want_r)


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_rowwise_projection_is_each_row_alone(model):
    """ContactModel.project(rowwise=True) of a batch: every row as if projected alone."""
    rng = np.random.default_rng(7)
    q = _random_q(model, 60, rng)
    for k in (1, 2, 3):
        marking = frozenset(model.labels[i] for i in rng.choice(len(model.labels), k,
                                                                 replace=False))
        got = model.project(marking, q, rowwise=True)
        want = np.concatenate([model.project(marking, qk[None]) for qk in q])
        assert np.array_equal(got, want)


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_active_with_gathered_cone_is_the_full_one(model):
    from compiler.model.states import _active
    rng = np.random.default_rng(8)
    # configurations with contacts: a vertex put on a surface, as the search does
    from compiler.model.candidates import _singles
    q = np.concatenate([_singles(model, a) for a in rng.uniform(*model.task.region[2], 20)])
    assert np.array_equal(_active(model, q), model.active(q))


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_no_overlap_is_the_separation_test(model):
    """Separation.no_overlap (bounding circles first) against separation >= -tol, on random
    configurations and on the search's one-contact candidates (touching, at the margin)."""
    from compiler.model.candidates import _singles
    rng = np.random.default_rng(9)
    q = np.concatenate([_random_q(model, 3000, rng)]
                       + [_singles(model, a) for a in rng.uniform(*model.task.region[2], 30)])
    for tol in (model.tol_overlap, 0.0, 0.5):
        assert np.array_equal(model._separation.no_overlap(q, tol),
                              model.separation(q) >= -tol)


@pytest.mark.parametrize("model", MODELS[:3], ids=NAMES[:3])
def test_speed_cap_is_the_closing_formula(model, monkeypatch):
    """speed_cap's closing-speed bound (closing_geometry, closing_rate, the marking masked;
    the force bound and the wedge rule off) against the cap formula on the einsum form of
    ContactModel.closing, for the pairs in front of their surface's line (h of eq. (10)).
    The wedge rule (tests/test_wedge_cap.py) only ever lowers it."""
    from compiler.synthesis import approach
    rng = np.random.default_rng(10)
    q = _random_q(model, 5000, rng)
    qd = rng.normal(size=(5000, 3)) * [1.0, 1.0, 0.02]
    pairs = model.labels[::3]
    # one kept pair: with PINNED (two) the pairs beyond a segment's end are judged by where
    # they cross its line (approach.beside_the_end, tests/test_beside_the_end.py)
    marking = frozenset(pairs[:approach.PINNED - 1])
    with_rule = approach.speed_cap(model, marking, q, qd, 50.0, 0.04, pairs, force=False)
    monkeypatch.setattr(approach, "_wedge_cap", lambda *args: None)
    got = approach.speed_cap(model, marking, q, qd, 50.0, 0.04, pairs, force=False)
    assert np.all(with_rule <= got)
    d, r = _einsum_closing(model, q, qd)
    cols = [model.index[p] for p in pairs if p not in marking]
    d, r = d[:, cols], r[:, cols]
    front = model.h(q)[:, cols] > -approach.BEHIND       # in front of the surface's line
    want = np.where((r > 1e-9) & front,
                    (50.0 + np.maximum(d, 0.0) / 0.04) / np.maximum(r, 1e-300), np.inf).min(1)
    assert np.array_equal(got, want)


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_pair_gradients_are_segment_gradients_to_the_bit(model):
    # the approach cap's force bound takes each landing pair's gradient at its own
    # configuration only (compiler/synthesis/approach.py)
    rng = np.random.default_rng(7)
    q = _random_q(model, 400, rng)
    _, full = model.segment_gradients(q)
    n = np.repeat(np.arange(len(q)), 3)
    k = rng.integers(0, len(model.labels), len(n))
    assert np.array_equal(model.pair_gradients(q[n], k), full[n, k])


def reference_segment_gradients(model, q):
    """segment_gradients as it was: the ends' distances from PairGeometry.end_distance."""
    from compiler.model.pairs import PairGeometry
    h, a, t = model._fields(q, None, ("h", "a", "t"))
    idx = np.arange(len(model.labels))
    dist = h.copy()
    n_i, k_j = np.nonzero((t < 0) | (t > 1))
    R = geometry.rotation(q[:, 2])[n_i]
    tc = np.clip(t[n_i, k_j], 0.0, 1.0)
    for rows, g in PairGeometry.gathered(model, R, q[n_i, :2], idx[k_j]):
        dist[n_i[rows], k_j[rows]], a[n_i[rows], k_j[rows]] = g.end_distance(tc[rows])
    return dist, a


@pytest.mark.parametrize("model", MODELS, ids=NAMES)
def test_segment_gradients_are_the_class_form_to_the_bit(model):
    q = _random_q(model, 600, np.random.default_rng(8))
    dist, grad = model.segment_gradients(q)
    want_d, want_g = reference_segment_gradients(model, q)
    assert np.array_equal(dist, want_d) and np.array_equal(grad, want_g)
