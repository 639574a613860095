"""`deca inspect --draw`: the task figure (compiler/sketch.py + compiler/draw.py) and the net's
SVG text; the pure sketch checked against the contact model and the state search."""
from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from compiler.model.analysis import analyse
from compiler.model.geometry import outward_normals
from compiler.plan.planner import plan
from compiler.sketch import sketch, trajectory_poses, uncertainty_corners
from compiler.task.load import load_task
from compiler.task.records import marking_label
from deca.cli import main

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
NAMES = ["dual_peg", "corner_block"]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _texts(svg: Path) -> list:
    """Every <text> element's string in an SVG (matplotlib with svg.fonttype none)."""
    root = ET.parse(svg).getroot()
    return ["".join(e.itertext()).strip() for e in root.iter("{http://www.w3.org/2000/svg}text")]


def _task_labels(task) -> Counter:
    return Counter(str(lab) for body in (task.workpiece, task.fixture) for p in body.polygons
                   for lab in (*p.vertex_labels, *p.surface_labels))


@pytest.fixture(scope="module", params=NAMES)
def analysed(request):
    """(analysis, plan) of a task, computed here, independently of the command."""
    an = analyse(load_task(TASKS / f"{request.param}.yaml"))
    return an, plan(an)


@pytest.fixture(scope="module")
def drawn(analysed, tmp_path_factory):
    """deca inspect TASK --draw (SVG, into folders that do not exist yet) --graph net.svg
    --json: (analysis, plan, report, task svg, net svg)."""
    an, p = analysed
    base = tmp_path_factory.mktemp("draw")
    svg, net = base / "new" / "sub" / "task.svg", base / "net.svg"
    code, out, err = _run(["inspect", an.task.path, "--draw", str(svg), "--graph", str(net),
                           "--json"])
    assert code == 0, err
    return an, p, json.loads(out), svg, net


# --- the command --------------------------------------------------------------------------

def test_json_names_the_drawn_file(drawn):
    _, _, report, svg, _ = drawn
    assert report["draw"] == str(svg)


def test_svg_has_every_label_and_state(drawn):
    an, p, _, svg, _ = drawn
    texts = _texts(svg)
    have = Counter(texts)
    for lab, n in _task_labels(an.task).items():
        assert have[lab] >= n, f"label {lab} drawn {have[lab]} times, expected {n}"
    names = [marking_label(m, an.order()) for m in p.trajectory]
    assert len(names) >= 3
    for k, name in enumerate(names):
        assert f"{k}: {name}" in texts, name
    unit = an.task.units.length
    assert f"x [{unit}]" in texts
    assert (f"y [{unit}] (down)" if an.task.y_axis_down else f"y [{unit}]") in texts


def test_net_svg_names_the_planned_transitions(drawn):
    _, p, _, _, net = drawn
    texts = set(_texts(net))
    assert p.transitions and set(p.transitions) <= texts
    assert any(t.startswith("planned trajectory") and ", ".join(p.transitions) in t
               for t in texts)


def _png_size(path: Path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24]), len(data)


def test_png_from_a_task(tmp_path):
    out = tmp_path / "corner.png"
    code, stdout, err = _run(["inspect", str(TASKS / "corner_block.yaml"), "--draw", str(out)])
    assert code == 0, err
    (w, h), size = _png_size(out)
    assert 800 <= w <= 4000 and 300 <= h <= 3000 and 20_000 < size < 1_000_000
    assert f"task drawn to {out}" in stdout


def test_png_from_a_table_file(dual_table_8, tmp_path):
    """From a table file: its embedded task, its stored plan."""
    out = tmp_path / "dual.png"
    code, stdout, err = _run(["inspect", dual_table_8, "--draw", str(out)])
    assert code == 0, err
    (w, h), size = _png_size(out)
    assert 800 <= w <= 4000 and 300 <= h <= 3000 and 20_000 < size < 1_000_000
    assert f"task drawn to {out}" in stdout and "checksums verified" in stdout


@pytest.mark.parametrize("draw", ["DIR", "DIR/task.pdf", "DIR/task.txt", "DIR/task",
                                  "/proc/task.png"])
def test_draw_refused_before_work(tmp_path, draw):
    code, stdout, err = _run(["inspect", str(TASKS / "dual_peg.yaml"), "--draw",
                              draw.replace("DIR", str(tmp_path))])
    assert code == 2 and stdout == "" and err.count("\n") == 1, err
    assert err.startswith("deca inspect: error: --draw") and list(tmp_path.iterdir()) == []


# --- the pure sketch ----------------------------------------------------------------------

def test_workpiece_outline_is_where_the_contact_model_puts_it(analysed):
    """h of every workpiece-vertex pair at the initial pose (the contact model), recomputed
    from the sketch's outline and the fixture's surfaces: the same numbers."""
    an, _ = analysed
    task = an.task
    sk = sketch(task)
    mm = task.units.mm
    at = {lab: np.asarray(pt) * mm for poly, pts in zip(task.workpiece.polygons, sk.initial.outlines)
          for lab, pt in zip(poly.vertex_labels, pts)}
    surfaces = {}
    for poly in task.fixture.polygons:
        pts = np.asarray(poly.vertices, float)
        for i, (lab, n) in enumerate(zip(poly.surface_labels, outward_normals(pts))):
            surfaces[lab] = (pts[i], n)
    ev = an.model.evaluate(np.asarray(task.initial_pose, float)[None])
    checked = 0
    for k, pair in enumerate(an.model.pairs):
        if not pair.workpiece_vertex:
            continue
        d, n = surfaces[pair.surface]
        assert float(n @ (at[pair.vertex] - d)) == pytest.approx(float(ev.h[0, k]), abs=1e-9)
        checked += 1
    assert checked >= 8


def test_ghosts_are_the_uncertainty_box_corners(analysed):
    an, _ = analysed
    task = an.task
    sk = sketch(task)
    assert len(sk.ghosts) == 8
    q0, half = np.asarray(task.initial_pose), np.asarray(task.initial_uncertainty)
    corners = {tuple(np.sign(np.round((np.asarray(g.q) - q0) / half, 9))) for g in sk.ghosts}
    assert len(corners) == 8 and all(0 not in c for c in corners)
    flat = dataclasses.replace(task, initial_uncertainty=(half[0], 0.0, half[2]))
    assert len(uncertainty_corners(flat)) == 4
    assert uncertainty_corners(dataclasses.replace(task, initial_uncertainty=(0, 0, 0))) == []


def test_trajectory_poses_are_samples_of_their_states(analysed):
    an, p = analysed
    task = an.task
    poses = trajectory_poses(task, p.trajectory, an.space.samples)
    assert [m for m, _ in poses] == list(p.trajectory)
    assert poses[0][1] == pytest.approx(task.initial_pose)
    w = np.array([1.0, 1.0, task.lever])
    prev = np.asarray(task.initial_pose)
    for m, q in poses:
        assert an.model.marking_at(np.asarray(q)) == m, marking_label(m, an.order())
        if m != p.trajectory[0]:
            s = np.asarray(an.space.samples[m])
            d = np.sqrt((((s - prev) * w) ** 2).sum(1))
            assert np.any(np.all(s == q, axis=1))                # one of its samples
            assert d.min() == pytest.approx(np.sqrt((((np.asarray(q) - prev) * w) ** 2).sum()))
        prev = np.asarray(q)
    sk = sketch(task, p.trajectory, an.space.samples, an.order())
    assert [s.name for s in sk.trajectory] == [marking_label(m, an.order()) for m in p.trajectory]
    tags = np.array([s.tag for s in sk.trajectory])
    gaps = np.hypot(*(tags[:, None] - tags[None]).transpose(2, 0, 1))
    assert gaps[np.triu_indices(len(tags), 1)].min() > 0             # no number hides another


def _inside(pt, poly) -> bool:
    x, y = pt
    inside = False
    for (x1, y1), (x2, y2) in zip(poly, np.roll(poly, -1, 0)):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def test_labels_every_one_once_just_outside(analysed):
    an, _ = analysed
    task = an.task
    sk = sketch(task)
    for body, outlines in (("workpiece", sk.initial.outlines), ("fixture", sk.fixture)):
        mine = [lab for lab in sk.labels if lab.body == body]
        polys = getattr(task, body).polygons
        assert Counter((lab.kind, lab.text) for lab in mine) == Counter(
            [("vertex", str(v)) for p in polys for v in p.vertex_labels]
            + [("surface", str(s)) for p in polys for s in p.surface_labels])
        for lab in mine:
            assert not any(_inside(lab.xy, o) for o in outlines), (body, lab.text)
            assert 0 < np.hypot(*np.subtract(lab.xy, lab.anchor)) < 0.1 * np.ptp(
                np.vstack(sk.initial.outlines), 0).max()
        for poly, pts in zip(polys, outlines):                    # surface labels: midpoints
            n = outward_normals(pts)
            for i, s in enumerate(poly.surface_labels):
                lab = next(lab for lab in mine if lab.kind == "surface" and lab.text == str(s))
                mid = 0.5 * (pts[i] + pts[(i + 1) % len(pts)])
                assert lab.anchor == pytest.approx(tuple(mid))
                assert float(np.subtract(lab.xy, lab.anchor) @ n[i]) > 0
    (xlo, xhi), (ylo, yhi) = sk.bounds
    every = np.vstack([*sk.fixture, *sk.initial.outlines, *sk.goal.outlines])
    assert xlo <= every[:, 0].min() and every[:, 0].max() <= xhi
    assert ylo <= every[:, 1].min() and every[:, 1].max() <= yhi
    assert sk.unit == task.units.length and sk.y_axis_down == task.y_axis_down


def test_sketch_imports_no_matplotlib():
    code = ("import sys; import compiler.sketch; "
            "sys.exit('matplotlib' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode == 0
