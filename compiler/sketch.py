"""A task as plain data for its picture (`deca inspect --draw`): outlines, labels, poses.

Pure numpy, no matplotlib (compiler/draw.py draws a Sketch). Every coordinate of a Sketch
is in the task file's length unit, in frame a (the fixture's), so the figure's axes read as
the file does; configurations q are kept in internal units (mm, mm, rad) next to them.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from compiler.model.geometry import outward_normals, transform
from compiler.task.records import Task, marking_label

LABEL_OFFSET = 0.025     # label distance from its vertex or edge, as a fraction of the
                         # workpiece's diameter
TAG_SEPARATION = 0.04    # least distance between two trajectory numbers, same fraction


@dataclass(frozen=True)
class Label:
    text: str
    xy: tuple            # where the text is centred (task length unit)
    anchor: tuple        # the vertex or edge midpoint it names (task length unit)
    kind: str            # "vertex" or "surface"
    body: str            # "workpiece" or "fixture"


@dataclass(frozen=True)
class Pose:
    """The workpiece at one configuration: its polygons' outlines in frame a."""

    q: tuple             # (mm, mm, rad)
    outlines: tuple      # ((n, 2) arrays in the task's length unit, one per polygon)
    name: str = ""       # a contact state's label ({a-10, 2-e}, null) for trajectory poses
    tag: tuple = ()      # where a trajectory pose's number goes: frame b's origin, moved
                         #   right past the tags before it that it would cover


@dataclass(frozen=True)
class Sketch:
    unit: str            # the task's length unit: the axes' unit
    y_axis_down: bool    # the task is drawn with y pointing down (view: {y_axis: down})
    fixture: tuple       # outlines of the fixture's polygons
    initial: Pose        # the workpiece at the initial pose
    ghosts: tuple        # Poses at the corners of the initial uncertainty box (up to 2^3)
    goal: Pose           # the workpiece at the goal pose
    trajectory: tuple    # Poses, one per marking of the planned trajectory
    labels: tuple        # every vertex and surface label of both bodies (Label)
    bounds: tuple        # ((xlo, xhi), (ylo, yhi)) of everything drawn, unpadded


def outlines_at(task: Task, q) -> tuple:
    """The workpiece's polygons at configuration q (mm, mm, rad), in frame a, in the task's
    length unit (geometry.transform, as the contact model places them)."""
    k = 1.0 / task.units.mm
    return tuple(transform(np.asarray(p.vertices, float), np.asarray(q, float)) * k
                 for p in task.workpiece.polygons)


def uncertainty_corners(task: Task) -> list:
    """The corners of the initial uncertainty box, q0 + (+-dx, +-dy, +-dalpha): 2^3 of them,
    fewer where a half-width is zero (the corner would repeat); internal units."""
    q0 = np.asarray(task.initial_pose, float)
    half = np.asarray(task.initial_uncertainty, float)
    signs = [(-1.0, 1.0) if h > 0 else (0.0,) for h in half]
    return [tuple(q0 + np.array(s) * half) for s in itertools.product(*signs)
            if any(s)]


def trajectory_poses(task: Task, trajectory, samples: dict, lever: float | None = None) -> list:
    """One configuration per marking of `trajectory` (mm, mm, rad), [(marking, q)]: the
    initial pose for the first marking (a plan starts in the initial pose's state), then
    each marking's sample nearest the previous configuration in
    sqrt(dx^2 + dy^2 + (l dalpha)^2), l the task's lever, so that the sequence reads as one
    motion. A later marking without samples is skipped."""
    w = np.array([1.0, 1.0, task.lever if lever is None else lever])
    prev = np.asarray(task.initial_pose, float)
    out = []
    for k, m in enumerate(trajectory):
        m = frozenset(m)
        if k > 0:
            q = np.asarray(samples.get(m, ()), float).reshape(-1, 3)
            if not len(q):
                continue
            prev = q[int(np.argmin((((q - prev) * w) ** 2).sum(1)))]
        out.append((m, tuple(float(v) for v in prev)))
    return out


def _xy(p) -> tuple:
    return (float(p[0]), float(p[1]))


def _labels(polys, body: str, offset: float) -> list:
    """Vertex labels just outside their vertex (along the mean of the two edges' outward
    normals), surface labels just outside their edge's midpoint."""
    out = []
    for pts, vlabels, slabels in polys:
        n = outward_normals(pts)
        for i, text in enumerate(vlabels):
            d = n[i - 1] + n[i]                     # edges i-1 -> i and i -> i+1
            norm = float(np.hypot(*d))
            d = d / norm if norm > 1e-9 else n[i]
            out.append(Label(str(text), _xy(pts[i] + offset * d), _xy(pts[i]), "vertex", body))
        for i, text in enumerate(slabels):
            mid = 0.5 * (pts[i] + pts[(i + 1) % len(pts)])
            out.append(Label(str(text), _xy(mid + offset * n[i]), _xy(mid), "surface", body))
    return out


def sketch(task: Task, trajectory=(), samples=None, order=None) -> Sketch:
    """The picture of a task: fixture, workpiece at the initial pose with every label of
    both bodies, ghosts at the uncertainty box's corners, the goal pose, and one pose per
    marking of `trajectory` (markings; `samples`: marking -> (k, 3) configurations, as the
    state search's StateSpace.samples), named as marking_label spells it in `order`."""
    k = 1.0 / task.units.mm
    fixture = tuple(np.asarray(p.vertices, float) * k for p in task.fixture.polygons)
    q0 = tuple(float(v) for v in task.initial_pose)
    initial = Pose(q0, outlines_at(task, q0))
    ghosts = tuple(Pose(q, outlines_at(task, q)) for q in uncertainty_corners(task))
    goal = Pose(tuple(float(v) for v in task.goal_pose), outlines_at(task, task.goal_pose))
    wp = np.vstack(initial.outlines)
    size = float(np.ptp(wp, 0).max())
    steps, tags = [], []
    for m, q in trajectory_poses(task, trajectory, samples or {}):
        tag = np.array(q[:2]) * k
        while any(np.hypot(*(tag - t)) < TAG_SEPARATION * size for t in tags):
            tag = tag + (TAG_SEPARATION * size, 0.0)
        tags.append(tag)
        steps.append(Pose(q, outlines_at(task, q), marking_label(m, order), _xy(tag)))
    steps = tuple(steps)
    offset = LABEL_OFFSET * size
    labels = (_labels([(f, p.vertex_labels, p.surface_labels)
                       for f, p in zip(fixture, task.fixture.polygons)], "fixture", offset)
              + _labels([(o, p.vertex_labels, p.surface_labels)
                         for o, p in zip(initial.outlines, task.workpiece.polygons)],
                        "workpiece", offset))
    every = np.vstack([*fixture, *(o for pose in (initial, goal, *ghosts, *steps)
                                   for o in pose.outlines),
                       np.array([lab.xy for lab in labels]),
                       np.array([p.tag for p in steps]).reshape(-1, 2)])
    lo, hi = every.min(0), every.max(0)
    return Sketch(task.units.length, bool(task.y_axis_down), fixture, initial, ghosts, goal,
                  steps, tuple(labels), ((float(lo[0]), float(hi[0])),
                                         (float(lo[1]), float(hi[1]))))
