"""The approach-speed cap: how fast a command may be followed at q without a damaging impact.

A new contact is an impact. A 0.5 kg part that closes on the fixture at v and is stopped
within the 1 ms the damage criterion averages over meets a force of m v / 1 ms: at the
paper's 64 cm/s that is 320 N, above any plausible damage limit, whatever the controller.
So a command may be followed at the commanded speed V only while no contact pair closes
fast near contact. For every pair not in the current marking, with d its vertex's distance
to the surface segment (mm) and r its closing rate per unit command speed (the
segment-distance gradient along the unit command), the speed must satisfy

    V r <= touch_speed + d / brake_time,

a closing speed of at most touch_speed at the moment of contact, growing linearly with
distance so the robot can brake in time (a control-barrier-style bound). The brake time is
the loop's, not the wrist's alone: by default (default_brake_time) the robot's
reaction_time plus the wrist's lag over pi / 4, a 45 deg phase margin for the landing's
first-order loop, not below 20 ms. On the dual peg at 150 cm/s (wrench monitor, 30 trials
per point, the wedge rule below on) 20 ms inserts 29, 23 and 9 of 30 with 2, 8 and 12 ms of
interface delay, where 40 ms inserts 29, 30 and 29; 15 ms with 2 ms is too short (25 of 30
with the contact monitor: the part lands at up to 3x the cap it is braking to). So the
tables are compiled for a loop (contact.reaction_time, 3 ms: a 2 ms interface and a 1 kHz
servo; deca run and compare warn on a slower robot): the dual peg's default is 21.6 ms,
0.42 -> 0.34 s at 150 cm/s against the 40 ms of before (the gallery; docs/results.md).
The cap is the largest V that satisfies every pair: it is a property of (marking, q,
command) and is precomputed into the tables with the command, like the command itself.
The default touch_speed keeps the impact force at half the damage limit:
    touch_speed = 0.5 * damage_force * 1 ms / mass.

Which pairs can land at all: a vertex behind its surface's line (more than BEHIND) is not
closing on it, inside the segment's span or beyond its ends (there it could meet the end
only at a convex corner, in front of the corner's other surface, whose own pair bounds
it). With the part pinned to the fixture by two kept contacts (one degree of freedom
left, so where a vertex passes a segment's end is geometry, not belief), a vertex beyond
an end and in front of the line is judged by where its path crosses the line
(beside_the_end): beside the segment it is not landing, on the face it lands at the
rate it nears the line, within MISS of the end it may strike the end and keeps the end's
distance and rate. On the dual peg's descent (leg 1 pinned in hole 1) leg 2's corners
pass hole 2's at 0.1-0.4 mm, closing on hole 2's corner at 1.06 of the speed by the end
rule and reaching leg 2's side at 0.06 of it. At 150 cm/s (30 seeds, contact monitor)
the dual peg's median went 0.493 -> 0.470 s with the behind rule and -> 0.436 s with both.

A landing that closes a two-point wedge (wedge.static_wedge: with one contact kept, the
two contacts' friction cones see each other, Whitney's wedging) stops the contact point
whole, not only its motion along the normal: the part cannot slide on in a wedge. There
the closing rate r is the point's full speed per unit command (_wedge_cap). Why: on the
dual peg, leg 1 slides down hole 1 with e on corner 2 and corner b 0.01-0.1 mm from wall
12, nearly parallel to it, until b touches at 2-3 mm depth, where the pair wedges (it does
not from 4 mm on, friction 0.3). b closes on the wall at 35-50 mm/s, below the touch
speed, but the part moves down at 250-400 mm/s, and that motion stops: 46-82 N on 2-e at
150 cm/s, the peak force of 7 of 8 runs traced (seeds 0-7; seed 1's, 71 N, is e landing
on corner 2), and each of the 6 damaging landings in 30 (100-115 N) with a 30 ms brake
time, once read as the wrist's lag. With the rule: 30 of 30 at 30 ms; at 40 ms the median
peak 71 -> 57 N and the median time 0.413 -> 0.419 s (the commands: docs/results.md, the
brake time's real limit).

numpy only (the online controller evaluates it at every decision).
"""
from __future__ import annotations

import numpy as np

from compiler.model import geometry
from compiler.model.contact import closing_rate
from compiler.synthesis.impact import (IMPACT_SHARE, IMPACT_WINDOW, force_bound, force_rate,
                                       impedance_of, inverse_mass, wrist_gains)
from compiler.synthesis.wedge import (contact_rows, contact_rows_at, static_wedge,
                                      two_point_force_rate)

BLOCK = 2048             # configurations per block (all pairs at once: (pairs, BLOCK) arrays
#                          that stay in cache; 4096 was 10% slower)
NO_CAP = np.inf
STORED_CAP = 1.0e5       # mm/s: "no cap" as stored in a table (finite, so it interpolates)
BEHIND = 0.05            # mm: a pair this far behind its surface's line is not approaching
PINNED = 2               # kept contacts that pin the part's pose to the fixture up to one
#                          degree of freedom: then where a vertex passes a segment's end is
#                          geometry, not belief (beside_the_end)
BRAKE_FLOOR = 0.02       # s: the shortest default brake time (default_brake_time)
MISS = 0.1               # mm: a vertex passing this close to a segment's end may strike it


def default_brake_time(task) -> float:
    """s: the brake time for a task whose brake_time is not given: the loop's effective
    delay -- the robot's reaction_time plus the wrist's lag, the slower axis' 2 zeta /
    omega_n = c / k -- over pi / 4, and not below BRAKE_FLOOR.

    Why: V r <= touch_speed + d / brake_time closes each landing as a first-order loop of
    bandwidth 1 / brake_time, and the delay and the wrist's lag take a phase of
    (delay + lag) / brake_time from it at that bandwidth; pi / 4 of it leaves a 45 deg
    margin. On the dual peg (lag 14 ms; wrench monitor, 0.5 N, 3 angles x 10, 100 us
    decisions) that is 21.6 ms for a 2 ms interface (reaction 3 ms: 30 and 30 of 30 at 37
    and 150 cm/s), 29.3 ms for 8 ms (30, 30); the brake times below it failed where it
    was measured: 15 ms with 2 ms (25 of 30, the part landing at up to 3x its cap, a phase
    margin of 25 deg), 20 ms with 8 ms (29, 23). BRAKE_FLOOR: below 20 ms no task was
    measured; at 20 ms every gallery task inserts >= 29 of 30 at 10, 37 and 150 cm/s with
    both monitors (with the regain brake, runtime/regain.py: without it three light parts
    that start at rest were damaged under the wrench monitor)."""
    k, kr, c, cr = wrist_gains(task)
    lag = max(c / k if k > 0.0 else np.inf, cr / kr if kr > 0.0 else np.inf)  # inf: no spring
    return max(BRAKE_FLOOR, (task.reaction_time + lag) / (np.pi / 4.0))


def default_touch_speed(damage_force: float, mass: float) -> float:
    """mm/s: the closing speed whose stop within IMPACT_WINDOW costs IMPACT_SHARE of the
    damage force (N) on a part of `mass` kg."""
    return IMPACT_SHARE * damage_force * IMPACT_WINDOW / mass * 1e3


def speed_cap(model, marking, Q, qdot, touch_speed: float, brake_time: float,
              pairs=None, force: bool = True) -> np.ndarray:
    """(N,) mm/s: the largest speed at which the unit-speed commands qdot (N, 3; mm/s, mm/s,
    rad/s per mm/s of speed) may be followed at Q (N, 3), for the pairs not in `marking`.
    NO_CAP where nothing closes.

    pairs: the labels to check (default all). The compiler passes the pairs of the
    realizable markings: a pair in none of them can never become active (something else
    touches first), and checking 21 pairs instead of 136 makes the cap 6x cheaper."""
    Q = np.atleast_2d(np.asarray(Q, float))
    qdot = np.atleast_2d(np.asarray(qdot, float))
    allowed_labels = set(model.labels if pairs is None else pairs)
    checked = [k for k, lab in enumerate(model.labels) if lab in allowed_labels]
    apart = np.array([model.labels[k] not in marking for k in checked], bool)[:, None]
    cap = np.full(len(Q), NO_CAP)
    if not apart.any():
        return cap
    kept = sorted(model.index[p] for p in marking if p in model.index)
    force = force and model.task.force_bound
    length = model.segment_lengths(checked)[:, None] if len(kept) >= PINNED else None
    for s in range(0, len(Q), BLOCK):
        # (pairs, configurations); the marking's pairs are left out by the mask
        geom = model.closing_geometry(Q[s:s + BLOCK], which=checked)
        miss = False
        if len(kept) >= PINNED:
            geom, miss = beside_the_end(geom, qdot[s:s + BLOCK], length, MISS)
        dist, rate = geom.dist, closing_rate(geom, qdot[s:s + BLOCK])
        allowed = (touch_speed + np.maximum(dist, 0.0) / brake_time) / np.maximum(rate, 1e-300)
        # a vertex behind the surface's line is not closing on it. Projecting inside the
        # segment, it is on the far side of the body (or the cone rule rules the pair out);
        # beyond an end, it can meet that end only at a convex corner, from in front of the
        # corner's other surface, whose pair bounds the landing (the dual peg's corner a
        # sliding along 10 toward corner 2 is behind 13 and 2 behind e: they had capped
        # the slide at 136-260 mm/s, where corner 2 on the tip n allows 280-330)
        closing = (rate > 1e-9) & (geom.line > -BEHIND) & apart & ~miss
        allowed = np.where(closing, allowed, NO_CAP)
        if len(kept) == 1 and model.task.friction > 0.0:
            _wedge_cap(model, kept, Q[s:s + BLOCK], qdot[s:s + BLOCK], geom, dist, closing,
                       allowed, touch_speed, brake_time)
        if force:
            _force_cap(model, kept, checked, Q[s:s + BLOCK], qdot[s:s + BLOCK], geom, dist,
                       rate, closing, allowed, brake_time)
        cap[s:s + BLOCK] = allowed.min(0)
    return cap


def beside_the_end(geom, qdot, length, margin):
    """(geometry, miss): the pairs whose vertex projects beyond an end of the segment, in
    front of its line, classified by where its path along the unit command qdot (N, 3)
    crosses that line (to first order: the command's velocity at q held).

    - more than `margin` beyond the end (or beyond the other end: a path nearly along
      the line that passes over the whole segment), or never within `margin` of the
      line: it passes beside the segment (True in miss, (P, N));
    - more than `margin` inside the segment (length (P, 1) mm): it lands on its face, so its
      distance and direction become the line's (h, n) -- the landing's closing rate is
      the rate at which it nears the line, not the end (the dual peg's corner 7 reaching
      leg 2's side h at a few degrees: 0.05-0.1 of the speed, where the end's was 1.1);
    - within `margin` of the end either way: unchanged (it may strike the end itself).
    """
    qd = np.atleast_2d(qdot)
    # V: the velocity along which the distance shrinks (closing_rate is V . r_hat)
    V0 = geom.sign * (qd[:, 0] + qd[:, 2] * geom.l0)
    V1 = geom.sign * (qd[:, 1] + qd[:, 2] * geom.l1)
    n0, n1 = geom.n0, geom.n1
    outside = (geom.dist - geom.line > 1e-9) & (geom.line > 0.0)
    cos = geom.h0 * n0 + geom.h1 * n1                  # r_hat . n = line / dist
    t0, t1 = geom.h0 - cos * n0, geom.h1 - cos * n1    # r_hat's part along the segment,
    norm = np.maximum(np.sqrt(t0 * t0 + t1 * t1), 1e-300)   # pointing out past the end
    t0, t1 = t0 / norm, t1 / norm
    past = geom.dist * norm                            # mm beyond the end
    toward = V0 * n0 + V1 * n1                         # the rate it nears the line
    along = V0 * t0 + V1 * t1                          # the rate it nears the end's normal
    with np.errstate(divide="ignore", invalid="ignore"):
        at = past - along * geom.line / np.where(toward > 1e-9, toward, 1.0)  # mm past
    over = at < -length - margin                       # past the other end too
    miss = outside & np.where(toward > 1e-9, (at > margin) | over, geom.line > margin)
    face = outside & (toward > 1e-9) & (at < -margin) & (at > margin - length)
    if face.any():
        geom = geom._replace(dist=np.where(face, geom.line, geom.dist),
                             h0=np.where(face, n0, geom.h0), h1=np.where(face, n1, geom.h1))
    return geom, miss


def _force_cap(model, kept, checked, Q, U, geom, dist, rate, closing, allowed, brake_time):
    """Lower `allowed` (pairs, N) in place to the force bound (impact.py) where it can
    decide the cap: the bound is at least d / (brake_time rate), so a pair whose distance
    term alone exceeds the closing-speed cap of its configuration is left out (exactly)."""
    cap = allowed.min(0)
    far = np.maximum(dist, 0.0) / (brake_time * np.maximum(rate, 1e-300))
    pj, n = np.nonzero(closing & (far < cap[None]))
    if not len(n):
        return
    imp = impedance_of(model)
    # closing rows = -gradient of the segment distance, per configuration: the kept pairs'
    # at each configuration used, the landing pair's at its own only
    used = np.zeros(len(Q), bool)
    used[n] = True
    at = np.flatnonzero(used)                                     # the configurations used
    where = (np.cumsum(used) - 1)[n]                              # n's row among them
    Qa = Q[at]
    Minv = inverse_mass(imp, Q[n, 2])
    if len(kept) == 1 and imp.mu > 0.0:
        # one kept contact: the two-point law with friction (wedge.py), closing and slip
        # rows from the closing geometry (the closing rows are the segment gradients')
        A_kept, T_kept = contact_rows(model.closing_geometry(Qa, which=kept))
        A_land, T_land = contact_rows_at(geom, pj, n)
        A = np.stack([A_kept[0, where], A_land], 1)
        T = np.stack([T_kept[0, where], T_land], 1)
        kappa, _ = two_point_force_rate(imp, A, T, U[n], Minv, imp.mu)
    else:
        R = geometry.rotation(Qa[:, 2])
        if kept:
            rows_kept = -model.segment_gradients(Qa, which=kept)[1]  # (N', k, 3)
        else:
            rows_kept = np.zeros((len(at), 0, 3))
        land = -model.pair_gradients(Qa[where], np.asarray(checked)[pj], R[where])  # (E, 3)
        A = np.concatenate([rows_kept[where], land[:, None, :]], 1)  # (E, k + 1, 3)
        kappa = force_rate(imp, A, U[n], Minv)
    allowed[pj, n] = np.minimum(allowed[pj, n], force_bound(imp, kappa, dist[pj, n],
                                                            rate[pj, n], brake_time))


def _wedge_cap(model, kept, Q, U, geom, dist, closing, allowed, touch_speed, brake_time):
    """Lower `allowed` (pairs, N) in place where a closing pair would land in a two-point
    wedge with the one kept contact: its closing rate becomes its contact point's speed
    (the module docstring). Only pairs whose full-speed bound is below their
    configuration's cap so far are tested for the wedge (the bound is never above the
    plain one: the point's speed is at least its closing rate)."""
    pj, n = np.nonzero(closing)
    if not len(n):
        return
    V0 = U[n, 0] + U[n, 2] * geom.l0[pj, n]
    V1 = U[n, 1] + U[n, 2] * geom.l1[pj, n]
    full = (touch_speed + np.maximum(dist[pj, n], 0.0) / brake_time) / np.maximum(
        np.sqrt(V0 * V0 + V1 * V1), 1e-300)
    lower = full < allowed.min(0)[n]
    if not lower.any():
        return
    pj, n, full = pj[lower], n[lower], full[lower]
    at, where = np.unique(n, return_inverse=True)   # the kept pair's rows once per configuration
    A_kept, T_kept = contact_rows(model.closing_geometry(Q[at], which=kept))
    A_land, T_land = contact_rows_at(geom, pj, n)
    wedged = static_wedge(np.stack([A_kept[0, where], A_land], 1),
                          np.stack([T_kept[0, where], T_land], 1), float(model.task.friction))
    allowed[pj[wedged], n[wedged]] = full[wedged]
