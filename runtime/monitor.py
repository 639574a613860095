"""Contact-state monitors: what the controller may know about the marking.

Common interface: `update(sensed) -> marking` (a frozenset of pair labels), called every
control tick with a runtime.world.Sensed; `marking` holds the latest answer; `reset()`.

ContactMonitor  the ideal sensor: the labelled contacts the simulation reports.

WrenchMonitor   recognition from the wrist wrench and the estimated pose, in the spirit of
                McCarragher & Asada's process monitor ([9] of the paper), sampled at `rate` Hz
                (the paper: 300 Hz) with seeded Gaussian sensor noise.

  Quasi-static balance. A contact pair i pushes on the part with a normal force lambda_i >= 0
  along a_i = dh_i/dq (eq. 10), and with friction |tau_i| <= mu lambda_i along the surface
  tangent; the wrist wrench w balances them:
        -w = sum_i lambda_i a_i + tau_i t_i = sum_i (mu_i+ g_i+ + mu_i- g_i-),
        g_i+- = a_i +- mu t_i,   coefficients >= 0        (the friction cone's two edges)
  where t_i = [u, (c_i - p) x u] is the generalised direction of a unit tangential force at
  the contact point c_i. Moments are divided by the lever l so all rows are in N.
  For a candidate marking m the fit is an NNLS problem,  r_m = min_{x>=0} ||G_m x + w||.

  Candidates: the current marking and the targets of its place-enabled transitions (the
  Petri net's successors), plus -- with an extra `jump_penalty` -- any other marking of the
  net or of `extra_markings`, so a missed event can be recovered. A candidate must be geometrically plausible at the
  estimated pose: every pair within `pose_tol` mm of contact (h of eq. 6, surface segment
  and cone tests of compiler.model.contact with loose tolerances). Score:
        score(m) = r_m + penalty * |m|  (+ jump_penalty if m is not a successor)
  so a pair is only believed when it carries force above the noise; the lowest score wins.
  With `confirm` > 1 a new marking must win that many consecutive samples.

  Inertia (inertia=True, the default). Above ~80 mm/s the part's own inertia, driven through
  the wrist, dominates the wrench. The contact wrench is then estimated from the momentum
  balance over the last control tick, with c = R cog the centre of gravity's offset and
  o frame b's origin:
        F = m (o'' + alpha'' J c - omega^2 c),   M_o = I_c alpha'' + c x F,
        contact = (F, M_o) - w,
  accelerations from the difference of the sensed velocity over the tick (the same window
  the wrench is averaged over, so the balance is exact for the tick's mean). The velocity is
  taken as sensed -- an ideal state estimate; pose_noise applies to the geometric test only.
  inertia=False is the plain quasi-static balance, contact = -w.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

try:
    from scipy.optimize import nnls as _scipy_nnls
except ImportError:  # pragma: no cover - scipy is optional
    _scipy_nnls = None


POSE_SIGMAS = 2.0        # a localiser's spread of a pair's distance counted as plausible
UNEXPLAINED = 4.0        # x quiet: a contact wrench (N, moment / lever) this strong that
#                          no plausible state explains is still a contact (see recognise)
RELAX = 5.0              # the geometric tests' widening when that happens
RELAX_CONE = 0.25        # and the cone margin allowed (a corner on a corner fails both
#                          pairs' cone tests by a little)


class ContactMonitor:
    """The ideal contact sensor: the simulation's labelled contact pairs."""

    name = "contact"

    def __init__(self, initial=frozenset()):
        self.initial = frozenset(initial)
        self.reset()

    def reset(self, marking=None):
        self.marking = self.initial if marking is None else frozenset(marking)

    def update(self, sensed) -> frozenset:
        self.marking = frozenset(sensed.contacts)
        return self.marking


def nnls(G, c):
    """min ||G x - c|| over x >= 0: (x, residual norm). scipy if present, else active set."""
    if _scipy_nnls is not None:
        x, r = _scipy_nnls(G, c)
        return x, float(r)
    return _nnls_numpy(G, c)


def _nnls_numpy(G, c, tol=1e-12):
    """Lawson-Hanson active-set NNLS (small problems)."""
    n = G.shape[1]
    x = np.zeros(n)
    P = np.zeros(n, bool)
    w = G.T @ (c - G @ x)
    for _ in range(3 * n + 10):
        if P.all() or w[~P].max(initial=-np.inf) <= tol:
            break
        j = np.flatnonzero(~P)[np.argmax(w[~P])]
        P[j] = True
        while True:
            z = np.zeros(n)
            z[P] = np.linalg.lstsq(G[:, P], c, rcond=None)[0]
            if (z[P] > tol).all():
                x = z
                break
            neg = P & (z <= tol)
            alpha = np.min(x[neg] / (x[neg] - z[neg]))
            x = x + alpha * (z - x)
            P &= x > tol
        w = G.T @ (c - G @ x)
    return x, float(np.linalg.norm(G @ x - c))


@dataclass(frozen=True)
class WrenchMonitorConfig:
    """Settings of the wrench monitor (the task gives friction and lever)."""

    friction: float                  # Coulomb coefficient of the task
    lever: float                     # mm: l of eq. (21), weights the moment (N mm / l)
    rate: float = 300.0              # Hz: samples per second (the paper's 300 Hz)
    noise: float = 0.0               # N: std of the wrench sensor noise per axis
    pose_noise: float = 0.0          # mm: std of the pose estimate's noise
    seed: int = 0                    # seeds both noises
    pose_tol: float = 0.1            # mm: a pair within this of contact is plausible
    penalty: float = 0.1             # score added per contact pair (prefers fewer)
    jump_penalty: float = 0.3        # score added for a marking not adjacent in the net
    confirm: int = 1                 # consecutive samples needed to change state
    inertia: bool = True             # subtract the part's own inertial force
    quiet: float = 0.05              # N: a contact wrench below this (plus 3x the noise)
    #                                  tells nothing: the state is kept while its pose fits


class WrenchMonitor:
    """Contact state from the wrist wrench and the estimated pose (see the module docstring)."""

    name = "wrench"

    def __init__(self, model, net, config: "WrenchMonitorConfig", initial=frozenset(),
                 extra_markings=()):
        c = config
        if c.rate <= 0:
            raise ValueError(f"rate must be positive, got {c.rate} Hz")
        self.config = c
        self.model, self.net = model, net
        self.mu, self.lever = float(c.friction), float(c.lever)
        self.rate, self.noise, self.pose_noise = float(c.rate), float(c.noise), float(c.pose_noise)
        self.seed = c.seed
        self.initial = frozenset(initial)
        self.pose_tol = c.pose_tol + 3.0 * c.pose_noise
        self.penalty = c.penalty + 2.0 * c.noise
        self.jump_penalty = c.jump_penalty + 3.0 * c.noise
        self.quiet = c.quiet + 3.0 * c.noise
        self.confirm = max(1, int(c.confirm))
        self.inertia = bool(c.inertia)
        from .world import mass_properties
        task = model.task
        self._m = task.mass
        self._cog, self._Ic = mass_properties(task)
        lengths = np.concatenate([model.w_len, model.f_len])
        self._tt = self.pose_tol / lengths
        # the net's markings, plus e.g. the realizable states outside the net (analysis
        # .space.markings): multi-contact coincidences no single-pair transition reaches
        self._markings = list({frozenset(m) for m in (*net.markings, *extra_markings)})
        self.reset()

    def reset(self, marking=None):
        self.rng = np.random.default_rng(self.seed)
        self.marking = self.initial if marking is None else frozenset(marking)
        self._next = 0.0
        self._pending, self._count = None, 0
        self.last_scores: dict = {}
        self._prev = None                               # (t, qdot) of the previous tick
        self.pose_cov = None     # 3x3 covariance of the pose estimate (a localiser's, set
        #                          by the loop each tick): widens the plausibility test

    def update(self, sensed) -> frozenset:
        prev, self._prev = self._prev, (sensed.t, sensed.qdot)
        if sensed.t + 1e-12 < self._next:
            return self.marking                        # between samples: hold
        period = 1.0 / self.rate
        while self._next <= sensed.t + 1e-12:
            self._next += period
        w = np.array(sensed.wrench, float)
        q = np.array(sensed.q, float)
        if self.noise > 0:
            w = w + self.rng.normal(0.0, self.noise, 3) * np.array([1.0, 1.0, self.lever])
        if self.pose_noise > 0:
            q = q + self.rng.normal(0.0, self.pose_noise, 3) * np.array([1, 1, 1 / self.lever])
        c = -w
        if self.inertia and prev is not None and sensed.t > prev[0]:
            c = self._inertial(sensed, prev) - w
        best = self.recognise(w, q, contact=c)
        if best == self.marking:
            self._pending, self._count = None, 0
        elif best == self._pending:
            self._count += 1
        else:
            self._pending, self._count = best, 1
        if self._pending is not None and self._count >= self.confirm:
            self.marking, self._pending, self._count = best, None, 0
        return self.marking

    def _inertial(self, sensed, prev):
        """Generalised force (N, N, N mm) that accelerated the part over the last tick."""
        dt = sensed.t - prev[0]
        v1, v0 = np.array(sensed.qdot), np.array(prev[1])
        acc = (v1 - v0) / dt                           # mm/s^2, rad/s^2
        a, om = sensed.q[2], v1[2]
        ca, sa = np.cos(a), np.sin(a)
        cx = ca * self._cog[0] - sa * self._cog[1]
        cy = sa * self._cog[0] + ca * self._cog[1]
        fx = self._m * (acc[0] - acc[2] * cy - om * om * cx)   # kg mm/s^2
        fy = self._m * (acc[1] + acc[2] * cx - om * om * cy)
        mo = self._Ic * acc[2] + cx * fy - cy * fx             # kg mm^2/s^2
        return np.array([fx * 1e-3, fy * 1e-3, mo * 1e-3])     # N, N, N mm

    def recognise(self, w, q, contact=None) -> frozenset:
        """The best-scoring candidate marking for wrench w (N, N, N mm) at pose q; `contact`
        is the contact wrench to explain (default -w, the quasi-static balance)."""
        model = self.model
        ev = model.evaluate(q[None])
        h, t, cone, a = ev.h[0], ev.t[0], ev.cone[0], ev.a[0]
        tol, tt = self.pose_tol, self._tt
        if self.pose_cov is not None:
            # a pair is plausible within POSE_SIGMAS of its distance's spread under the
            # pose estimate's covariance (a_i C a_i^T: the spread of h_i)
            spread = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", a, np.asarray(self.pose_cov),
                                                  a), 0.0))
            tol = tol + POSE_SIGMAS * spread
            # along the surface: the spread of the pose as a whole (a vertex the estimate
            # puts past a surface's end may still be on it)
            C = self.pose_cov
            reach = POSE_SIGMAS * np.sqrt(max(C[0][0] + C[1][1] + C[2][2] * self.lever ** 2,
                                              0.0))
            tt = tt * ((self.pose_tol + reach) / self.pose_tol)
        near = ((np.abs(h) <= tol) & (t >= -tt) & (t <= 1 + tt) & (cone >= -1e-2))
        plausible = {model.labels[i] for i in np.flatnonzero(near)}
        gen = self._generators(q, a)
        c = (-np.asarray(w, float) if contact is None else np.asarray(contact, float)) \
            / np.array([1.0, 1.0, self.lever])
        force = float(np.linalg.norm(c * np.array([1.0, 1.0, self.lever])))
        if self.marking and self.marking <= plausible and force <= self.quiet:
            # no force to explain: a resting contact (a part put down in contact, a light
            # touch) and free space look the same, so the state stays as long as the pose
            # still puts its pairs in contact
            self.last_scores = {self.marking: 0.0}
            return self.marking
        best = self._best(plausible, gen, c, with_empty=True)
        if not best and float(np.linalg.norm(c)) > UNEXPLAINED * self.quiet:
            # a contact force no plausible state explains: the pose is off by more than
            # its spread says (a corner met on a corner, an estimate too sure of itself).
            # Free space cannot push; ask again with the geometric tests RELAX x looser
            loose = ((np.abs(h) <= RELAX * tol) & (t >= -RELAX * tt) & (t <= 1 + RELAX * tt)
                     & (cone >= -RELAX_CONE))
            relaxed = self._best({model.labels[i] for i in np.flatnonzero(loose)}, gen, c,
                                 with_empty=False)
            best = relaxed if relaxed is not None else best
        return self.marking if best is None else best

    def _best(self, plausible, gen, c, with_empty: bool):
        """The lowest-scoring candidate marking made only of `plausible` pairs (None: no
        candidate), its scores kept in last_scores."""
        model = self.model
        succ = {self.marking} | {tr.target for tr in self.net.place_enabled(self.marking)}
        scores = {}
        for m in set(self._markings) | succ | ({frozenset()} if with_empty else set()):
            if not m <= plausible or not (m or with_empty):
                continue
            if m:
                idx = [model.index[p] for p in m]
                G = np.concatenate([gen[i] for i in idx], 1)
                _, r = nnls(G, c)
            else:
                r = float(np.linalg.norm(c))
            s = r + self.penalty * len(m) + (0.0 if m in succ else self.jump_penalty)
            scores[m] = s
        self.last_scores = scores
        if not scores:
            return None
        return min(scores, key=lambda m: (scores[m], len(m), sorted(m)))

    def _generators(self, q, a):
        """Per pair: the two friction-cone edges a_i +- mu t_i, scaled rows (3, 2)."""
        model = self.model
        p = q[:2]
        c, s = np.cos(q[2]), np.sin(q[2])
        R = np.array([[c, -s], [s, c]])
        # contact points and tangents in frame a
        cw = p + model.w_v @ R.T                 # workpiece vertex positions
        uw = model.w_u                           # fixture surface directions
        cf = model.f_w                           # fixture vertex positions
        uf = model.f_u @ R.T                     # workpiece surface directions
        cp = np.concatenate([cw, cf]) - p
        u = np.concatenate([uw, uf])
        tg = np.concatenate([u, (cp[:, 0] * u[:, 1] - cp[:, 1] * u[:, 0])[:, None]], 1)
        scale = np.array([1.0, 1.0, 1.0 / self.lever])
        gp = (a + self.mu * tg) * scale
        gm = (a - self.mu * tg) * scale
        return np.stack([gp, gm], -1)            # (P, 3, 2)


def recognition_metrics(times, truth, recognised) -> dict:
    """Accuracy and detection delay of a monitor against ground truth, tick by tick.

    accuracy: fraction of ticks whose recognised marking equals the true one.
    delay: for every true transition (the truth changes to a new marking at tick k), the time
    until the monitor first reports that marking, if it does so before the truth changes
    again; otherwise the event counts as missed. Delays are quantised to the tick.
    """
    n = len(times)
    if n == 0:
        return {"accuracy": None, "delay_ms": {"median": None, "p95": None},
                "events": 0, "detected": 0}
    acc = sum(1 for a, b in zip(truth, recognised) if a == b) / n
    changes = [k for k in range(1, n) if truth[k] != truth[k - 1]]
    delays = []
    for j, k in enumerate(changes):
        end = changes[j + 1] if j + 1 < len(changes) else n
        for i in range(k, end):
            if recognised[i] == truth[k]:
                delays.append((times[i] - times[k]) * 1e3)
                break
    d = np.array(delays)
    return {"accuracy": round(acc, 4),
            "delay_ms": {"median": round(float(np.median(d)), 3) if len(d) else None,
                         "p95": round(float(np.percentile(d, 95)), 3) if len(d) else None},
            "events": len(changes), "detected": len(delays)}
