"""relax_batch's drop sets (compiler/synthesis/relax.py): the hitting sets of the instances'
conflicts (_candidate_drops) are exactly the sets of _drop_sets that the conflict filter lets
through, in the same order -- so the relaxation, its ties and the tables are unchanged."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.synthesis import relax
from compiler.synthesis.relax import _candidate_drops, _conflicts, _drop_sets


def _filtered(masks, conf, D_all):
    """The filter of relax_batch: D is kept when some instance has every conflict hit."""
    keep = []
    for D in D_all:
        bD = int(sum(1 << int(r) for r in D))
        live = (masks & bD) == 0
        if (~conf[:, live].any(axis=1)).any():
            keep.append(tuple(int(r) for r in D))
    return keep


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4), m=st.integers(2, 11),
       ne=st.integers(1, 2), spread=st.sampled_from([0.2, 1.0, 3.0]))
def test_candidates_are_the_filtered_drop_sets_in_order(seed, n, m, ne, spread):
    rng = np.random.default_rng(seed)
    # rows clustered around a few directions, so that conflicts (0 in a hull) are common
    base = rng.normal(size=(n, 1, 3))
    G = base + spread * rng.normal(size=(n, m, 3))
    if seed % 3 == 0 and m > ne + 1:                     # an exact opposite pair
        G[:, m - 1] = -G[:, ne]
    masks, conf = _conflicts(G, None)
    for k in range(1, m - ne + 1):
        got = [tuple(int(r) for r in D) for D in _candidate_drops(masks, conf, m, k, ne)]
        want = _filtered(masks, conf, _drop_sets(m, k, ne))
        assert _filtered(masks, conf, np.array(got, dtype=np.intp).reshape(-1, k)) == want
        assert got == sorted(got)                        # the order of itertools.combinations


def test_over_budget_the_plain_enumeration_is_returned(monkeypatch):
    monkeypatch.setattr(relax, "HIT_BUDGET", 3)
    G = np.random.default_rng(1).normal(size=(1, 8, 3))
    masks, conf = _conflicts(G, None)
    conf[:] = False                                      # no conflict: every set passes
    out = _candidate_drops(masks, conf, 8, 3, 1)
    assert np.array_equal(out, _drop_sets(8, 3, 1))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 10), ne=st.integers(1, 2))
def test_repeated_instances_give_the_sets_of_one(seed, m, ne):
    # instances with the same conflicts are enumerated once (_minimal_families): repeating
    # them, or adding one whose enabling rows alone conflict, changes nothing
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(2, m, 3))
    masks, conf = _conflicts(G, None)
    many = np.concatenate([conf, conf[::-1], conf], 0)
    blocked = np.zeros((1, conf.shape[1]), bool)
    blocked[0, 0] = True                      # rows 0 and 1: both enabling when ne = 2
    for k in range(1, m - ne + 1):
        one = _candidate_drops(masks, conf, m, k, ne)
        assert np.array_equal(_candidate_drops(masks, many, m, k, ne), one)
        if ne == 2:
            assert np.array_equal(_candidate_drops(masks, np.concatenate([conf, blocked]),
                                                   m, k, ne), one)
