"""Random planar tasks for tests/test_state_search_differential.py, drawn by hypothesis.

Peg-in-hole-like layouts: a peg (convex, with random chamfers, or concave with a wider
head, sometimes with a second, separate polygon) and a fixture (a plate, or a block with a
hole: random clearance per side down to 0.02 mm, a counterbore step, mouth chamfers,
sometimes a separate floating obstacle), written as task YAML and read by the loader
(load_case), the goal marking filled in by the independent classifier of
tests/_state_search_geometry.py.
"""
from __future__ import annotations

import math
from itertools import count

import numpy as np
import yaml
from hypothesis import strategies as st

from compiler.task.load import parse_task

from _state_search_geometry import Geometry


def _letters():
    for n in count():
        s, k = "", n
        while True:
            s = chr(97 + k % 26) + s
            k = k // 26 - 1
            if k < 0:
                break
        if s not in ("y", "n", "no", "on", "off", "yes"):
            yield s


def _outline(pts, vlab, slab):
    return {"outline": [{"vertex": next(vlab), "at": [float(x), float(y)],
                         "surface": next(slab)} for x, y in pts]}


@st.composite
def tasks(draw):
    """A task file's text, and a description for the failure message (y up, mm, deg)."""
    f = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))  # noqa: E731
    w = round(f(4.0, 16.0), 3)                      # peg width
    H = round(f(8.0, 30.0), 3)                      # peg (shaft) length; frame b at its bottom middle
    plate = draw(st.integers(0, 5)) == 0            # a flat plate instead of a hole
    cl = draw(st.sampled_from([0.02, 0.03, 0.05, 0.1, 0.25, 0.6, 1.5]))   # clearance per side
    cr = draw(st.sampled_from([0.02, 0.03, 0.05, 0.1, 0.25, 0.6, 1.5]))
    depth = round(f(3.0, 25.0), 3)
    ch_l = draw(st.sampled_from([0.0, 0.0, round(f(0.1, 1.5), 3)]))  # peg chamfers
    ch_r = draw(st.sampled_from([0.0, 0.0, round(f(0.1, 1.5), 3)]))
    head = draw(st.integers(0, 3)) == 0             # concave peg: a wider head on the shaft
    tab = draw(st.integers(0, 5)) == 0              # a second, separate workpiece polygon
    mouth = draw(st.sampled_from([0.0, 0.0, round(f(0.2, 2.0), 3)]))  # mouth chamfer
    step = draw(st.sampled_from([None, None, (round(f(0.3, 3.0), 3), round(f(0.3, 0.6), 3))]))
    obstacle = draw(st.integers(0, 4)) == 0         # a floating fixture polygon
    alo = -round(f(2.0, 25.0), 2)
    ahi = round(f(2.0, 25.0), 2)
    seat = draw(st.sampled_from(["middle", "left", "right"]))
    start_contact = draw(st.booleans())
    xs = round(f(-3.0, 3.0), 3)                     # the initial pose's x offset
    if head and (plate or abs(H - depth) < 0.5):
        head = False
    hw = w / 2 + max(cl, cr) + mouth + (step[0] if step else 0) + round(f(0.5, 3.0), 3)
    hh = round(f(1.0, 4.0), 3)

    wl = wn = _letters()            # vertices and surfaces share one set of labels
    # workpiece outline (CCW in x-y, y up): bottom, right side, top, left side
    bottom = []
    bottom += [(-w / 2, ch_l), (-w / 2 + ch_l, 0.0)] if ch_l else [(-w / 2, 0.0)]
    bottom += [(w / 2 - ch_r, 0.0), (w / 2, ch_r)] if ch_r else [(w / 2, 0.0)]
    if head:
        top = [(w / 2, H), (hw, H), (hw, H + hh), (-hw, H + hh), (-hw, H), (-w / 2, H)]
    else:
        top = [(w / 2, H), (-w / 2, H)]
    polys = [_outline(bottom + top, wl, wn)]
    if tab:
        y0 = H + (hh if head else 0) + 1.0
        polys.append(_outline([(-1.5, y0), (1.5, y0), (0.0, y0 + 2.0)], wl, wn))
    work = {"mass": 0.1, "polygons": polys}

    fl = fn = (str(i) for i in count(1))
    big = 40.0
    if plate:
        fpts = [(-big, -10.0), (big, -10.0), (big, 0.0), (-big, 0.0)]
        floor = 0.0
    else:
        L, R = -w / 2 - cl, w / 2 + cr                # the hole's bottom section
        floor = -depth
        right = [(R, floor)]
        if step:
            sw, sd = step
            sd = min(sd * depth, depth - 0.5)
            right += [(R, -sd), (R + sw, -sd)]
            Lt, Rt = L - sw, R + sw
        else:
            Lt, Rt = L, R
        if mouth:
            right += [(Rt, -mouth * 0.5), (Rt + mouth, 0.0)]
        else:
            right += [(Rt, 0.0)]
        left = [(Lt - mouth, 0.0), (Lt, -mouth * 0.5)] if mouth else [(Lt, 0.0)]
        if step:
            left += [(L - step[0], -sd), (L, -sd)]
        left += [(L, floor)]
        # CCW: along the bottom, up the right outer side, left along the top to the hole,
        # down its right wall (right[::-1]), across the floor, up its left wall
        # (left[::-1]), left along the top
        fpts = ([(-big, floor - 10.0), (big, floor - 10.0), (big, 0.0)] + right[::-1]
                + left[::-1] + [(-big, 0.0)])
    fpolys = [_outline(fpts, fl, fn)]
    if obstacle:
        ox = (w / 2 + max(cl, cr) + 6.0) * (1 if xs >= 0 else -1)
        fpolys.append(_outline([(ox - 1.0, 6.0), (ox + 1.0, 6.0), (ox + 1.0, 8.0),
                                (ox - 1.0, 8.0)], fl, fn))
    fixture = {"polygons": fpolys}

    # goal: seated (shaft on the floor, or the head on the top surface)
    if plate:
        gx = xs
    else:
        gx = {"middle": (cr - cl) / 2, "left": -cl, "right": cr}[seat]
    if head and H < depth:
        gy = -H                    # the shaft is shorter than the hole: the head rests on top
    else:
        gy = floor                 # the shaft on the floor (the plate's top for a plate)
    gy = float(gy)
    goal = [float(gx), gy, 0.0]
    # initial: tilted above the opening, free or resting on its lowest corner
    a0 = round(f(0.5, min(ahi, 10.0)), 2)
    init = [xs, 3.0, a0]
    verts = np.array([v["at"] for p in polys for v in p["outline"]])
    ca, sa = math.cos(math.radians(a0)), math.sin(math.radians(a0))
    rot = verts @ np.array([[ca, sa], [-sa, ca]])
    low = int(np.argmin(rot[:, 1]))
    if start_contact and not plate:
        # the lowest corner on the top surface right of the opening
        edge = Rt + mouth
        xc = edge + 0.5 + round(f(0.0, 2.0), 3)
        init = [float(xc - rot[low, 0]), float(-rot[low, 1]), a0]
    y_top = max(init[1], 2.0) + round(f(0.5, 4.0), 3)
    x_half = max(abs(init[0]), abs(gx)) + round(f(1.0, 4.0), 3)
    y_lo = min(gy, init[1]) - round(f(0.2, 2.0), 3)
    doc = {
        "deca_task": 1, "name": "random", "units": {"length": "mm", "angle": "deg"},
        "workpiece": work, "fixture": fixture,
        "contact": {"friction": 0.2, "damage_force": 50},
        "initial": {"pose": init, "uncertainty": [0.1, 0.1, 1.0]},
        "goal": {"marking": [], "pose": goal, "tolerance": [0.01, 0.01, 0.5]},
        "compile": {"region": {"x": [-x_half, x_half], "y": [y_lo, y_top],
                               "alpha": [alo, ahi]}, "grid": [4, 4, 4]},
    }
    seed = draw(st.integers(0, 2 ** 31 - 1))
    return doc, seed


def load_case(doc):
    """(task, text) with the goal marking filled in by the independent classifier, or
    (None, reason) when the loader refuses the layout (an overlap at a pose)."""
    from compiler.task.load import TaskError
    geo = Geometry.from_doc(doc)
    act, amb = geo.classify(np.array([geo.goal]))
    if amb[0]:
        return None, "ambiguous goal"
    doc = dict(doc, goal=dict(doc["goal"], marking=[geo.labels[i]
                                                    for i in np.flatnonzero(act[0])]))
    text = yaml.safe_dump(doc, sort_keys=False)
    try:
        return parse_task(text, "random.yaml"), text
    except TaskError as exc:
        if "overlaps" in str(exc):
            return None, str(exc)
        raise

