"""deca velocity TASK.yaml --from MARKING --to MARKING --q X,Y,ALPHA: one max-min command.

The discrete control for firing the transition from --from to --to (B, the enabling row
(17) and a disabling row (18, 19) for every other place-enabled transition), the rows
a_k(q) and their unit forms g_k in u = (x', y', l alpha'), and what the compiled tables hold
at q: the max-min direction u* of (20)-(21) and its margin t*, and the command u built from
it (--contacts keep: a posture step and a preload, see compiler/synthesis/pipeline.py).

What is maximised is t* = max over ||u|| <= 1 of min_k g_k . u, the minimum over the rows
*used*: not dropped by the relaxation and not set aside by the guard (a disabling gain whose
contact cannot close before the wanted one). Every used row has g.u* >= t*, with equality
on the active ones; the printed rows and t* can be checked against each other.

JSON shape (--json):
  task, file, units {length, angle}, lever (length unit),
  from, to (pair lists, [] = null), transition, q (task units), holds_at_q (bool: the
  contact model finds --from at q), in_region (bool: q inside the task's compile.region),
  region [[lo, hi] x 3] (task units), solver, contacts (keep | rows),
  kept (pairs held by eq. (12); keep mode), press (preload, fraction of the speed),
  objective (posture | maxmin: how the command u is chosen from u*),
  rows: [{transition, pair, kind: enabling|disabling, delta: +1 gain | -1 loss, target,
          status: used | dropped | set_aside | zero,
          a: a_k(q) = dh/dq in (1, 1, length unit per rad), g: unit row in u-space (keep
          mode: projected onto the kept contacts' tangent space),
          g_dot_u_star: g . u*, g_dot_u: g . u}],
  u_star (the max-min direction), t (= t*, the maximised margin), feasible (t* > 0),
  u (the command's unit vector in u-space), command_margin (min g.u over the used rows),
  qdot (length unit/s, length unit/s, angle unit/s at unit speed: ||(x', y', l alpha')||
  = 1 length unit/s, for u), dropped (transition names no longer guaranteed), seconds
  (solve wall time of the command).
Re-solving independently: maximize t s.t. g_k . u >= t (used rows), ||u|| <= 1.
"""
from __future__ import annotations

import difflib
import math

import numpy as np

from compiler.errors import DecaError
from compiler.model.analysis import analyse
from compiler.synthesis.controls import discrete_control
from compiler.synthesis.keep import PRESS, kept_pairs
from compiler.synthesis.pipeline import synthesize
from compiler.synthesis.posture import POSTURE_RHO
from compiler.task.records import marking_label, marking_list

from .cli import TERMS, emit_json, load_task_file

HELP = "solve the max-min velocity command for one transition at one configuration"
EPILOG = TERMS + """
rows: the enabling row of the wanted transition and a disabling row for every other
  transition enabled by the places; g.u > 0 means "moving along u enables it" for the
  enabling row and "keeps it from firing" for a disabling row. status:
  used       in the max-min: g.u* >= t* (= on the active rows)
  dropped    given up by the relaxation (no direction serves every row): not guaranteed
  set_aside  a disabling gain whose contact cannot close before the wanted one along the
             command (the guard): not a constraint
  zero       no direction (a degenerate row)
t*: the maximised margin; feasible: t* > 0 (relaxed: some rows dropped first).
command u: rows mode, u = u*; keep mode, a posture step toward the goal orientation that
  keeps every used row at g.u >= %s t*, plus a preload of %s of the speed into the kept
  contacts, normalised (what the compiled tables store).
--q takes negative values as they are: --q -3.5,-6.2,27.5.""" % (f"{POSTURE_RHO:g}", f"{PRESS:g}")


def add_arguments(p):
    p.add_argument("task", help="task file (YAML)")
    p.add_argument("--from", dest="source", required=True, metavar="MARKING",
                   help="current contact state: comma-separated pairs (b-5,1-e) or null")
    p.add_argument("--to", dest="target", required=True, metavar="MARKING",
                   help="next contact state, one transition away")
    p.add_argument("--q", required=True, metavar="X,Y,ALPHA",
                   help="configuration in the task file's units, e.g. 2.0,2.0,10 or "
                   "-3.5,-6.2,27.5")
    p.add_argument("--solver", choices=("exact", "clarabel"), default="exact",
                   help="exact: the min-norm enumeration the compiler uses; clarabel: cvxpy + "
                   "Clarabel, as the online controller (default: %(default)s)")
    p.add_argument("--contacts", choices=("keep", "rows"), default="keep",
                   help="keep: impose eq. (12) on the contacts the transition keeps (max-min "
                        "in their tangent space, plus a small preload), as the compiled tables; "
                        "rows: (17)-(20) as written, loss rows included (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def parse_marking(text: str, labels) -> frozenset:
    text = text.strip()
    if text.lower() in ("null", "none", "{}", ""):
        return frozenset()
    pairs = [p.strip() for p in text.strip("{}").split(",")]
    for p in pairs:
        if p not in labels:
            near = difflib.get_close_matches(p, sorted(labels), n=4, cutoff=0.3)
            hint = f"nearest: {', '.join(near)}; " if near else ""
            raise DecaError(f"unknown contact pair '{p}' ({hint}{len(labels)} pairs, listed "
                            f"by deca inspect TASK)")
    return frozenset(pairs)


def parse_q(text: str):
    parts = [p.strip() for p in text.split(",")]
    try:
        q = [float(p) for p in parts]
    except ValueError:
        q = None
    if q is None or len(q) != 3 or not all(math.isfinite(v) for v in q):
        raise DecaError(f"--q '{text}' must be three numbers X,Y,ALPHA in the task "
                        f"file's units, e.g. 2.0,2.0,10")
    return q


def run(args) -> int:
    task = load_task_file(args.task)
    q_task = parse_q(args.q)
    an = analyse(task)
    labels = set(an.model.labels)
    src = parse_marking(args.source, labels)
    dst = parse_marking(args.target, labels)
    order = an.order()
    if src not in an.net.markings:
        raise DecaError(f"--from {marking_label(src, order)} is not a contact state of "
                        f"{task.name}'s net (see deca inspect)")
    tr = an.net.between(src, dst)
    if tr is None:
        options = "; ".join(f"{t.name} -> {marking_label(t.target, order)}"
                            for t in an.net.place_enabled(src)) or "none"
        raise DecaError(f"--to {marking_label(dst, order)} is not one transition away from "
                        f"{marking_label(src, order)}; place-enabled: {options}")
    q = np.array(task.units.q_to_internal(q_task), float)
    control = discrete_control(an.net, src, tr)
    kw = dict(solver=args.solver, contacts=args.contacts)
    res = synthesize(an.model, control, q, task.lever, **kw)          # the command
    star = synthesize(an.model, control, q, task.lever, objective="maxmin", press=0.0, **kw)
    full = synthesize(an.model, control, q, task.lever, objective="maxmin", press=0.0,
                      guard=False, **kw)                              # rows before the guard
    report = _report(task, an, src, dst, q_task, q, res, star, full, args, order)
    if args.json:
        emit_json(report)
    else:
        _print_text(report)
    return 0


def _status(k, star, full) -> str:
    name = star.control.rows[k].transition
    if np.linalg.norm(full.G[k]) == 0.0:
        return "zero"
    if name in star.dropped:
        return "dropped"
    if np.linalg.norm(star.G[k]) == 0.0:
        return "set_aside"
    return "used"


def _report(task, an, src, dst, q_task, q, res, star, full, args, order):
    mm, rad = task.units.mm, task.units.rad
    a_out = full.A * np.array([1.0, 1.0, 1.0 / mm])         # (1, 1, length unit per rad)
    qdot = res.qdot * mm                                     # internal, at 1 length unit/s
    qdot_out = [qdot[0] / mm, qdot[1] / mm, qdot[2] / rad]
    G = full.G
    status = [_status(k, star, full) for k in range(len(G))]
    gu, gs = G @ res.u, G @ star.u
    rows = [{"transition": r.transition, "pair": r.pair, "kind": r.kind, "delta": r.delta,
             "target": marking_list(r.target, order), "status": status[k],
             "a": [float(v) for v in a_out[k]], "g": [float(v) for v in G[k]],
             "g_dot_u_star": float(gs[k]), "g_dot_u": float(gu[k])}
            for k, r in enumerate(full.control.rows)]
    used = [k for k, st in enumerate(status) if st == "used"]
    lo = task.q_out([lo for lo, _ in task.region])
    hi = task.q_out([hi for _, hi in task.region])
    inside = all(lo[i] - 1e-9 <= q_task[i] <= hi[i] + 1e-9 for i in range(3))
    keep = args.contacts == "keep"
    return {
        "task": task.name, "file": task.path,
        "units": {"length": task.units.length, "angle": task.units.angle},
        "lever": task.lever / mm,
        "from": marking_list(src, order), "to": marking_list(dst, order),
        "transition": res.control.chosen.name,
        "q": [float(v) for v in q_task],
        "holds_at_q": an.model.marking_at(q) == src,
        "found_at_q": marking_list(an.model.marking_at(q), order),
        "in_region": inside, "region": [[lo[i], hi[i]] for i in range(3)],
        "solver": res.solver, "contacts": args.contacts,
        # pairs held by eq. (12) (keep mode): their loss rows are replaced by the equality,
        # the other rows' g are projected onto the tangent space, u adds the preload `press`
        "kept": list(kept_pairs(res.control)) if keep else [],
        "press": PRESS if keep else 0.0,
        "objective": "posture" if keep else "maxmin",
        "rows": rows,
        "u_star": [float(v) for v in star.u],
        "t": float(star.t), "feasible": bool(star.feasible),
        "u": [float(v) for v in res.u],
        "command_margin": float(min(gu[k] for k in used)) if used else 0.0,
        "qdot": [float(v) for v in qdot_out],
        "dropped": list(star.dropped),
        "seconds": res.seconds,
    }


def _print_text(r) -> None:
    L, A = r["units"]["length"], r["units"]["angle"]
    fmt = lambda m: marking_label(m, list(m))  # noqa: E731  (pairs already in place order)
    print(f"task {r['task']}: {r['transition']} {fmt(r['from'])} -> {fmt(r['to'])} at "
          f"q = ({', '.join(f'{v:g}' for v in r['q'])}) {L}, {L}, {A}")
    if not r["in_region"]:
        box = ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in r["region"])
        print(f"  warning: q is outside the task's compile region ({box}): no table covers it")
    if not r["holds_at_q"]:
        print(f"  note: {fmt(r['from'])} does not hold at this q (the contact model finds "
              f"{fmt(r['found_at_q'])}); the rows are still evaluated there")
    keep = r["contacts"] == "keep"
    print(f"l = {r['lever']:.4g} {L}; contacts {r['contacts']}"
          + (f": {', '.join(r['kept'])} kept by eq. (12) (loss rows replaced by the equality, "
             f"the rows below projected onto its tangent space)" if keep and r["kept"] else ""))
    print("maximised: t* = max over ||u|| <= 1 of min g.u over the rows used; "
          "u* attains it (g.u* >= t* on every used row)")
    print(f"  {'transition':<11}{'pair':<7}{'kind':<11}{'status':<10}{'a = dh/dq':<30}"
          f"{'g':<30}{'g.u*':>10}{'g.u':>10}")
    for row in r["rows"]:
        a = ", ".join(f"{v:+.4f}" for v in row["a"])
        g = ", ".join(f"{v:+.4f}" for v in row["g"])
        print(f"  {row['transition']:<11}{row['pair']:<7}{row['kind']:<11}{row['status']:<10}"
              f"{a:<30}{g:<30}{row['g_dot_u_star']:>+10.6f}{row['g_dot_u']:>+10.6f}")
    print(f"u*    = [{', '.join(f'{v:+.5f}' for v in r['u_star'])}]  the max-min direction "
          f"(x', y', l alpha')")
    state = ("feasible" if r["feasible"] and not r["dropped"] else
             "feasible after relaxation" if r["feasible"] else
             "INFEASIBLE: no direction enables it")
    print(f"t*    = {r['t']:.6f}  {state}  ({r['solver']})")
    if r["dropped"]:
        print(f"dropped (may fire; not guaranteed): {', '.join(r['dropped'])}")
    if keep:
        how = (f"posture step (toward the goal orientation, every used row at g.u >= "
               f"{POSTURE_RHO:g} t*) plus a {r['press']:g} preload into the kept contacts, "
               f"normalised")
    else:
        how = "u* itself"
    print(f"u     = [{', '.join(f'{v:+.5f}' for v in r['u'])}]  the command: {how}; "
          f"min g.u over the used rows {r['command_margin']:+.6f}")
    print(f"q-dot = [{', '.join(f'{v:+.5f}' for v in r['qdot'])}]  ({L}/s, {L}/s, {A}/s at "
          f"1 {L}/s along u; {r['seconds'] * 1e3:.2f} ms)")
