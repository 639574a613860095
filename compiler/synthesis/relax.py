"""Relaxation: which disabling rows to give up when no command satisfies them all.

The paper drops inequality (35) in §4.2 and t11 in §5.1 by hand. Here, when the full set
is infeasible (t* <= tol), drop the fewest *disabling* rows (never an enabling row) that
make it strictly feasible; among drops of equal size prefer those whose dropped transitions
all lead to `recoverable` markings (fewest non-recoverable first), then the largest margin
t. The dropped transitions are no longer guaranteed not to fire.

What is returned when no direction is strictly feasible:
* the enabling row is a zero vector (a_i W^-1 = 0: q-dot has no first-order effect on the
  pair to change): nothing can enable the transition; u = q-dot = 0, t = 0,
  feasible = False, dropped = () -- dropping rows cannot help ("dead");
* a disabling row is a zero vector: the first-order test cannot guarantee that transition
  either way; it is reported as dropped (not guaranteed) and left out of the max-min
  ("forced");
* otherwise the enabling row alone is always strictly feasible (u = g_enabling, t = 1), so
  relaxation always ends with feasible = True -- for a one-pair transition. A multi-pair
  event has an enabling row per pair, and those rows alone can conflict (its pairs cannot
  all change at once here): then t = 0, feasible = False, nothing dropped.

Two implementations of the same rule: relax_batch (vectorised over instances, exact
solver, with the conflict filter below) for the tables, and relax_one (one instance, any
max-min solver) for the online backends.
"""
from __future__ import annotations

import functools
import itertools

import numpy as np

from compiler.synthesis.controls import ENABLING, ZERO_ROW
from compiler.synthesis.maxmin import solve_block, support_table, supports_of
from compiler.synthesis.tolerances import CERT, DEGEN_AREA, DEGEN_VOLUME, FOOT_IN, SLACK


def prepare(control, G, recoverable):
    """Validity, forced drops (zero disabling rows), dead instances (zero first enabling
    row) and the non-recoverable flag of each row, for G (N, m, 3). A multi-pair event's
    other enabling rows that are zero are left out of the max-min, never reported dropped."""
    norms = np.linalg.norm(G, axis=-1)
    zero = norms <= ZERO_ROW
    dead = zero[:, 0]
    forced = zero.copy()
    forced[:, :control.n_enabling] = False
    valid = ~zero
    nonrec = np.array([r.kind != ENABLING and r.target not in recoverable
                       for r in control.rows], bool)
    return valid, forced, dead, np.broadcast_to(nonrec, G.shape[:2])


HIT_BUDGET = 20000       # candidate drop sets per size before the plain enumeration is cheaper


def _candidate_drops(masks, conf, m: int, k: int, ne: int = 1):
    """The drop sets of size k that the conflict filter of relax_batch can let through, in
    _drop_sets order: those that hit every conflict of at least one instance (a set that
    keeps all the rows of one of an instance's conflicts is certified infeasible for it).
    The same sets, in the same order, as filtering _drop_sets(m, k, ne) -- without
    visiting the C(m - ne, k) sets the filter rejects (the counterbore peg's first
    contacts, 23 disabling rows and 6-7 dropped: 390,000 sets, 85 s of filtering). Falls
    back to _drop_sets where the hitting sets would number more than HIT_BUDGET."""
    allowed = sum(1 << r for r in range(ne, m))
    found: set = set()
    # instances with the same conflicts have the same hitting sets, and the result is
    # their union (whatever the order: so is the budget test), so each family is
    # enumerated once
    for minimal in _minimal_families(masks, conf, m, allowed):
        if not _hitting_sets(minimal, allowed, k, found):
            return _drop_sets(m, k, ne)
    rows = [tuple(r for r in range(m) if b >> r & 1) for b in found]
    return np.array(sorted(rows), dtype=np.intp).reshape(-1, k)


def _minimal_families(masks, conf, m: int, allowed: int) -> list:
    """Each distinct instance's minimal conflicts (row bitmasks; a conflict containing a
    smaller one adds nothing), leaving out the instances with a conflict of enabling rows
    only: that one can never be hit, the instance is certified infeasible at every size."""
    if not conf.shape[0]:
        return []
    can_hit = (masks & allowed) != 0
    conf = conf[conf[:, ~can_hit].sum(1) == 0] if not can_hit.all() else conf
    if not conf.shape[0]:
        return []
    if not conf.shape[1]:
        return [[]]
    packed = np.packbits(conf, axis=1)
    _, first = np.unique(packed, axis=0, return_index=True)
    conf = conf[np.sort(first)]
    subs = _sub_conflicts(m) if len(masks) == len(_conflict_index(m)[1]) else None
    if subs is None:                  # not _conflicts' layout: the plain subset test
        out = []
        for row in conf:
            family = sorted({int(v) for v in masks[row]}, key=lambda b: bin(b).count("1"))
            minimal = []
            for b in family:
                if not any(a & b == a for a in minimal):
                    minimal.append(b)
            out.append(minimal)
        return out
    minimal = conf.copy()
    for cols, sub in subs:            # triples (by their pairs), quadruples (pairs, triples)
        inner = np.zeros((conf.shape[0], len(cols)), bool)
        for s in sub.T:
            inner |= conf[:, s]
        minimal[:, cols] &= ~inner
    return [masks[row].tolist() for row in minimal]


@functools.lru_cache(maxsize=None)
def _sub_conflicts(m: int):
    """For the triples and the quadruples of _conflict_index(m): their columns, and the
    columns of their proper subsets of two or more rows ((cols,), (cols, subsets))."""
    sets = _conflict_index(m)[0]
    col = {c: i for i, c in enumerate(sets)}
    out = []
    for size in (3, 4):
        cols = [i for i, c in enumerate(sets) if len(c) == size]
        if not cols:
            continue
        sub = np.array([[col[x] for r in range(2, size) for x in itertools.combinations(sets[i], r)]
                        for i in cols], dtype=np.intp)
        out.append((np.array(cols, dtype=np.intp), sub))
    return out


def _hitting_sets(family, allowed: int, k: int, out: set) -> bool:
    """Add to `out` every k-row bitmask within `allowed` that hits each mask of `family`;
    False when that would pass HIT_BUDGET (out then incomplete)."""
    free_rows = [r for r in range(allowed.bit_length()) if allowed >> r & 1]

    def grow(D: int, size: int) -> bool:
        miss = next((b for b in family if b & D == 0), None)
        if miss is None:                       # every conflict hit: any k - size more rows
            rest = [r for r in free_rows if not D >> r & 1]
            for extra in itertools.combinations(rest, k - size):
                out.add(D | sum(1 << r for r in extra))
                if len(out) > HIT_BUDGET:
                    return False
            return True
        if size == k:
            return True
        choice = miss & allowed
        while choice:
            r = choice & -choice
            choice ^= r
            if not grow(D | r, size + 1):
                return False
        return True

    return grow(0, 0)


def _drop_sets(m: int, k: int, ne: int = 1):
    """Every set of k disabling rows (indices ne..m-1, ne the enabling rows), as a
    (D, k) array."""
    return np.array(list(itertools.combinations(range(ne, m), k)),
                    dtype=np.intp).reshape(-1, k)


@functools.lru_cache(maxsize=None)
def _conflict_index(m: int):
    """Pairs, triples and quadruples of m rows, with their row bitmasks."""
    sets = [c for k in (2, 3, 4) for c in itertools.combinations(range(m), k)]
    masks = np.array([sum(1 << r for r in c) for c in sets], dtype=np.int64)
    trip = {c: i for i, c in enumerate(itertools.combinations(range(m), 3))}
    return sets, masks, trip


@functools.lru_cache(maxsize=None)
def _conflict_layout(m: int):
    """_conflicts' index arrays, which depend on m only (built once: the quadruples' lists
    alone were most of _conflicts' time): the pairs' rows (i, j); the triples' first rows
    and the columns of their pairs (j, k), (i, k), (i, j); for each of a quadruple's four
    rows, the column of the triple without it."""
    ix = lambda v: np.array(v, dtype=np.intp)
    pairs = list(itertools.combinations(range(m), 2))
    triples = list(itertools.combinations(range(m), 3))
    pidx = {p: q for q, p in enumerate(pairs)}
    trip = _conflict_index(m)[2]
    quads = list(itertools.combinations(range(m), 4))
    return (ix([p[0] for p in pairs]), ix([p[1] for p in pairs]), ix([t[0] for t in triples]),
            ix([pidx[(j, k)] for _, j, k in triples]), ix([pidx[(i, k)] for i, _, k in triples]),
            ix([pidx[(i, j)] for i, j, _ in triples]),
            tuple(ix([trip[tuple(q[r] for r in range(4) if r != drop)] for q in quads])
                  for drop in range(4)))


def _conflicts(G, valid):
    """Row sets that certify infeasibility: 0 lies in (or within CERT of) their hull.

    A drop set that keeps every row of some conflict leaves t* <= CERT + rounding < tol, so
    the relaxation need not solve it. Conflicts: segments and triangles at distance
    <= CERT from the origin with the foot inside (to FOOT_IN), computed in coordinates, and
    tetrahedra whose four barycentric signs agree (0 strictly inside, or within rounding
    of a face -- then t* is at rounding level too, and the face is a triangle conflict).
    Returns (masks (F,) int64, conf (n, F)).
    """
    n, m, _ = G.shape
    masks = _conflict_index(m)[1]
    if m < 2:
        return masks, np.zeros((n, 0), bool)
    i2, j2, i3, c_jk, c_ik, c_ij, c_quad = _conflict_layout(m)
    X = np.cross(G[:, i2], G[:, j2])                                 # (n, C2, 3)
    d = G[:, j2] - G[:, i2]
    dd = np.einsum("npd,npd->np", d, d)
    with np.errstate(all="ignore"):
        lam = -np.einsum("npd,npd->np", G[:, i2], d) / dd
        dist_e = np.sqrt(np.einsum("npd,npd->np", X, X) / dd)
    conf_e = (dd > 0) & (lam >= -FOOT_IN) & (lam <= 1 + FOOT_IN) & (dist_e <= CERT)
    parts = [conf_e]
    if m >= 3:
        x_jk, x_ik, x_ij = X[:, c_jk], X[:, c_ik], X[:, c_ij]
        nrm = x_ij + x_jk - x_ik                                     # (g_j-g_i) x (g_k-g_i)
        nn = np.einsum("ntd,ntd->nt", nrm, nrm)
        det = np.einsum("ntd,ntd->nt", G[:, i3], x_jk)                # [g_i, g_j, g_k]
        with np.errstate(all="ignore"):
            li = np.einsum("ntd,ntd->nt", nrm, x_jk) / nn
            lj = -np.einsum("ntd,ntd->nt", nrm, x_ik) / nn
            lk = np.einsum("ntd,ntd->nt", nrm, x_ij) / nn
            dist_t = np.abs(det) / np.sqrt(nn)
        conf_t = ((nn > DEGEN_AREA) & (li >= -FOOT_IN) & (lj >= -FOOT_IN) & (lk >= -FOOT_IN)
                  & (dist_t <= CERT))
        parts.append(conf_t)
        if m >= 4:
            sg = []
            for drop, sign in ((0, 1), (1, -1), (2, 1), (3, -1)):
                sg.append(sign * det[:, c_quad[drop]])
            sg = np.stack(sg)                                        # (4, n, C4)
            # strictly: four signs that agree at rounding level are a flat set (two equal
            # rows, e.g. the single peg's 2-f and c-8 at a corner-on-corner configuration),
            # not the origin inside, and the false conflict dropped a row it did not need
            # to; the origin near a face is that face's triangle conflict above
            conf_q = (sg > DEGEN_VOLUME).all(0) | (sg < -DEGEN_VOLUME).all(0)
            parts.append(conf_q)
    conf = np.concatenate(parts, axis=1)
    if valid is not None and not valid.all():
        bad_rows = (~valid).astype(np.int64) @ (1 << np.arange(m, dtype=np.int64))
        conf &= (masks[None, :] & bad_rows[:, None]) == 0
    return masks, conf


def relax_batch(G, valid, nonrec, tol, ne=1):
    """Fewest dropped disabling rows, then fewest non-recoverable, then largest t (exact).
    ne: the enabling rows, first, never dropped (more than one for a multi-pair event)."""
    n, m, _ = G.shape
    sup = supports_of(m)
    tab = support_table(G, valid, sup)
    tab_slack = support_table(G, valid, sup, slack=SLACK)
    masks, conf = _conflicts(G, valid)
    best_t = np.zeros(n)
    best_u = np.zeros((n, 3))
    best_drop = np.zeros((n, m), bool)
    open_ = np.ones(n, bool)
    for k in range(1, m - ne + 1):
        if not open_.any():
            break
        idx = np.flatnonzero(open_)
        Gs, vs = G[idx], valid[idx]
        tabs = tuple(None if a is None else a[:, idx] for a in tab)
        tabs_slack = tuple(None if a is None else a[:, idx] for a in tab_slack)
        key_best = np.full(len(idx), np.inf)       # nonrec count, ties by -t
        t_k = np.zeros(len(idx))
        u_k = np.zeros((len(idx), 3))
        d_k = np.zeros((len(idx), m), bool)
        conf_s = conf[idx]
        for D in _candidate_drops(masks, conf_s, m, k, ne):
            # certified infeasible: some conflict keeps all its rows
            bD = int(sum(1 << int(r) for r in D))
            live = (masks & bD) == 0
            todo = ~(conf_s[:, live].any(axis=1))
            if not todo.any():
                continue
            ti = np.flatnonzero(todo)
            allowed = ~sup["member"][:, D].any(axis=1)
            vD = vs[ti].copy()
            vD[:, D] = False
            t = np.zeros(len(idx))
            u = np.zeros((len(idx), 3))
            t[ti], u[ti] = solve_block(Gs[ti], vD, tuple(None if a is None else a[:, ti]
                                                          for a in tabs), sup, allowed,
                                        tuple(None if a is None else a[:, ti]
                                              for a in tabs_slack))
            ok = t > tol
            key = nonrec[idx][:, D].sum(axis=1) - t / 4.0    # t <= 1, so counts dominate
            take = ok & (key < key_best)
            key_best[take], t_k[take], u_k[take] = key[take], t[take], u[take]
            if take.any():
                mask = np.zeros(m, bool)
                mask[D] = True
                d_k[take] = mask
        done = np.isfinite(key_best)
        gi = idx[done]
        best_t[gi], best_u[gi], best_drop[gi] = t_k[done], u_k[done], d_k[done]
        open_[gi] = False
    return best_t, best_u, best_drop


def relax_each(solve, G, valid, nonrec, tol, ne=1):
    """relax_one over a batch of instances (the single-instance backends' relax step):
    (t (N,), u (N, 3), dropped (N, m) bool)."""
    t, u = np.zeros(len(G)), np.zeros((len(G), 3))
    dropped = np.zeros(G.shape[:2], bool)
    for n in range(len(G)):
        t[n], u[n], D = relax_one(solve, G[n], valid[n], nonrec[n], tol, ne)
        dropped[n, list(D)] = True
    return t, u, dropped


def relax_one(solve, G, valid, nonrec, tol, ne=1):
    """The same rule for one instance, every sub-problem solved by `solve`.

    solve(G (k, 3)) -> (t, u) or (t, u, C) is any max-min solver; C, when not None, is a
    conflict: indices of rows of its argument whose hull holds the origin to within far
    less than tol (fast.maxmin_one's certificate). A drop set that keeps every row of a
    known conflict is infeasible and is skipped without solving -- the scalar counterpart
    of relax_batch's conflict filter. G (m, 3); valid and nonrec (m,) bool; ne the
    enabling rows (first, never dropped).
    Returns (t, u, D): D the tuple of dropped row indices (empty, t = 0 when nothing works).
    The key is relax_batch's, to the bit: non-recoverable count - t / 4 (t <= 1, so counts
    dominate), ties to the first drop set in itertools.combinations order.
    """
    m = len(G)
    conflicts = []

    def run(keep):
        res = solve(G[keep])
        if len(res) > 2 and res[2] is not None:
            conflicts.append(frozenset(np.flatnonzero(keep)[list(res[2])].tolist()))
        return res[0], res[1]

    run(valid)                                   # the full set's conflict, if any
    for k in range(1, m - ne + 1):
        best = None
        for D in itertools.combinations(range(ne, m), k):
            if any(c.isdisjoint(D) for c in conflicts):
                continue
            keep = valid.copy()
            keep[list(D)] = False
            t, u = run(keep)
            if t > tol:
                key = int(nonrec[list(D)].sum()) - t / 4.0
                if best is None or key < best[0]:
                    best = (key, t, u, D)
        if best is not None:
            return best[1], best[2], best[3]
    return 0.0, np.zeros(3), ()
