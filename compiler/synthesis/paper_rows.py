"""The paper's Example 4.2: the inequality rows (22)-(36) exactly as printed, Table 1.

Each printed row is "r q-dot < 0" (enabling, eq. (17) already multiplied out) or
"r q-dot >= 0" (disabling, (18)/(19)). With u = W q-dot, W = diag(1, 1, l), they become the
unit rows g = -r W^-1/|r W^-1| (enabling) and g = +r W^-1/|r W^-1| (disabling) of
compiler.synthesis.controls, and the max-min (26) is maxmin_exact on those rows.

Lengths in cm (the paper's), angles in rad. `python -m compiler.synthesis.paper_rows` prints the
side-by-side tables of docs/paper_example.md.
"""
from __future__ import annotations

import math

import numpy as np

# Table 1
TABLE1 = {"x": 2.0, "y": 2.0, "alpha": math.radians(10.0), "r1": 1.0, "r2": 1.5}
# l of eq. (21): distance from frame b's origin to the contact vertex b = (r1, 2 r2), as
# `lever: auto` in tasks/single_peg.yaml. The text gives no value.
LEVER = math.hypot(TABLE1["r1"], 2 * TABLE1["r2"])

# the printed solutions [x', y', l alpha'] (27), (31), (37)
PRINTED = {1: (-0.9988, -0.0210, -0.0453), 2: (0.0456, 0.99, -0.1335),
           3: (-0.2546, 0.9329, 0.2549)}

# event: (enabling equation, disabling equations) as printed
EVENTS = {1: (22, (23, 24, 25)), 2: (28, (29,)), 3: (32, (33, 34, 35, 36))}
TRANSITION = {1: "t11", 2: "t19", 3: "t15"}
LABEL = {22: "a2", 23: "a1", 24: "a4", 25: "a5", 28: "a1", 29: "a2",
         32: "a3", 33: "a2", 34: "a1", 35: "a6", 36: "a7"}


def printed_rows(x, y, alpha, r1, r2) -> dict:
    """{equation number: r (3,)} for (22)-(25), (28)-(29), (32)-(36), as printed."""
    c, s = math.cos(alpha), math.sin(alpha)
    rows = {
        22: [c, s, -x * s + y * c],
        23: [0, 1, r1 * c - 2 * r2 * s],
        24: [-s, c, -x * c - y * s],
        25: [0, 1, -r1 * c - 2 * r2 * s],
        28: [0, -1, -r1 * c + 2 * r2 * s],
        29: [c, s, -x * s + y * c],
        32: [1, 0, -r1 * s - 2 * r2 * c],
        33: [c, s, -x * s + y * c],
        34: [0, 1, -r1 * c + 2 * r2 * s],
        35: [-s, c, -x * c - y * s],
        36: [1, 0, r1 * s - 2 * r2 * c],
    }
    return {k: np.array(v, float) for k, v in rows.items()}


def event_rows(event, lever=LEVER, drop=(), params=None):
    """(equations, R raw (m, 3), G unit rows in u-space (m, 3)) of one event; rows[0] enabling."""
    rows = printed_rows(**(params or TABLE1))
    en, dis = EVENTS[event]
    eqs = [en] + [k for k in dis if k not in drop]
    R = np.array([rows[k] for k in eqs])
    signs = np.array([-1.0] + [1.0] * (len(eqs) - 1))
    Gu = R * np.array([1.0, 1.0, 1.0 / lever]) * signs[:, None]
    return eqs, R, Gu / np.linalg.norm(Gu, axis=1, keepdims=True)


def check(event, u, lever=LEVER, drop=()):
    """Per printed row: a q-dot (q-dot = W^-1 u) and its signed distance g . u; ok flags."""
    eqs, R, G = event_rows(event, lever, drop)
    qdot = np.asarray(u, float) * np.array([1.0, 1.0, 1.0 / lever])
    aq = R @ qdot
    ok = np.concatenate([[aq[0] < 0], aq[1:] >= 0])
    return eqs, aq, G @ np.asarray(u, float), ok


def _report(lever):
    from compiler.synthesis.maxmin import maxmin_exact

    lines = [f"l = {lever:.4f} cm", "",
             "| event | eq. | row | printed: a q-dot | printed: g.u | ours: a q-dot | ours: g.u |",
             "|---|---|---|---|---|---|---|"]
    sols = {}
    for ev, drop in ((1, ()), (2, ()), (3, ()), (3, (35,))):
        eqs, _, G = event_rows(ev, lever, drop)
        t, u = maxmin_exact(G[None])
        sols[(ev, drop)] = (t[0], u[0])
        _, aq_p, gu_p, ok_p = check(ev, PRINTED[ev], lever, drop)
        _, aq_o, gu_o, _ = check(ev, u[0], lever, drop)
        for k, eq in enumerate(eqs):
            rel = "< 0" if k == 0 else ">= 0"
            flag = "" if ok_p[k] else " **violated**"
            name = f"{ev}" + (" without (35)" if drop else "")
            lines.append(f"| {name} | ({eq}) | {LABEL[eq]} q' {rel} | {aq_p[k]:+.4f}{flag} | "
                         f"{gu_p[k]:+.4f} | {aq_o[k]:+.4f} | {gu_o[k]:+.4f} |")
    lines += ["", "| event | printed [x', y', l a'] | ours u | ours t | max abs diff |",
              "|---|---|---|---|---|"]
    for (ev, drop), (t, u) in sols.items():
        p = np.array(PRINTED[ev])
        name = f"{ev}" + (" without (35)" if drop else " as printed")
        lines.append(f"| {name} | {np.round(p, 4).tolist()} | {np.round(u, 4).tolist()} | "
                     f"{t:.4f} | {np.abs(u - p).max():.4f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    for lev in (LEVER, 1.0):
        print(_report(lev), "\n")
