"""The wedging law (wedge.py) for one instance in plain floats: the online controllers'
and the regain move's cap at every decision (scalar_cap.py), where numpy's per-call cost
would be most of the answer. The same steps as wedge.two_point_force_rate, equal to it to
1e-9 (tests/test_wedge.py).
"""
from __future__ import annotations

import math
from typing import NamedTuple

from compiler.synthesis.impact import (IMPACT_WINDOW, Impedance, _dot, _inverse_mass_one, _mv,
                                       force_rate_one, landing_force_rate)
from compiler.synthesis.wedge import DET_EPS, SLIP_EPS, _rcond


def contact_point(geom, i, c, s, x, y):
    """(r0, r1) mm: pair i's contact point less frame b's origin (world axes), for the
    scalar geometry (scalar_geometry.Geometry): the workpiece vertex, or the workpiece
    segment's point nearest the fixture vertex (its foot, or the segment's end)."""
    w, v0, v1, d0, d1, u0, u1, n0, n1, L = geom.pairs[i]
    if w:
        return c * v0 - s * v1, s * v0 + c * v1
    U0, U1 = c * u0 - s * u1, s * u0 + c * u1
    D0, D1 = c * d0 - s * d1, s * d0 + c * d1                    # the start, from p
    t = ((v0 - x - D0) * U0 + (v1 - y - D1) * U1) / L
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    return D0 + t * L * U0, D1 + t * L * U1


def tangent_row(row, r):
    """T from the closing row (m0, m1, r x m) and the contact point r: (-m1, m0, r . m)."""
    return (-row[1], row[0], r[0] * row[0] + r[1] * row[1])


def static_wedge_one(rows, tangents, mu: float) -> bool:
    """wedge.static_wedge for one instance: rows and tangents 2 x 3-tuples. The null
    vector of the 3 x 4 matrix of columns (a0, a1, t0, t1), by the same signed minors."""
    c0, c1, c2, c3 = rows[0], rows[1], tangents[0], tangents[1]
    triple = lambda a, b, c: _dot(a, _cross(b, c))
    lam0, lam1 = triple(c1, c2, c3), -triple(c0, c2, c3)
    f0, f1 = triple(c0, c1, c3), -triple(c0, c1, c2)
    if lam0 < 0:
        lam0, lam1, f0, f1 = -lam0, -lam1, -f0, -f1
    return lam0 > 0 and lam1 > 0 and abs(f0) <= mu * lam0 and abs(f1) <= mu * lam1


def two_point_force_rate_one(imp: Impedance, rows, tangents, u, alpha, mu: float,
                             kept=None) -> float:
    """two_point_force_rate for one instance in plain floats (the online controllers' cap,
    at every decision): rows and tangents 2 x 3-tuples (the kept pair's first), u a
    3-tuple. Returns kappa (N per mm/s; inf for a wedge). The same steps as the batch.
    kept: the caller's impact.Kept of the first row, reused for the frictionless answer."""
    return landing_two_point(KeptSide.of(imp, rows[0], tangents[0], u, alpha, mu), rows[1],
                             tangents[1], kept)


class KeptSide(NamedTuple):
    """What two_point_force_rate_one needs of the kept contact, once for all the pairs that
    may land at one configuration: M^-1 and M^-1 a0, the command less what a0 blocks (qb),
    the gains C + K T, and the impulse's and the squeeze's q-acceleration sources."""

    imp: Impedance
    alpha: float
    mu: float
    u: tuple
    a0: tuple
    t0: tuple
    mi: tuple
    Ma0: tuple
    qb: tuple
    gains: tuple
    hit: tuple
    squeeze: tuple

    @classmethod
    def of(cls, imp, a0, t0, u, alpha, mu) -> "KeptSide":
        mi = _inverse_mass_one(imp, alpha)
        Ma0 = _mv(mi, a0)
        s00 = _dot(a0, Ma0)
        k = _dot(a0, u) / (s00 if s00 > 0.0 else 1.0)
        qb = (u[0] - Ma0[0] * k, u[1] - Ma0[1] * k, u[2] - Ma0[2] * k)
        lin, ang = imp.c + imp.k * imp.reaction, imp.cr + imp.kr * imp.reaction
        hit = (qb[0] / IMPACT_WINDOW, qb[1] / IMPACT_WINDOW, qb[2] / IMPACT_WINDOW)
        squeeze = _mv(mi, (qb[0] * lin, qb[1] * lin, qb[2] * ang))
        return cls(imp, alpha, mu, tuple(u), tuple(a0), tuple(t0), mi, Ma0, qb,
                   (lin, lin, ang), hit, squeeze)


def landing_two_point(side: KeptSide, a1, t1, kept=None) -> float:
    """two_point_force_rate_one for the kept side `side` and the landing pair's closing and
    tangent rows (a1, t1)."""
    qb = side.qb
    if not _dot(a1, qb) > 1e-9:
        return 0.0
    mi, a0, Ma0, mu = side.mi, side.a0, side.Ma0, side.mu
    Ma1 = _mv(mi, a1)
    S = ((_dot(a0, Ma0), _dot(a0, Ma1)), (_dot(a1, Ma0), _dot(a1, Ma1)))
    # M^-1's and the rows' largest entries: the scale of the reaction (_sliding_one)
    reach = (max(max(abs(v) for v in row) for row in mi)
             * max(abs(a0[0]), abs(a0[1]), abs(a0[2]), abs(a1[0]), abs(a1[1]), abs(a1[2])))
    one = ((a0, a1), (side.t0, t1), (Ma0, Ma1), S, mi, mu)
    lam_h, slips_h, held_h = _sliding_one(*one, side.hit, reach, kept_still=True)
    lam_s, slips_s, held_s = _sliding_one(*one, side.squeeze, reach)
    posed = _well_posed_one(S, _rcond(mu))
    if posed and slips_h and slips_s and held_h and held_s:
        kappa = max(lam_h[0] + lam_s[0], lam_h[1] + lam_s[1]) * 1e-3
        return kappa if kappa > 0.0 else 0.0
    if posed and not (slips_h and slips_s):
        u, g = side.u, side.gains
        mom = (0.0, 0.0, 0.0) if slips_h else tuple(
            v / IMPACT_WINDOW for v in _mv(_mass_one(side.imp, side.alpha), qb))
        total = tuple(u[r] * g[r] + mom[r] for r in range(3))
        k_st, empty = _stick_bound_one((a0, a1), (side.t0, t1), total, mu)
        if not empty:
            if slips_h:
                k_st += max(lam_h)
            k_st *= 1e-3
            return k_st if k_st > 0.0 else 0.0
    if kept is not None:                               # a contact lets go: frictionless
        return landing_force_rate(kept, a1)
    return force_rate_one(side.imp, [a0, a1], side.u, side.alpha)


def _sliding_one(rows, tangents, MA, S, mi, mu, source, reach, kept_still=False):
    """_sliding for one instance, written out (it runs twice per landing at every online
    decision): (lam, slips, held). reach: max |M^-1| x max |A| (the reaction's scale)."""
    (a00, a01, a02), (a10, a11, a12) = rows
    (t00, t01, t02), (t10, t11, t12) = tangents
    s0, s1, s2 = source
    rhs0 = 0.0 if kept_still else a00 * s0 + a01 * s1 + a02 * s2
    rhs1 = a10 * s0 + a11 * s1 + a12 * s2
    x0, x1 = _solve2_one(S, (rhs0, rhs1))
    f0, f1, f2 = _mv(mi, (a00 * x0 + a10 * x1, a01 * x0 + a11 * x1, a02 * x0 + a12 * x1))
    f0, f1, f2 = s0 - f0, s1 - f1, s2 - f2
    # the batch's scale: the source and the reaction before they cancel
    top = max(abs(s0), abs(s1), abs(s2)) + reach * max(abs(x0), abs(x1))
    sc0 = top * (1.0 + max(abs(t00), abs(t01), abs(t02))) + 1e-300
    sc1 = top * (1.0 + max(abs(t10), abs(t11), abs(t12))) + 1e-300
    slip0 = t00 * f0 + t01 * f1 + t02 * f2
    slip1 = t10 * f0 + t11 * f1 + t12 * f2
    g0 = (1.0 if slip0 > 0.0 else -1.0) if abs(slip0) > SLIP_EPS * sc0 else 0.0
    g1 = (1.0 if slip1 > 0.0 else -1.0) if abs(slip1) > SLIP_EPS * sc1 else 0.0
    m0, m1 = mu * g0, mu * g1
    w0 = (a00 + m0 * t00, a01 + m0 * t01, a02 + m0 * t02)
    w1 = (a10 + m1 * t10, a11 + m1 * t11, a12 + m1 * t12)
    G = ((_dot(MA[0], w0), _dot(MA[0], w1)), (_dot(MA[1], w0), _dot(MA[1], w1)))
    ok = abs(_det2_one(G)) > DET_EPS * abs(_det2_one(S)) + 1e-300
    l0, l1 = _solve2_one(G, (rhs0, rhs1))
    p0, p1, p2 = _mv(mi, (w0[0] * l0 + w1[0] * l1, w0[1] * l0 + w1[1] * l1,
                          w0[2] * l0 + w1[2] * l1))
    p0, p1, p2 = s0 - p0, s1 - p1, s2 - p2
    keeps = ((g0 == 0.0 or (t00 * p0 + t01 * p1 + t02 * p2) * g0 > -SLIP_EPS * sc0)
             and (g1 == 0.0 or (t10 * p0 + t11 * p1 + t12 * p2) * g1 > -SLIP_EPS * sc1))
    big = max(abs(l0), abs(l1)) + 1e-300
    return (l0, l1), ok and keeps, l0 >= -1e-12 * big and l1 >= -1e-12 * big


def _stick_bound_one(rows, tangents, F, mu):
    """_stick_bound for one instance: (kappa, empty); kappa inf where unbounded."""
    cols = (rows[0], rows[1], tangents[0], tangents[1])
    trip = lambda x, y, z: _dot(x, _cross(y, z))
    null = (trip(cols[1], cols[2], cols[3]), -trip(cols[0], cols[2], cols[3]),
            trip(cols[0], cols[1], cols[3]), -trip(cols[0], cols[1], cols[2]))
    BBt = [[sum(c[i] * c[j] for c in cols) for j in range(3)] for i in range(3)]
    y = _solve3_one(BBt, F)
    part = tuple(_dot(c, y) for c in cols)
    c0 = (part[0], part[1], mu * part[0] - part[2], mu * part[1] - part[3],
          mu * part[0] + part[2], mu * part[1] + part[3])
    c1 = (null[0], null[1], mu * null[0] - null[2], mu * null[1] - null[3],
          mu * null[0] + null[2], mu * null[1] + null[3])
    scale = max(abs(v) for v in null) + 1e-300
    floor = -1e-9 * (max(abs(v) for v in part) + 1e-300)
    lo, hi, empty = -math.inf, math.inf, False
    for a, b in zip(c0, c1):
        if abs(b) <= 1e-12 * scale:
            empty = empty or a < floor
        elif b > 0.0:
            lo = max(lo, -a / b)
        else:
            hi = min(hi, -a / b)
    empty = empty or lo > hi
    if empty or not (math.isfinite(lo) and math.isfinite(hi)):
        return math.inf, empty
    dn = null[0] - null[1]
    cross = (part[1] - part[0]) / dn if abs(dn) > 1e-300 else lo
    cross = min(max(cross, lo), max(lo, hi))
    worst = lambda s: max(part[0] + s * null[0], part[1] + s * null[1])
    return min(worst(lo), worst(hi), worst(cross)), False


def _well_posed_one(S, rcond):
    a, b, d = S[0][0], S[0][1], S[1][1]
    mid, rad = 0.5 * (a + d), math.sqrt((0.5 * (a - d)) ** 2 + b * b)
    return mid - rad > rcond * (mid + rad)


def _det2_one(M):
    return M[0][0] * M[1][1] - M[0][1] * M[1][0]


def _solve2_one(M, b):
    det = _det2_one(M)
    if det == 0.0:
        return (0.0, 0.0)
    return ((M[1][1] * b[0] - M[0][1] * b[1]) / det, (M[0][0] * b[1] - M[1][0] * b[0]) / det)


def _solve3_one(M, b):
    """Cramer's rule for a 3x3 system (B B^T: rank 3 where the stick bound is taken)."""
    det = _dot(M[0], _cross(M[1], M[2]))
    cols = list(zip(*M))
    out = []
    for k in range(3):
        c = list(cols)
        c[k] = b
        out.append(_dot(c[0], _cross(c[1], c[2])) / det)
    return tuple(out)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _mass_one(imp, alpha):
    """The part's mass matrix in q at one angle: [[m, 0, -m Y], [0, m, m X], [-m Y, m X, I_b]]
    with (X, Y) = R(alpha) cog (impact.inverse_mass's inverse)."""
    c, s = math.cos(alpha), math.sin(alpha)
    gx, gy = imp.cog
    X, Y = c * gx - s * gy, s * gx + c * gy
    m = imp.m
    return ((m, 0.0, -m * Y), (0.0, m, m * X), (-m * Y, m * X, imp.inertia))
