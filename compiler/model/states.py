"""Contact states from geometry: every realizable marking, with sample configurations.

A marking (a set of contact pairs) is realizable when some q in the compile region has
exactly those pairs active (contact.py) and no overlap anywhere. One contact leaves two
degrees of freedom, two contacts one, three contacts none, so the search is:

  for alpha on a fine grid (plus every angle at which a workpiece surface lies flush
  against a fixture surface):
      h_i = N_i(alpha) . p + k_i(alpha) is affine in p = (x, y) for fixed alpha;
      one contact:  place the vertex at fractions t of the surface (t = 0, 1 included:
                    corner-on-corner contacts);
      two contacts: intersect the two lines h_i = 0, h_j = 0;
  three contacts: along each two-contact curve, where a third h_k changes sign between
                  neighbouring alphas, bisect on alpha.

Every candidate q is then classified by its full active set; flush (edge-on-edge) states
appear by themselves at the flush angles, as the pairs at both ends of the shared edge.

Modules: the candidates of each phase in closed form (candidates.py), the multi-pair
events between the states found (events.py), the free-space components that label the
states (freespace.py); here the sweep over angles, the classification of candidates by
their active set, the flush families and the initial and goal poses.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from compiler.model import geometry
from compiler.model.contact import ContactModel, evaluate_pairs
from compiler.model.pairs import PairGeometry
from compiler.model.freespace import separation as _separation
from compiler.model.candidates import (_interval_singles, _singles, _singles_at,
                                      _triples, _window_angles, wedge_angles)
from compiler.model.events import multi_pair_events


@dataclass(frozen=True)
class StateSpace:
    """The realizable markings of a task and where they occur."""

    markings: tuple          # (frozenset of pair labels, ...), null first if realizable
    samples: dict            # marking -> (k, 3) array of q (mm, mm, rad) where it holds
    places: tuple            # pair labels that occur in some realizable marking
    stats: dict = field(default_factory=dict)
    multi: tuple = ()        # (smaller, larger): multi-pair events (multi_pair_events)
    initial: frozenset = None  # the marking at the task's initial pose
    components: dict = field(default_factory=dict)  # marking -> frozenset of the free-space
                             #   components next to its samples (freespace.py; UNKNOWN: -1)
    start: int | None = None  # the free-space component next to the initial pose

    def joins(self, a, b) -> bool:
        """Whether a motion can join markings a and b without leaving the free-space
        components next to them: they share a component, and where one of them borders
        the initial pose's component, that one (a marking seen in several components is
        then taken in the initial one, the only one a run reaches). Unlabelled samples
        join anything."""
        if self.start is None:
            return True
        ca, cb = self.components.get(a), self.components.get(b)
        if ca is None or cb is None or UNKNOWN in ca or UNKNOWN in cb:
            return True
        if self.start in ca or self.start in cb:
            return self.start in ca and self.start in cb
        return bool(ca & cb)

    def transitions(self, multi: bool = True):
        """(source, target) for every single gain or loss between realizable markings, and
        (with `multi`) both directions of every multi-pair event."""
        known = set(self.markings)
        out = []
        for m in self.markings:
            for pair in sorted(m):
                smaller = m - {pair}
                if smaller in known:
                    out.append((smaller, m))
                    out.append((m, smaller))
        for smaller, larger in (self.multi if multi else ()):
            out.append((smaller, larger))
            out.append((larger, smaller))
        out = [(a, b) for a, b in out if self.joins(a, b)]
        return sorted(set(out), key=lambda st: (len(st[0]), sorted(st[0]), len(st[1]),
                                                sorted(st[1])))


def flush_angles(model: ContactModel, lo: float, hi: float) -> np.ndarray:
    """Angles in [lo, hi] at which some workpiece surface faces some fixture surface flat."""
    out = []
    for m in _unique_rows(model.f_m):
        for n in _unique_rows(model.w_n):
            # R(alpha) m = -n
            alpha = np.arctan2(-n[1], -n[0]) - np.arctan2(m[1], m[0])
            for k in range(-3, 4):
                a = alpha + 2 * np.pi * k
                if lo <= a <= hi:
                    out.append(a)
    return np.unique(np.round(np.array(out, float), 12))


def natural_key(label: str):
    """Order pair labels as people do: b-5 < b-12 < c-5 < 1-e < 2-e."""
    v, _, s = label.partition("-")
    def part(x):
        return (1, int(x), "") if x.isdigit() else (0, 0, x)
    return (part(v), part(s))


def _unique_rows(a):
    return np.unique(np.round(a, 12), axis=0)


def enumerate_states(model: ContactModel, region=None, n_alpha: int = 121,
                     max_samples: int = 48, seed: int = 0, progress=None,
                     executor=None) -> StateSpace:
    """Search the region for every realizable marking (see the module docstring).

    executor (a concurrent.futures process pool): the free-space components, which need
    only the angles, are built on it while this process searches (the same result)."""
    region = model.task.region if region is None else region
    (xlo, xhi), (ylo, yhi), (alo, ahi) = region
    flush = flush_angles(model, alo, ahi)
    alphas = np.unique(np.concatenate([np.linspace(alo, ahi, n_alpha), flush]))
    free = _FreeSpaceJob(model, region, alphas, executor)
    found: dict = {}
    stats = {"alphas": int(len(alphas)), "candidates": 0, "classified": 0}

    def inside(q):
        return ((q[:, 0] >= xlo) & (q[:, 0] <= xhi) & (q[:, 1] >= ylo) & (q[:, 1] <= yhi))

    ks = _sweep(model, alphas, flush, inside, (alo, ahi), found, max_samples, stats, progress)

    _null(model, region, found, max_samples, seed, stats)
    # Completion, new markings only (the markings found above keep their samples, so the
    # compiled tables of tasks the search above already covers do not change):
    extra: dict = {}
    _flush_families(model, flush, inside, extra, max_samples, stats)
    _poses(model, extra)
    # Wedges and tight fits: two pairs on parallel surfaces (a peg's corners on the two
    # walls of its hole) hold together only at the angle where their lines coincide, and
    # states inside a tight fit live in windows between such angles and the flush ones,
    # narrower than the grid's step (0.02 mm per side: 0.08 degrees).
    wedges = wedge_angles(model, alphas, ks, flush)
    stats["wedges"] = int(len(wedges))
    _flush_families(model, wedges, inside, extra, max_samples, stats)
    more = _window_angles(alphas, np.concatenate([flush, wedges]), alo, ahi)
    stats["window_alphas"] = int(len(more))
    known = set(found) | set(extra)
    _singles_sweep(model, alphas, region, inside, extra, max_samples, stats, known)
    known = set(found) | set(extra)
    _sweep(model, np.unique(np.concatenate([wedges, more])), flush, inside, (alo, ahi), extra,
           max_samples, stats, None, known=known, cuts=True, region=region)
    stats["completed"] = 0
    for m, qs in extra.items():
        if m not in found:
            found[m] = qs
            stats["completed"] += 1
    markings = sorted(found, key=lambda m: (len(m), sorted(m)))
    samples = {m: _spread(np.array(found[m]), max_samples) for m in markings}
    places = tuple(sorted((lab for lab in model.labels if any(lab in m for m in markings)),
                          key=natural_key))
    stats["markings"] = len(markings)
    multi = multi_pair_events(model, markings, samples)
    stats["multi_pair_events"] = len(multi)
    initial = model.marking_at(model.task.initial_pose)
    comps, start = _free_components(model, free.result(), samples, initial, stats)
    return StateSpace(tuple(markings), samples, places, stats, tuple(multi), initial,
                      comps, start)


UNKNOWN = -1               # a sample whose free neighbourhood could not be labelled


def _free_space(model, region, alphas):
    """The free space at the search's angles and the initial and goal poses' (freespace.py)."""
    from compiler.model.freespace import FreeSpace

    task = model.task
    return FreeSpace(model, region, np.concatenate([alphas, [task.initial_pose[2],
                                                             task.goal_pose[2]]]))


def _free_space_detached(model, region, alphas):
    # in the second process: sent back without the model (the caller has it)
    fs = _free_space(model, region, alphas)
    fs.model = None
    return fs


class _FreeSpaceJob:
    """_free_space, on `executor` if one is given (else, or if it fails to start the job,
    in this process when the result is asked for)."""

    def __init__(self, model, region, alphas, executor=None):
        self.model, self.args, self.future = model, (model, region, alphas), None
        if executor is not None:
            try:
                self.future = executor.submit(_free_space_detached, *self.args)
            except (OSError, RuntimeError):       # no process to run it: do it here
                self.future = None

    def result(self):
        if self.future is None:
            return _free_space(*self.args)
        fs = self.future.result()
        fs.model = self.model
        return fs


def _free_components(model, fs, samples, initial, stats):
    """Each marking's free-space components (freespace.py): the components next to its
    samples (UNKNOWN where that cannot be told; every component for no contact), and the
    initial pose's."""
    from compiler.model.freespace import neighbour_component
    from compiler.model.neighbours import neighbour_components_many

    task = model.task
    items = [(m, Q) for m, Q in samples.items() if m]
    comps = {m: frozenset(UNKNOWN if k is None else k for k in ks)
             for (m, _), ks in zip(items, neighbour_components_many(model, fs, items))}
    every = frozenset(fs.uf.find(i) for i in range(len(fs.uf.parent)))
    comps[frozenset()] = every
    start = neighbour_component(model, fs, initial, task.initial_pose)
    stats["free_components"] = len(every)
    stats["free_slices"] = fs.stats["slices"]
    return comps, start


def _sweep(model, alphas, flush, inside, arange, found, max_samples, stats, progress=None,
           known=None, cuts=False, region=None):
    """The per-angle search (module docstring) over `alphas` in increasing order, into
    `found`; returns k(alpha) of every pair, (len(alphas), P). With `known`, only markings
    not in it are kept (and only their candidates are checked for overlap); with `cuts`,
    each pair's vertex is also put at every cut of its surface by another pair's line and
    midway between cuts (a single contact that a tight fit allows on a sliver of the
    surface only)."""
    P = len(model.labels)
    iu, ju = np.triu_indices(P, 1)
    alo, ahi = arange
    ks = np.empty((len(alphas), P))

    def valid(q, idx):
        h, t, cone = evaluate_pairs(model, q, idx)
        return ((t >= -model.tol_t) & (t <= 1 + model.tol_t) & (cone >= -model.tol_cone))

    # every angle's candidates first, then the three-contact bisections of all angles in
    # one batch, then the classification in angle order (each step is row-wise: the
    # same values as angle by angle)
    ev = model.evaluate(np.stack([np.zeros(len(alphas)), np.zeros(len(alphas)), alphas], 1))
    ks[:] = ev.h
    # two contacts: N_i p = -k_i, N_j p = -k_j, for every angle (in groups of angles)
    q2s, i2s, j2s = [], [], []
    for a0 in range(0, len(alphas), 32):
        N, k = ev.a[a0:a0 + 32, :, :2], ev.h[a0:a0 + 32]            # (A, P, 2), (A, P)
        det = N[:, iu, 0] * N[:, ju, 1] - N[:, iu, 1] * N[:, ju, 0]
        a_idx, m_idx = np.nonzero(np.abs(det) > 1e-9)               # angle by angle
        i2, j2, d2 = iu[m_idx], ju[m_idx], det[a_idx, m_idx]
        px = (-k[a_idx, i2] * N[a_idx, j2, 1] + k[a_idx, j2] * N[a_idx, i2, 1]) / d2
        py = (-N[a_idx, i2, 0] * k[a_idx, j2] + N[a_idx, j2, 0] * k[a_idx, i2]) / d2
        q2 = np.stack([px, py, alphas[a0 + a_idx]], 1)
        keep = inside(q2)
        q2, i2, j2, a_idx = q2[keep], i2[keep], j2[keep], a_idx[keep]
        keep = valid(q2, i2) & valid(q2, j2)
        q2, i2, j2, a_idx = q2[keep], i2[keep], j2[keep], a_idx[keep]
        cut = np.cumsum(np.bincount(a_idx, minlength=len(N)))[:-1]
        q2s += np.split(q2, cut)
        i2s += np.split(i2, cut)
        j2s += np.split(j2, cut)
    per_step, doubles = [], []
    for step, alpha in enumerate(alphas):
        cands = [_singles(model, alpha)]
        if cuts:
            cands.append(_interval_singles(model, alpha, ev.a[step, :, :2], ev.h[step],
                                           model.task.region if region is None else region))
        cands.append(q2s[step])
        per_step.append(cands)
        doubles.append({(a, b): q for a, b, q in zip(i2s[step].tolist(), j2s[step].tolist(),
                                                     q2s[step])})
    # three contacts: sign change of a third h along a two-contact curve
    for step, q3 in enumerate(_triples(model, doubles, alphas, flush), 1):
        per_step[step].append(q3)
    qs = []
    for cands in per_step:
        q = np.concatenate([c for c in cands if len(c)]) if any(len(c) for c in cands) else np.zeros((0, 3))
        q = q[inside(q) & (q[:, 2] >= alo) & (q[:, 2] <= ahi)]
        stats["candidates"] += int(len(q))
        qs.append(q)
    report = (lambda step: progress(step + 1, len(alphas))) if progress is not None else None
    _classify(model, qs, found, max_samples, stats, known, report)
    return ks


def _singles_sweep(model, alphas, region, inside, found, max_samples, stats,
                   known) -> None:
    """_interval_singles at every angle of alphas, new markings only."""
    qs = []
    for a in alphas:
        ev = model.evaluate(np.array([[0.0, 0.0, a]]))
        qs.append(_interval_singles(model, a, ev.a[0, :, :2], ev.h[0], region))
    q = np.concatenate(qs) if qs else np.zeros((0, 3))
    q = q[inside(q)] if len(q) else q
    stats["candidates"] += int(len(q))
    _classify(model, q, found, max_samples, stats, known)


def _spread(q: np.ndarray, k: int) -> np.ndarray:
    """At most k of the configurations, evenly spaced in alpha order (deterministic)."""
    if len(q) <= k:
        return q
    q = q[np.argsort(q[:, 2], kind="stable")]
    return q[np.linspace(0, len(q) - 1, k).astype(int)]


def _classify(model: ContactModel, qs, found: dict, max_samples: int, stats: dict,
              known=None, progress=None) -> None:
    """Candidates by marking into found (no overlap); with `known`, markings in it are
    left out. qs: one candidate array, or a list of them (the angles of a sweep, in
    order: the samples kept are spread over each array's candidates; progress(k) after
    the k-th). The overlap and the active sets are computed for all of them at once
    (row-wise: the same values)."""
    if isinstance(qs, np.ndarray):
        qs = [qs]
    allq = np.concatenate(qs) if qs else np.zeros((0, 3))
    ok = model._separation.no_overlap(allq, model.tol_overlap)
    good = allq[ok]
    act = np.concatenate([_active(model, good[s:s + 4096]) for s in range(0, len(good), 4096)]
                         + [np.zeros((0, len(model.labels)), bool)])
    start = at = 0                        # rows of allq and of act used so far
    for k, q in enumerate(qs):
        for s in range(0, len(q), 20000):
            chunk = q[s:s + 20000]
            free = ok[start:start + len(chunk)]
            n = int(free.sum())
            if n:
                _bucket(model, chunk[free], act[at:at + n], found, max_samples, stats, known)
            start, at = start + len(chunk), at + n
        if progress is not None:
            progress(k)


def _bucket(model, chunk, act, found, max_samples, stats, known) -> None:
    """Free candidates `chunk` with their active sets into found, by marking."""
    stats["classified"] += int(len(chunk))
    keys, inverse = np.unique(np.packbits(act, axis=1), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    for u in range(len(keys)):
        rows = np.flatnonzero(inverse == u)
        marking = frozenset(model.labels[i] for i in np.flatnonzero(act[rows[0]]))
        if not marking or (known is not None and marking in known):
            continue
        # keep a bounded but *spread* set: candidates arrive in increasing alpha, so
        # keeping the first ones would cover only the smallest angles
        bucket = found.setdefault(marking, [])
        pick = rows[np.linspace(0, len(rows) - 1, min(4 * max_samples, len(rows))).astype(int)]
        bucket.extend(chunk[pick].tolist())


def _active(model: ContactModel, q) -> np.ndarray:
    """ContactModel.active(q) for every pair, without the gradients evaluate also makes
    (the same arithmetic: the pair classes' h, t and cone), the cone margin only where h
    and t already hold (it costs the most; gathered, the same values)."""
    q = np.asarray(q, float)
    wv, fv = model._kinds(q)
    h = np.concatenate([wv.h(), fv.h()], 1)
    t = np.concatenate([wv.t(), fv.t()], 1)
    act = (np.abs(h) <= model.tol_h) & (t >= -model.tol_t) & (t <= 1 + model.tol_t)
    n_i, k_j = np.nonzero(act)
    if len(n_i):
        cone = np.empty(len(n_i))
        for rows, g in PairGeometry.gathered(model, geometry.rotation(q[n_i, 2]),
                                             q[n_i, :2], k_j):
            cone[rows] = g.cone()
        act[n_i, k_j] = cone >= -model.tol_cone
    return act


def _null(model, region, found, max_samples, seed, stats) -> None:
    rng = np.random.default_rng(seed)
    lo = np.array([r[0] for r in region])
    hi = np.array([r[1] for r in region])
    q = lo + (hi - lo) * rng.random((4000, 3))
    sep = _separation(model, q)
    free = q[sep > model.tol_overlap]
    if len(free):
        found[frozenset()] = free[:max_samples].tolist()


def _flush_families(model: ContactModel, flush, inside, found: dict, max_samples: int,
                    stats: dict) -> None:
    """At each flush angle, the edge-on-edge families: a pair whose line h = 0 coincides
    with another pair's (an edge flush on an edge) slides along its surface with all of
    them in contact, and the other pairs' lines cut that slide into intervals with one
    marking each. One candidate at the middle of every interval (a tight fit's seated state
    lives on an interval a few hundredths of a mm long, between two walls), and one at
    every cut."""
    qs = []                  # each angle's candidates, classified in angle order at the end
    for alpha in flush:
        ev = model.evaluate(np.array([[0.0, 0.0, alpha]]))
        N, k = ev.a[0, :, :2], ev.h[0]
        cross = N[:, None, 0] * N[None, :, 1] - N[:, None, 1] * N[None, :, 0]
        same = (N @ N.T)
        coincident = (np.abs(cross) < 1e-9) & (np.abs(k[:, None] - np.sign(same) * k[None, :])
                                               < 1e3 * model.tol_h)
        np.fill_diagonal(coincident, False)
        rows = np.flatnonzero(coincident.any(1))
        if not len(rows):
            continue
        p0 = _singles_at(model, alpha, rows, 0.0)
        p1 = _singles_at(model, alpha, rows, 1.0)
        dp = p1 - p0                                                   # (R, 2)
        num = -(p0 @ N.T + k[None, :])                                 # (R, P)
        den = dp @ N.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        t = np.where((np.abs(den) > 1e-12) & (t > 0) & (t < 1), t, np.nan)
        t = np.sort(np.concatenate([np.zeros((len(rows), 1)), t, np.ones((len(rows), 1))], 1), 1)
        mids = 0.5 * (t[:, 1:] + t[:, :-1])
        cand = np.concatenate([t, mids], 1)                            # cuts and middles
        r_idx, c_idx = np.nonzero(np.isfinite(cand))
        tt = cand[r_idx, c_idx]
        p = p0[r_idx] + tt[:, None] * dp[r_idx]
        q = np.concatenate([p, np.full((len(p), 1), alpha)], 1)
        q = q[inside(q)]
        stats["candidates"] += int(len(q))
        qs.append(q)
    _classify(model, qs, found, max_samples, stats)


def _poses(model: ContactModel, found: dict) -> None:
    """The initial and the goal marking, each at its own pose (the task file gives them)."""
    task = model.task
    for pose in (task.initial_pose, task.goal_pose):
        q = np.asarray(pose, float)[None]
        if _separation(model, q)[0] < -model.tol_overlap:
            continue
        found.setdefault(model.marking_at(q[0]), []).append(q[0].tolist())


