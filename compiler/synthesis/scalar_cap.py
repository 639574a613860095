"""The approach-speed cap and the manifold projection for ONE configuration, in Python
floats: approach.speed_cap and ContactModel.project with the same answers
(tests/test_scalar_geometry.py), for the online sources and the executor's regain move
(runtime/), where a numpy call per pair would cost more than the decision.
"""
from __future__ import annotations

import math

import numpy as np

from compiler.synthesis.approach import BEHIND, MISS, NO_CAP, PINNED
from compiler.synthesis.approach import speed_cap as _speed_cap_batch
from compiler.synthesis.impact import Kept, landing_force_rate
from compiler.synthesis.wedge_scalar import (KeptSide, contact_point, landing_two_point,
                                             static_wedge_one, tangent_row)

from compiler.synthesis.scalar_geometry import geometry

def cap_one(geom, marking, q, qd, touch_speed, brake_time, pairs=None, force=True,
            ceiling=NO_CAP) -> float:
    """approach.speed_cap for one configuration q and unit-speed command qd (3-tuples),
    as min(cap, ceiling): a caller that will never command more than `ceiling` (mm/s)
    gets the same speed, and the pairs too far to matter below it are not examined."""
    wv, fs = geom.cap_plan(marking, pairs)
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    px, py, ad = qd
    behind = -BEHIND
    pinned = sum(1 for p in marking if p in geom.index) >= PINNED
    hits = []                      # (distance mm, closing rate, pair, point speed^2) ahead
    for (v0, v1), surfaces in wv:                 # a workpiece vertex, rotated once
        Rv0, Rv1 = c * v0 - s * v1, s * v0 + c * v1
        P0, P1 = x + Rv0, y + Rv1
        w0, w1 = -(px + ad * -Rv1), -(py + ad * Rv0)
        for d0, d1, u0, u1, n0, n1, L, i in surfaces:
            e0, e1 = P0 - d0, P1 - d1
            t = (e0 * u0 + e1 * u1) / L
            if 0.0 <= t <= 1.0:
                rate = w0 * n0 + w1 * n1
                if rate <= 1e-9:
                    continue
                dist = e0 * n0 + e1 * n1
            else:
                line = e0 * n0 + e1 * n1
                if line <= behind:                  # behind the line: never closing
                    continue
                tc = L if t > 1.0 else 0.0
                r0, r1 = e0 - tc * u0, e1 - tc * u1
                dist = math.sqrt(r0 * r0 + r1 * r1)
                den = dist if dist > 1e-300 else 1e-300
                h0, h1 = r0 / den, r1 / den
                rate = w0 * h0 + w1 * h1
                if pinned and line > 0.0 and dist - line > 1e-9:
                    dist, rate = _beside_the_end(dist, line, h0, h1, n0, n1, w0, w1, rate, L)
                if rate <= 1e-9:
                    continue
            if dist > behind:
                hits.append((dist, rate, i, w0 * w0 + w1 * w1))
    for (d0, d1, u0, u1, n0, n1, L), vertices in fs:   # a workpiece surface, rotated once
        U0, U1 = c * u0 - s * u1, s * u0 + c * u1
        N0, N1 = c * n0 - s * n1, s * n0 + c * n1
        D0, D1 = x + (c * d0 - s * d1), y + (s * d0 + c * d1)
        for v0, v1, i in vertices:
            e0, e1 = v0 - D0, v1 - D1
            t = (e0 * U0 + e1 * U1) / L
            if 0.0 <= t <= 1.0:
                C0, C1 = D0 + t * L * U0, D1 + t * L * U1
                w0, w1 = px + ad * -(C1 - y), py + ad * (C0 - x)
                rate = w0 * N0 + w1 * N1
                if rate <= 1e-9:
                    continue
                dist = e0 * N0 + e1 * N1
            else:
                line = e0 * N0 + e1 * N1
                if line <= behind:                  # behind the line: never closing
                    continue
                tc = L if t > 1.0 else 0.0
                C0, C1 = D0 + tc * U0, D1 + tc * U1
                w0, w1 = px + ad * -(C1 - y), py + ad * (C0 - x)
                r0, r1 = e0 - tc * U0, e1 - tc * U1
                dist = math.sqrt(r0 * r0 + r1 * r1)
                den = dist if dist > 1e-300 else 1e-300
                h0, h1 = r0 / den, r1 / den
                rate = w0 * h0 + w1 * h1
                if pinned and line > 0.0 and dist - line > 1e-9:
                    dist, rate = _beside_the_end(dist, line, h0, h1, N0, N1, w0, w1, rate, L)
                if rate <= 1e-9:
                    continue
            if dist > behind:
                hits.append((dist, rate, i, w0 * w0 + w1 * w1))
    cap = ceiling
    near = [] if force and geom.impedance is not None else None  # (distance term, pair)
    for dist, rate, i, _ in hits:
        dpos = dist if dist > 0.0 else 0.0
        allowed = (touch_speed + dpos / brake_time) / rate
        if allowed < cap:
            cap = allowed
        if near is not None:
            near.append((dpos / (brake_time * rate), i))
    if geom.mu > 0.0 and hits:
        held = geom.sorted_pairs(marking)
        if len(held) == 1:
            cap = _wedge_cap_one(geom, held[0], q, hits, cap, touch_speed, brake_time)
    if near:
        cap = _force_cap_one(geom, marking, q, qd, near, cap)
    return cap


def _wedge_cap_one(geom, k, q, hits, cap, touch_speed, brake_time):
    """approach._wedge_cap for one configuration and the one kept pair k: a pair ahead
    (hits: distance, rate, pair, the point's squared speed per unit command) that would land
    in a two-point wedge with k is capped at its contact point's full speed."""
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    kept = None
    for dist, _, i, speed2 in hits:
        full = (touch_speed + (dist if dist > 0.0 else 0.0) / brake_time) / max(
            math.sqrt(speed2), 1e-300)
        if full >= cap:
            continue
        if kept is None:
            a0 = _closing_row(geom, k, c, s, x, y)
            kept = (a0, tangent_row(a0, contact_point(geom, k, c, s, x, y)))
        a1 = _closing_row(geom, i, c, s, x, y)
        if static_wedge_one((kept[0], a1), (kept[1], tangent_row(
                a1, contact_point(geom, i, c, s, x, y))), geom.mu):
            cap = full
    return cap


def _beside_the_end(dist, line, h0, h1, n0, n1, w0, w1, rate, L):
    """approach.beside_the_end for one pair beyond its segment's end (length L), in front
    of its line (r_hat (h0, h1), normal n, V (w0, w1)): (dist, rate), the rate 0.0 where it
    passes beside the segment, the line's distance and rate where it lands on the face."""
    cos = h0 * n0 + h1 * n1
    t0, t1 = h0 - cos * n0, h1 - cos * n1
    norm = math.sqrt(t0 * t0 + t1 * t1)
    norm = norm if norm > 1e-300 else 1e-300
    t0, t1 = t0 / norm, t1 / norm
    past = dist * norm
    toward = w0 * n0 + w1 * n1
    if toward > 1e-9:
        at = past - (w0 * t0 + w1 * t1) * line / toward
        if at > MISS or at < -L - MISS:
            return dist, 0.0
        if -MISS > at > MISS - L:
            return line, toward
        return dist, rate
    return (dist, 0.0) if line > MISS else (dist, rate)


def _force_cap_one(geom, marking, q, qd, near, cap):
    """approach._force_cap for one configuration: the pairs whose distance term is below
    the closing-speed cap, nearest first, each lowered to impact.py's force bound."""
    imp = geom.impedance
    x, y, al = q
    c, s = math.cos(al), math.sin(al)
    kept = side = None
    for far, i in sorted(near):
        if far >= cap:
            break
        if kept is None:
            held = geom.sorted_pairs(marking)
            kept = Kept.of(imp, [_closing_row(geom, k, c, s, x, y) for k in held], qd, al)
            two_point = len(held) == 1 and imp.mu > 0.0
        row = _closing_row(geom, i, c, s, x, y)
        if two_point:         # one kept contact: the law with friction (wedge.py)
            if side is None:
                side = KeptSide.of(imp, kept.rows[0], tangent_row(
                    kept.rows[0], contact_point(geom, held[0], c, s, x, y)), qd, al, imp.mu)
            kappa = landing_two_point(side, row, tangent_row(
                row, contact_point(geom, i, c, s, x, y)), kept)
        else:
            kappa = landing_force_rate(kept, row)
        if kappa > 0.0:
            bound = imp.limit / kappa + far
            if bound < cap:
                cap = bound
    return cap


def _closing_row(geom, i, c, s, x, y):
    """Pair i's closing speed per q-dot: minus its segment-distance gradient."""
    _, g = geom.segment(i, c, s, x, y)
    return (-g[0], -g[1], -g[2])


def speed_cap(model, marking, Q, qdot, touch_speed: float, brake_time: float,
              pairs=None) -> np.ndarray:
    """approach.speed_cap, scalar for one configuration (the online controllers' cap)."""
    Q = np.asarray(Q, float)
    if Q.size != 3:
        return _speed_cap_batch(model, marking, Q, qdot, touch_speed, brake_time, pairs)
    (q,) = Q.reshape(1, 3).tolist()
    (qd,) = np.asarray(qdot, float).reshape(1, 3).tolist()
    if type(marking) is not frozenset:
        marking = frozenset(marking)
    return np.array([cap_one(geometry(model), marking, q, qd, touch_speed, brake_time,
                             pairs)])


def project_one(geom, marking, q, iters: int = 8):
    """ContactModel.project for one configuration q (3-tuple): q moved onto the contact
    manifold of `marking` by the same Gauss-Newton steps (x and y for one or two pairs, the
    minimum-norm step in (x, y, l alpha) for three or more). Returns a 3-tuple."""
    x, y, al = q
    if not marking:
        return (x, y, al)
    idx = geom.sorted_pairs(marking)
    tol = geom.tol_h
    c, s = math.cos(al), math.sin(al)
    for _ in range(iters):
        ev = [geom.evaluate(i, c, s, x, y) for i in idx]
        if max(abs(e[0]) for e in ev) < tol:
            break
        if len(idx) == 1:                        # closed form: a h / |a|^2
            h, a = ev[0][0], ev[0][1]
            k = h / max(a[0] * a[0] + a[1] * a[1], 1e-300)
            x, y = x - a[0] * k, y - a[1] * k
        elif len(idx) == 2:
            dx, dy = _solve_2x2(ev[0][1], ev[1][1], ev[0][0], ev[1][0])
            x, y = x - dx, y - dy
        else:
            lev = geom.lever
            aw = np.array([(e[1][0], e[1][1], e[1][2] / lev) for e in ev])
            step = np.linalg.pinv(aw) @ np.array([e[0] for e in ev])
            x, y, al = x - step[0], y - step[1], al - step[2] / lev
            c, s = math.cos(al), math.sin(al)
    return (x, y, al)


def _solve_2x2(a, b, ha, hb):
    """contact._solve_2x2 for one system [a_xy; b_xy] x = (ha, hb)."""
    A00, A01, A10, A11 = a[0], a[1], b[0], b[1]
    det = A00 * A11 - A01 * A10
    scale = max(max(abs(A00), abs(A01), abs(A10), abs(A11)) ** 2, 1e-300)
    if abs(det) > 1e-9 * scale:
        return (A11 * ha - A01 * hb) / det, (A00 * hb - A10 * ha) / det
    x = np.linalg.pinv(np.array([[A00, A01], [A10, A11]])) @ np.array([ha, hb])
    return float(x[0]), float(x[1])


def project(model, marking, q, iters: int = 8) -> np.ndarray:
    """model.project(marking, q[None])[0] for one q (3,): the online source's projection."""
    q = np.asarray(q, float).reshape(3)
    if not marking:
        return q.copy()
    return np.array(project_one(geometry(model), marking, q.tolist(), iters))
