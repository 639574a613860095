"""How hard and how fast a command may meet a contact: two rules of the executor
(runtime/executor.py) for a part whose pose is only estimated and whose wrist is compliant.

spread_cap  The approach-speed cap's bound V r <= touch_speed + d / brake_time
            (compiler/synthesis/approach.py) with every distance d shortened by the
            estimate's spread m along the move (Localiser.margin, mm in u-space) is the cap
            less m / brake_time, never below the touch speed (the bound at d = 0). Looking
            the cap up m further along instead jumps past a contact nearer than m and reads
            no cap there (a wide calibration box then regained faster than a narrow one:
            299 against 270 mm/s).

wind_up     A velocity command into a contact winds the compliant wrist up by its
            stiffness per mm of travel; over a long slide (an edge the calibration error
            moved further away) the stored force, released when the contact is lost, lands
            the part on the next one above the damage limit. A command loses its component
            into each contact whose normal carries more than the preload of the wrist
            wrench. Only along the contacts' normals: along the motion the wrist also pulls
            against friction and accelerates the part, and that is not wind-up (applied to
            the whole wrench, the rule stopped the dual peg's first slide at 150 cm/s and it
            later landed at 430 N).

Scalar Python on the contact model's scalar geometry (compiler/synthesis/scalar.py), like
the rest of the decision.
"""
from __future__ import annotations

from math import cos, sin, sqrt

PRELOAD = 0.15       # x damage force: the wrist force along a contact's normal beyond
#                      which a command stops pressing into it (the dual peg at +-5 mm,
#                      150 cm/s: 48/60 without the rule, 56/60 at 0.25, 58/60 at 0.15)


def spread_cap(cap: float, margin: float, task) -> float:
    """mm/s: the approach-speed cap `cap` for contacts up to `margin` mm (u-space) nearer
    than estimated along the move (task: its touch_speed, mm/s, and brake_time, s)."""
    if margin <= 0.0:
        return cap
    shifted = cap - margin / task.brake_time
    floor = task.touch_speed if task.touch_speed < cap else cap
    return shifted if shifted > floor else floor


def wind_up(geom, marking, q, u, wrench, lever: float, preload: float | None) -> tuple:
    """The unit command u (u-space) without its component into each pair of `marking`
    whose normal carries more than `preload` N of the wrist wrench (N, N, N mm; moments
    divided by the lever); pairs in sorted order, each projection taken in turn. None or
    a wrench within the preload: u unchanged."""
    ux, uy, ua = u
    if preload is None:
        return ux, uy, ua
    wx, wy, wa = wrench[0], wrench[1], wrench[2] / lever
    if wx * wx + wy * wy + wa * wa <= preload * preload:
        return ux, uy, ua
    c, s, x, y = cos(q[2]), sin(q[2]), float(q[0]), float(q[1])
    for p in sorted(marking):
        i = geom.index.get(p)
        if i is None:
            continue
        a = geom.evaluate(i, c, s, x, y)[1]            # dh/dq: away from the contact
        n0, n1, n2 = a[0], a[1], a[2] / lever
        norm = sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if norm < 1e-9:
            continue
        n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
        into = ux * n0 + uy * n1 + ua * n2               # < 0: pressing into it
        if into < 0.0 and -(wx * n0 + wy * n1 + wa * n2) > preload:
            ux, uy, ua = ux - into * n0, uy - into * n1, ua - into * n2
    return ux, uy, ua
