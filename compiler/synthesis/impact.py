"""The contact force a new contact will meet: its impact and the wrist's squeeze after it.

The approach-speed cap (approach.py) bounds how fast a pair may close. The force that
follows a new contact is not the closing speed's alone. When pair j lands at q while the
robot follows the unit command u at speed V, the part stops along the constraint rows A
of the marking's pairs and j (kept contacts assumed to hold), and for the loop's reaction
time T (the robot interface delay plus a control tick: the robot still moves at V u) two
forces act on the contacts, both linear in V:

    impulse:  lambda_imp = S^-1 (rate_j V e_j) / tau          S = A M^-1 A^T
    squeeze:  lambda_sq  = S^-1 A M^-1 (C + K T) u V

M is the part's mass matrix in q = (x, y, alpha) of frame b, K and C the wrist's stiffness
and damping (diagonal in x, y, alpha, as runtime/world.py applies them), tau the damage
criterion's averaging window (1 ms). Per unit speed, kappa_j = max_i (lambda_imp +
lambda_sq)_i is the largest contact force (N) per mm/s of command speed, and the cap asks
kappa_j V <= IMPACT_SHARE * damage_force at contact, relaxed by distance as the
closing-speed bound is:

    V <= IMPACT_SHARE * damage_force / kappa_j + d / (brake_time * rate_j).

For a point mass meeting one surface kappa is m / tau + c + k T per unit closing speed:
the momentum term alone (the default touch speed's model) misses the wrist's damping and
spring, which for a 0.1 kg part on the default wrist add 46 N s/m (31 of damping, 15 of
spring over 3 ms) to the momentum's 100. With a contact kept, the squeeze acts through
the lever the kept contact makes: at the single peg's pivot on corner 2 onto the right
wall ({2-h} -> {2-h, b-6}, seed 16 at 150 cm/s) the model gives 3-7 N of impulse and
26-34 N of squeeze.

numpy only.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from compiler.model import geometry

IMPACT_WINDOW = 1e-3     # s: the damage criterion's force average (runtime.world.peak_window)
IMPACT_SHARE = 0.5       # fraction of the damage force a landing may reach
PINV_RCOND = 1e-2        # S's eigenvalues below this share of its largest are dropped: the
#                          rigid split of force between near-dependent rows is ill-posed


class Impedance(NamedTuple):
    """The part and its wrist in q-coordinates (kg, mm, rad, s)."""

    m: float               # kg
    cog: tuple             # (mm, mm): centre of gravity in frame b
    inertia: float         # kg mm^2 about frame b's origin
    k: float               # kg/s^2 (= N/m): wrist stiffness in x and y
    kr: float              # kg mm^2/s^2 per rad: angular stiffness
    c: float               # kg/s: wrist damping in x and y
    cr: float              # kg mm^2/s per rad: angular damping
    reaction: float        # s: the robot keeps its command this long after a contact
    limit: float           # N: IMPACT_SHARE * damage_force, the force a landing may reach
    mu: float = 0.0        # Coulomb friction: the two-point landings' law (wedge.py)


def mass_properties(task):
    """(centre of gravity in frame b (mm), moment of inertia about it (kg mm^2)): uniform
    density over the workpiece polygons, task.inertia moved by the parallel-axis theorem."""
    area, cx, cy = 0.0, 0.0, 0.0
    for poly in task.workpiece.polygons:
        pts = np.array(poly.vertices, float)
        x, y = pts[:, 0], pts[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cr = x * yn - xn * y
        cx += float(np.sum((x + xn) * cr)) / 6.0
        cy += float(np.sum((y + yn) * cr)) / 6.0
        area += geometry.signed_area(pts)
    cog = (cx / area, cy / area)
    return cog, task.inertia - task.mass * (cog[0] ** 2 + cog[1] ** 2)


def wrist_gains(task, wrist=None):
    """(k, kr, c, cr): the wrist's stiffness and damping in pymunk's units (kg/s^2,
    kg mm^2/s^2, kg/s, kg mm^2/s), from `wrist` (default the task's)."""
    w = task.wrist if wrist is None else wrist
    k = w.stiffness * 1e3                               # N/mm -> kg/s^2
    kr = (w.angular_stiffness if w.angular_stiffness is not None
          else w.stiffness * task.lever ** 2) * 1e3     # N mm/rad -> kg mm^2/s^2
    c = 2.0 * w.damping_ratio * math.sqrt(k * task.mass)
    cr = 2.0 * w.damping_ratio * math.sqrt(kr * task.inertia)   # about the grip (frame b)
    return k, kr, c, cr


def impedance(task) -> Impedance:
    cog, _ = mass_properties(task)
    k, kr, c, cr = wrist_gains(task)
    return Impedance(task.mass, cog, task.inertia, k, kr, c, cr, task.reaction_time,
                     IMPACT_SHARE * task.damage_force, float(task.friction))


def impedance_of(model) -> Impedance:
    """The model's task's Impedance, computed once per model."""
    imp = getattr(model, "_impedance", None)
    if imp is None:
        imp = impedance(model.task)
        try:
            model._impedance = imp
        except AttributeError:      # a frozen or slotted model: compute each time
            pass
    return imp


def inverse_mass(imp: Impedance, alpha):
    """(N, 3, 3) M^-1 of the part in q = (x, y, alpha) at angles alpha (N,): closed form of
    [[m, 0, -m Y], [0, m, m X], [-m Y, m X, I_b]] with (X, Y) = R(alpha) cog."""
    alpha = np.asarray(alpha, float)
    c, s = np.cos(alpha), np.sin(alpha)
    gx, gy = imp.cog
    X, Y = c * gx - s * gy, s * gx + c * gy
    m, ib = imp.m, imp.inertia
    ic = ib - m * (gx * gx + gy * gy)          # about the cog (> 0 for a real body)
    # M = T^T diag(m, m, ic) T with T = [[1, 0, -Y], [0, 1, X], [0, 0, 1]] (the cog's
    # velocity from q-dot): M^-1 = T^-1 diag(1/m, 1/m, 1/ic) T^-T, T^-1 = [[1,0,Y],[0,1,-X],[0,0,1]]
    out = np.empty(alpha.shape + (3, 3))
    out[..., 0, 0] = 1.0 / m + Y * Y / ic
    out[..., 0, 1] = out[..., 1, 0] = -X * Y / ic
    out[..., 1, 1] = 1.0 / m + X * X / ic
    out[..., 0, 2] = out[..., 2, 0] = Y / ic
    out[..., 1, 2] = out[..., 2, 1] = -X / ic
    out[..., 2, 2] = 1.0 / ic
    return out


def force_rate(imp: Impedance, A, u, Minv):
    """(E,) N per mm/s of command speed: the largest contact force after the last row of A
    lands, for E instances at once.

    A (E, P, 3): closing rows (closing speed per q-dot) of the kept pairs, then the landing
    pair's; u (E, 3): the unit command; Minv (E, 3, 3). Before the landing the part moves
    at u less what the kept contacts block (u projected onto their tangent space in the
    metric of M): only that motion is stopped by the landing, and only its wrist push is
    new. Rows that depend on one another are solved in the least-squares sense."""
    k = A.shape[1] - 1
    qb = u
    if k:
        Ak = A[:, :k]
        AkM = Ak @ Minv
        Sk = AkM @ np.swapaxes(Ak, -1, -2)
        qb = u - (np.swapaxes(AkM, -1, -2) @ (_pinv_psd(Sk)
                                               @ (Ak @ u[..., None])))[..., 0]
    closing = np.einsum("ei,ei->e", A[:, k], qb)           # the landing pair's closing rate
    AM = A @ Minv                                          # (E, P, 3)
    S = AM @ np.swapaxes(A, -1, -2)                        # (E, P, P), 1/kg
    push = qb * push_gains(imp)                            # (C + K T) q-dot: kg mm/s^2
    rhs = AM @ push[..., None]                             # (E, P, 1)
    rhs[:, k, 0] += closing / IMPACT_WINDOW
    lam = (_pinv_psd(S) @ rhs)[..., 0] * 1e-3   # kg mm/s^2 -> N
    return np.where(closing > 1e-9, np.maximum(lam.max(-1), 0.0), 0.0)


def push_gains(imp: Impedance) -> np.ndarray:
    """(3,) kg/s, kg/s, kg mm^2/s: C + K T, the wrist's push per unit q-dot kept over the
    reaction time T."""
    return np.array([imp.c + imp.k * imp.reaction] * 2 + [imp.cr + imp.kr * imp.reaction])


def _pinv_psd(S):
    """np.linalg.pinv(S, rcond=PINV_RCOND) of stacked symmetric positive semi-definite S
    (E, n, n): closed form for n = 1 and 2 (the common sizes: one or two kept contacts),
    numpy's SVD above."""
    n = S.shape[-1]
    if n == 1:
        a = S[:, 0, 0]
        return np.where(a > 0.0, 1.0 / np.where(a > 0.0, a, 1.0), 0.0)[:, None, None]
    if n != 2:
        return np.linalg.pinv(S, rcond=PINV_RCOND)
    a, b, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    mid, rad = 0.5 * (a + d), np.sqrt((0.5 * (a - d)) ** 2 + b * b)
    big, small = mid + rad, mid - rad
    out = np.zeros_like(S)
    full = small > PINV_RCOND * big
    det = np.where(full, a * d - b * b, 1.0)
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 1] = d / det, -b / det, a / det
    # rank one: v v^T / big, v the unit eigenvector of the larger eigenvalue
    v0, v1 = b, big - a
    swap = np.abs(big - d) > np.abs(big - a)
    v0, v1 = np.where(swap, big - d, v0), np.where(swap, b, v1)
    nv = v0 * v0 + v1 * v1
    one = ~full & (big > 0.0) & (nv > 0.0)
    scale = np.where(one, 1.0 / np.where(one, nv * big, 1.0), 0.0)
    r00, r01, r11 = v0 * v0 * scale, v0 * v1 * scale, v1 * v1 * scale
    out[:, 0, 0] = np.where(full, out[:, 0, 0], r00)
    out[:, 0, 1] = np.where(full, out[:, 0, 1], r01)
    out[:, 1, 1] = np.where(full, out[:, 1, 1], r11)
    out[:, 1, 0] = out[:, 0, 1]
    return out


def force_rate_one(imp: Impedance, rows, u, alpha) -> float:
    """force_rate for one instance in plain floats (the online controllers' and the regain
    move's cap, at every decision): rows (3-tuples, the landing pair's last), u (3-tuple).
    A system too close to singular for the closed forms goes to force_rate itself."""
    return landing_force_rate(Kept.of(imp, rows[:-1], u, alpha), rows[-1])


class Kept(NamedTuple):
    """What force_rate_one needs of the kept pairs, computed once for all the pairs that
    may land at one configuration: M^-1, the kept rows, M^-1 of them, the command less what
    they block (q_b; None if the kept system needs the SVD), (C + K T) q_b, and the kept
    block of S and of the squeeze's right-hand side."""

    imp: Impedance
    alpha: float
    u: tuple
    mi: tuple
    rows: list
    MA: list
    qb: tuple | None
    push: tuple
    S: list
    rhs: list

    @classmethod
    def of(cls, imp: Impedance, rows, u, alpha) -> "Kept":
        mi = _inverse_mass_one(imp, alpha)
        rows = list(rows)
        k = len(rows)
        MA = [_mv(mi, a) for a in rows]
        S = [[_dot(rows[i], MA[j]) for j in range(k)] for i in range(k)]
        qb = u
        if k:
            P = _pinv_small(S)
            if P is None:
                qb = None
            else:
                Au = [_dot(rows[i], u) for i in range(k)]
                y = [sum(P[i][j] * Au[j] for j in range(k)) for i in range(k)]
                qb = tuple(u[r] - sum(MA[i][r] * y[i] for i in range(k)) for r in range(3))
        lin, ang = imp.c + imp.k * imp.reaction, imp.cr + imp.kr * imp.reaction
        push = (0.0, 0.0, 0.0) if qb is None else (qb[0] * lin, qb[1] * lin, qb[2] * ang)
        return cls(imp, alpha, u, mi, rows, MA, qb, push, S, [_dot(m, push) for m in MA])


def landing_force_rate(kept: Kept, row) -> float:
    """force_rate_one for the kept pairs `kept` and the landing pair's closing row: the
    one- and two-row systems (no contact kept, or one) in closed form inline, as they are
    the common ones at every decision."""
    qb = kept.qb
    if qb is None:
        return _force_rate_numpy(kept.imp, kept.rows + [row], kept.u, kept.alpha)
    closing = row[0] * qb[0] + row[1] * qb[1] + row[2] * qb[2]
    if not closing > 1e-9:
        return 0.0
    m = kept.mi
    mj = (m[0][0] * row[0] + m[0][1] * row[1] + m[0][2] * row[2],
          m[1][0] * row[0] + m[1][1] * row[1] + m[1][2] * row[2],
          m[2][0] * row[0] + m[2][1] * row[1] + m[2][2] * row[2])
    p = kept.push
    rj = mj[0] * p[0] + mj[1] * p[1] + mj[2] * p[2] + closing / IMPACT_WINDOW
    sjj = row[0] * mj[0] + row[1] * mj[1] + row[2] * mj[2]
    k = len(kept.rows)
    if k == 0:
        lam = rj / sjj if sjj > 0.0 else 0.0
    elif k == 1:
        r0 = kept.rows[0]
        s01 = r0[0] * mj[0] + r0[1] * mj[1] + r0[2] * mj[2]
        P = _pinv_small([[kept.S[0][0], s01], [s01, sjj]])
        r = kept.rhs[0]
        lam = max(P[0][0] * r + P[0][1] * rj, P[1][0] * r + P[1][1] * rj)
    else:
        S = [list(line) + [_dot(a, mj)] for line, a in zip(kept.S, kept.rows)]
        S.append([line[k] for line in S] + [sjj])
        P = _pinv_small(S)
        if P is None:
            return _force_rate_numpy(kept.imp, kept.rows + [row], kept.u, kept.alpha)
        rhs = kept.rhs + [rj]
        lam = max(sum(P[i][j] * rhs[j] for j in range(k + 1)) for i in range(k + 1))
    lam *= 1e-3                                            # kg mm/s^2 -> N
    return lam if lam > 0.0 else 0.0


def _force_rate_numpy(imp, rows, u, alpha):
    A = np.array(rows, float)[None]
    return float(force_rate(imp, A, np.array([u], float),
                            inverse_mass(imp, np.array([alpha])))[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mv(m, v):
    return (m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2])


def _inverse_mass_one(imp, alpha):
    """inverse_mass at one angle, as nested tuples."""
    c, s = math.cos(alpha), math.sin(alpha)
    gx, gy = imp.cog
    X, Y = c * gx - s * gy, s * gx + c * gy
    ic = imp.inertia - imp.m * (gx * gx + gy * gy)
    im = 1.0 / imp.m
    return ((im + Y * Y / ic, -X * Y / ic, Y / ic),
            (-X * Y / ic, im + X * X / ic, -X / ic),
            (Y / ic, -X / ic, 1.0 / ic))


def _pinv_small(S):
    """_pinv_psd for one symmetric PSD matrix of size 1-3 (lists); None where only the SVD
    can say which rank numpy's pinv would use (size 3 near singular)."""
    n = len(S)
    if n == 1:
        a = S[0][0]
        return [[1.0 / a if a > 0.0 else 0.0]]
    if n == 2:
        a, b, d = S[0][0], S[0][1], S[1][1]
        mid, rad = 0.5 * (a + d), math.sqrt((0.5 * (a - d)) ** 2 + b * b)
        big, small = mid + rad, mid - rad
        if small > PINV_RCOND * big:
            det = a * d - b * b
            return [[d / det, -b / det], [-b / det, a / det]]
        if not big > 0.0:
            return [[0.0, 0.0], [0.0, 0.0]]
        v0, v1 = b, big - a
        if abs(big - d) > abs(big - a):
            v0, v1 = big - d, b
        nv = v0 * v0 + v1 * v1
        if not nv > 0.0:
            return [[0.0, 0.0], [0.0, 0.0]]
        sc = 1.0 / (nv * big)
        return [[v0 * v0 * sc, v0 * v1 * sc], [v0 * v1 * sc, v1 * v1 * sc]]
    (a, b, c), (_, d, e), (_, _, f) = S
    co = (d * f - e * e, c * e - b * f, b * e - c * d)
    det = a * co[0] + b * co[1] + c * co[2]
    lo, hi = _eig_range_sym3(a, b, c, d, e, f)
    if not (hi > 0.0 and lo > PINV_RCOND * hi * (1.0 + 1e-9)):
        return None                   # rank-deficient by pinv's rule, or too near to tell
    return [[co[0] / det, co[1] / det, co[2] / det],
            [co[1] / det, (a * f - c * c) / det, (b * c - a * e) / det],
            [co[2] / det, (b * c - a * e) / det, (a * d - b * b) / det]]


def _eig_range_sym3(a, b, c, d, e, f):
    """(smallest, largest) eigenvalue of [[a, b, c], [b, d, e], [c, e, f]] (trigonometric
    closed form of a symmetric 3x3)."""
    p1 = b * b + c * c + e * e
    q = (a + d + f) / 3.0
    if p1 == 0.0:
        return min(a, d, f), max(a, d, f)
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    B = ((a - q) / p, b / p, c / p, (d - q) / p, e / p, (f - q) / p)
    detB = (B[0] * (B[3] * B[5] - B[4] * B[4]) - B[1] * (B[1] * B[5] - B[4] * B[2])
            + B[2] * (B[1] * B[4] - B[3] * B[2]))
    r = max(-1.0, min(1.0, 0.5 * detB))
    phi = math.acos(r) / 3.0
    e1 = q + 2.0 * p * math.cos(phi)
    e3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return e3, e1


def force_bound(imp: Impedance, kappa, dist, rate, brake_time):
    """mm/s: the speed the force bound allows at distance dist (mm) for force rate kappa."""
    kappa = np.asarray(kappa, float)
    with np.errstate(divide="ignore"):
        base = np.where(kappa > 0.0, imp.limit / np.where(kappa > 0.0, kappa, 1.0), np.inf)
    return base + np.maximum(dist, 0.0) / (brake_time * rate)
