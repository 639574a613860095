"""The friction fit's pin in two-point contact {1-e, c-7}, shared by the wedging law's
tests (test_wedge.py) and the guaranteed speed's (test_guarantee.py)."""
import math

import numpy as np

from compiler.synthesis import wedge

KEPT, LANDING = "1-e", "c-7"      # corner 1 on the pin's right side, then c on the left wall
PIN, HOLE = 0.5 * 25.4, 0.52 * 25.4       # mm: widths
LENGTH, TOP = 1.5 * 25.4, 2.0 * 25.4      # mm: pin length, the hole's top (y down)


def two_point(model, depth):
    """(q, tilt): the pin in {1-e, c-7} with corner c `depth` mm below the hole's top."""
    f = lambda th: PIN * math.cos(th) + depth * math.sin(th) - HOLE
    lo, hi = 1e-6, 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    th = 0.5 * (lo + hi)
    c, s = math.cos(th), math.sin(th)
    cx, cy = c * (-PIN / 2) - s * LENGTH, s * (-PIN / 2) + c * LENGTH
    guess = np.array([[-HOLE / 2 - cx, TOP + depth * math.cos(th) - cy, th]])
    q = model.project(frozenset({KEPT, LANDING}), guess)[0]
    assert model.marking_at(q) == {KEPT, LANDING}
    return q, th


def rows(model, q, pairs=(KEPT, LANDING)):
    """(A, T), each (2, 3): the pairs' closing and tangent rows at q."""
    geom = model.closing_geometry(np.asarray(q, float)[None],
                                  which=[model.index[p] for p in pairs])
    A, T = wedge.contact_rows(geom)
    return A[:, 0], T[:, 0]
