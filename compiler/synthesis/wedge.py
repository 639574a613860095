"""The wedging law: the contact forces when a landing closes a two-point contact, with friction.

impact.py splits the wrist's push between the contacts as if they were frictionless. With
Coulomb friction (coefficient mu) each contact's force on the part is -lambda_i W_i, with

    W_i = A_i + mu sigma_i T_i        (generalized: q = (x, y, alpha) of frame b)

A_i the closing row (the contact point's velocity toward the other body per q-dot), T_i the
tangent row (its slip along the surface) and sigma_i the sign of the slip, friction opposing
it. Three regimes follow, decided per instance:

- **slide**: the contacts hold and slip, sigma from the motion the landing leaves. The
  accelerations along A vanish: G lambda = rhs with G = A M^-1 W^T (not S = A M^-1 A^T),
  rhs as impact.force_rate's (the wrist's push over the reaction time, and the landing's
  impulse over the damage window). The solution counts if lambda >= 0 and the slip after
  the impulse keeps the sign assumed. Against pymunk (the friction fit, mu = 0.5, pushed
  down in two-point contact at depths 5.5-16 mm): within 1.7 % of the simulated normal
  forces, where the frictionless split was 8-84 % above them (6.5-16 mm; 130-150 % at
  5.5 mm).
- **stick**: the sliding solution is inconsistent, so friction holds the part and the
  contacts absorb the whole push (and the momentum, if the impulse cannot slide either):
  A^T lambda + T^T f = F with |f_i| <= mu lambda_i. Three equations and four unknowns: a
  segment of solutions. Which one the contacts take is set by the history, not by F; the
  law takes the one whose largest normal force is smallest, the least the contacts must
  carry (the segment's other end was 11-44x pymunk's force at 6.5-7 mm, 100 mm/s).
- **wedge**: that set is unbounded, because the two contact forces can cancel each other
  inside their friction cones (the line between the contact points lies in both cones:
  Whitney's two-point wedging, insertion depth below mu times the peg's width). The force
  is then set by what the collision left stored, not by the push: pymunk shows 4x the push
  at the friction fit's 4.5 mm depth, with the part not moving at all. No speed keeps such
  a landing safe: the force rate is infinite and the approach cap zero.

- **separate**: the solution pulls on a contact (lambda < 0): it lets go, the landing is a
  one-point one, and impact.force_rate's frictionless split stands. So it does where the
  two rows are dependent to rounding.

Only landings onto one kept contact (two rows) take this law; with no kept contact or two
the frictionless split stands (docs/synthesis.md). numpy (the tables); wedge_scalar.py
has the same steps in plain floats for one instance (the online controllers' cap).
"""
from __future__ import annotations

import numpy as np

from compiler.synthesis.impact import (IMPACT_WINDOW, PINV_RCOND, Impedance, force_rate,
                                       push_gains)

SLIDE, STICK, WEDGE, SEPARATE = 1, 2, 3, 4
NONE = 0                  # the landing does not close under the command: no force
SLIP_EPS = 1e-9           # mm/s per mm/s of command: a slip this small is no slip
DET_EPS = 1e-9            # relative: a system this near singular is no solution
DEPENDENT = 1e-9          # S's eigenvalue ratio below which two rows are one


def contact_rows(geom):
    """(A, T), each (P, N, 3): closing and tangent rows from ContactModel.closing_geometry.
    A = sign (r_hat, l . r_hat) (the closing speed per q-dot); with m = A's direction and
    r = the contact point less frame b's origin (l = J r), T = (-m_y, m_x, r . m)."""
    return _rows(geom.sign, geom.h0, geom.h1, geom.l0, geom.l1)


def contact_rows_at(geom, pj, n):
    """(A, T), each (E, 3): contact_rows of pair row pj[e] at configuration column n[e]."""
    return _rows(geom.sign[pj, 0], geom.h0[pj, n], geom.h1[pj, n], geom.l0[pj, n],
                 geom.l1[pj, n])


def _rows(sign, h0, h1, l0, l1):
    m0, m1 = sign * h0, sign * h1
    return (np.stack([m0, m1, l0 * m0 + l1 * m1], -1),
            np.stack([-m1, m0, l1 * m0 - l0 * m1], -1))


def two_point_force_rate(imp: Impedance, A, T, u, Minv, mu: float):
    """(kappa (E,) N per mm/s, regime (E,) int): the largest contact force per unit command
    speed when the second row of A (E, 2, 3) lands while the first is kept, the part
    following the unit command u (E, 3); T (E, 2, 3) the tangent rows, Minv (E, 3, 3).
    kappa is inf where the landing wedges."""
    A, T, u, Minv = (np.asarray(a, float) for a in (A, T, u, Minv))
    a0, a1 = A[:, 0], A[:, 1]
    Ma0 = np.einsum("eij,ej->ei", Minv, a0)
    s00 = np.einsum("ei,ei->e", a0, Ma0)
    au = np.einsum("ei,ei->e", a0, u)
    qb = u - Ma0 * (au / np.where(s00 > 0.0, s00, 1.0))[:, None]    # what the kept one allows
    closing = np.einsum("ei,ei->e", a1, qb)
    gains = push_gains(imp)
    push = qb * gains                                              # kg mm/s^2 per mm/s
    AM = A @ Minv                                                  # (E, 2, 3)
    S = AM @ np.swapaxes(A, -1, -2)
    # the impulse (stopping qb along the landing row within the window), then the squeeze
    # (the push once the impulse is over), each as a q-acceleration source: friction
    # opposes the slip each drives
    lam_hit, slips_hit, held_hit = _sliding(A, T, AM, S, Minv, qb / IMPACT_WINDOW, mu,
                                            kept_still=True)
    lam_sq, slips_sq, held_sq = _sliding(A, T, AM, S, Minv, np.einsum("eij,ej->ei", Minv, push), mu)
    # rows near dependence have no well-posed frictionless split (impact.PINV_RCOND), but
    # friction makes it one: the peg's two-point contact, both normals across the hole,
    # is such a pair. Only rows dependent to rounding fall back to the pseudo-inverse.
    posed = _well_posed(S, _rcond(mu))
    slips = slips_hit & slips_sq
    slide = posed & slips & held_hit & held_sq
    kappa = np.where(slide, (lam_hit + lam_sq).max(-1), np.nan)
    regime = np.where(slide, SLIDE, SEPARATE)
    # friction holds the part where the slip it opposes would reverse: the contacts take
    # the whole push, the robot moving on along u against a part that stands (and, if the
    # impulse cannot slide either, the part's whole momentum), unless no force in the
    # cones can (then a contact lets go)
    stuck = posed & ~slips
    if stuck.any():
        total = (u[stuck] * gains) + np.where(
            slips_hit[stuck, None], 0.0,
            np.einsum("eij,ej->ei", np.linalg.inv(Minv[stuck]), qb[stuck]) / IMPACT_WINDOW)
        k_st, unbounded, empty = _stick_bound(A[stuck], T[stuck], total, mu)
        k_st = np.where(slips_hit[stuck], k_st + lam_hit[stuck].max(-1), k_st)
        kappa[stuck] = np.where(empty, np.nan, k_st)
        regime[stuck] = np.where(empty, SEPARATE, np.where(unbounded, WEDGE, STICK))
    kappa[regime != SEPARATE] *= 1e-3                              # kg mm/s^2 -> N
    # a contact the forces would pull (lambda < 0) lets go: the two-point law does not
    # apply, and the frictionless split (impact.force_rate) stands
    apart = regime == SEPARATE
    if apart.any():
        kappa[apart] = force_rate(imp, A[apart], u[apart], Minv[apart])
    kappa = np.where(closing > 1e-9, np.maximum(kappa, 0.0), 0.0)
    regime = np.where(closing > 1e-9, regime, NONE)
    return kappa, regime


def hold_forces(A, T, Minv, F, mu: float):
    """(lam (E, 2) in F's force units, slides (E,)): the normal forces of two sliding
    contacts (rows A, tangents T: (E, 2, 3)) that hold against the generalized force F
    (E, 3) on a part of inverse mass Minv; slides is False where the answer is not a
    consistent slide (friction would hold the part, or a contact would let go)."""
    A, T, Minv, F = (np.asarray(a, float) for a in (A, T, Minv, F))
    AM = A @ Minv
    S = AM @ np.swapaxes(A, -1, -2)
    lam, slips, held = _sliding(A, T, AM, S, Minv, np.einsum("eij,ej->ei", Minv, F), mu)
    return lam, slips & held & _well_posed(S, _rcond(mu))


def _sliding(A, T, AM, S, Minv, source, mu, kept_still=False):
    """(lam (E, 2), slips (E,), held (E,)): the contact forces that keep both rows'
    accelerations zero against the q-acceleration `source` (E, 3), friction opposing the
    slip the frictionless answer leaves; whether the answer keeps that slip's sign (else
    friction holds the part: stick) and is compressive (else a contact lets go).
    kept_still: the source does not move the kept row (the impulse's qb, made orthogonal
    to it): its rhs is 0 exactly, not the rounding of a0 . qb, which two nearly opposite
    walls (S near singular) amplified into forces of either sign."""
    rhs = np.einsum("epi,ei->ep", A, source)
    if kept_still:
        rhs[:, 0] = 0.0
    AT = np.swapaxes(A, -1, -2)
    x = _solve2(S, rhs)
    free = source - np.einsum("eij,ej->ei", Minv, np.einsum("eij,ej->ei", AT, x))
    slip = np.einsum("epi,ei->ep", T, free)
    # "no slip" is relative to the terms that make the slip up, the source and the
    # reaction M^-1 A^T x before they cancel: with nearly opposite walls x is 1e5 times
    # the source and the slip's rounding 1e-5 (the friction fit, seed 141: the online and
    # the batch answers fell on either side of a source-relative threshold)
    reaction = (np.abs(Minv).max((-2, -1)) * np.abs(A).max((-2, -1)) * np.abs(x).max(-1))
    scale = ((np.abs(source).max(-1) + reaction)[:, None] * (1.0 + np.abs(T).max(-1))
             + 1e-300)
    sigma = np.where(np.abs(slip) > SLIP_EPS * scale, np.sign(slip), 0.0)
    W = A + mu * sigma[..., None] * T
    G = AM @ np.swapaxes(W, -1, -2)
    ok = np.abs(_det2(G)) > DET_EPS * np.abs(_det2(S)) + 1e-300
    lam = _solve2(G, rhs)
    moved = source - np.einsum("eij,ej->ei", Minv,
                               np.einsum("eij,ej->ei", np.swapaxes(W, -1, -2), lam))
    slip_f = np.einsum("epi,ei->ep", T, moved)
    keeps = np.all((sigma == 0.0) | (slip_f * sigma > -SLIP_EPS * scale), -1)
    big = np.abs(lam).max(-1, keepdims=True) + 1e-300
    return lam, ok & keeps, np.all(lam >= -1e-12 * big, -1)


def _stick_bound(A, T, F, mu):
    """(the least largest normal force over the segment of solutions of A^T lam + T^T f =
    F with |f_i| <= mu lam_i, unbounded, empty): inf where the set is unbounded (a wedge)
    or empty (no force in the cones holds the part)."""
    B = np.stack([A[:, 0], A[:, 1], T[:, 0], T[:, 1]], -1)          # (E, 3, 4)
    null = _null_vector(B)                                           # (E, 4)
    # a particular solution: the least-norm one, B^T (B B^T)^-1 F (B has rank 3 here)
    BBt = B @ np.swapaxes(B, -1, -2)
    part = np.einsum("eji,ej->ei", B, np.linalg.solve(BBt, F[..., None])[..., 0])
    # x(s) = part + s null; constraints c0 + c1 s >= 0: lam_i, mu lam_i - f_i, mu lam_i + f_i
    c0 = np.stack([part[:, 0], part[:, 1], mu * part[:, 0] - part[:, 2],
                   mu * part[:, 1] - part[:, 3], mu * part[:, 0] + part[:, 2],
                   mu * part[:, 1] + part[:, 3]], -1)
    c1 = np.stack([null[:, 0], null[:, 1], mu * null[:, 0] - null[:, 2],
                   mu * null[:, 1] - null[:, 3], mu * null[:, 0] + null[:, 2],
                   mu * null[:, 1] + null[:, 3]], -1)
    scale = np.abs(null).max(-1, keepdims=True) + 1e-300
    tiny = np.abs(c1) <= 1e-12 * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = -c0 / np.where(tiny, 1.0, c1)
    lo = np.where(~tiny & (c1 > 0), bound, -np.inf).max(-1)
    hi = np.where(~tiny & (c1 < 0), bound, np.inf).min(-1)
    empty = np.any(tiny & (c0 < -1e-9 * (np.abs(part).max(-1, keepdims=True) + 1e-300)), -1)
    empty |= lo > hi
    unbounded = ~empty & (~np.isfinite(lo) | ~np.isfinite(hi))
    open_ = empty | unbounded
    # the smallest largest normal force over the segment: at an end or where the two
    # normal forces are equal (max of two linear functions is convex in s)
    lo_, hi_ = np.where(np.isfinite(lo), lo, 0.0), np.where(np.isfinite(hi), hi, 0.0)
    dn = null[:, 0] - null[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(np.abs(dn) > 1e-300, (part[:, 1] - part[:, 0]) / dn, lo_)
    cross = np.clip(cross, lo_, np.maximum(lo_, hi_))
    worst = lambda s: np.maximum(part[:, 0] + s * null[:, 0], part[:, 1] + s * null[:, 1])
    best = np.minimum(np.minimum(worst(lo_), worst(hi_)), worst(cross))
    kappa = np.where(open_, np.inf, best)
    return kappa, unbounded, empty


def _null_vector(B):
    """(E, 4): the generalized cross product of the three rows of B (E, 3, 4), signed
    minors (-1)^j det(B without column j): B null = 0."""
    c = np.swapaxes(B, -1, -2)                                       # (E, 4, 3): columns
    triple = lambda i, j, k: np.einsum("ei,ei->e", c[:, i], np.cross(c[:, j], c[:, k]))
    return np.stack([triple(1, 2, 3), -triple(0, 2, 3), triple(0, 1, 3), -triple(0, 1, 2)], -1)


def _rcond(mu):
    """The eigenvalue ratio below which two rows have no split: the frictionless split's
    PINV_RCOND, or with friction (which makes near-dependent rows well posed) rounding's."""
    return DEPENDENT if mu > 0.0 else PINV_RCOND


def _well_posed(S, rcond=PINV_RCOND):
    """(E,) bool: the symmetric 2x2 S has its smaller eigenvalue above rcond of its
    larger (impact._pinv_psd's full-rank test at PINV_RCOND)."""
    a, b, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    mid, rad = 0.5 * (a + d), np.sqrt((0.5 * (a - d)) ** 2 + b * b)
    return mid - rad > rcond * (mid + rad)


def _det2(M):
    return M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]


def _solve2(M, b):
    """Solutions of (E, 2, 2) systems M x = b (E, 2) by Cramer's rule (0 where singular)."""
    det = _det2(M)
    d = np.where(det != 0.0, det, 1.0)
    x0 = (M[:, 1, 1] * b[:, 0] - M[:, 0, 1] * b[:, 1]) / d
    x1 = (M[:, 0, 0] * b[:, 1] - M[:, 1, 0] * b[:, 0]) / d
    return np.where((det != 0.0)[:, None], np.stack([x0, x1], -1), 0.0)


def static_wedge(A, T, mu: float):
    """(E,) bool: the two contacts' forces can cancel inside their friction cones (a
    nonzero lam >= 0, |f_i| <= mu lam_i with A^T lam + T^T f = 0): a two-point wedge."""
    A, T = np.asarray(A, float), np.asarray(T, float)
    null = _null_vector(np.stack([A[:, 0], A[:, 1], T[:, 0], T[:, 1]], -1))
    null *= np.where(null[:, :1] < 0, -1.0, 1.0)
    lam0, lam1, f0, f1 = null.T
    return (lam0 > 0) & (lam1 > 0) & (np.abs(f0) <= mu * lam0) & (np.abs(f1) <= mu * lam1)
