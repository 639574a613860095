"""Read a task file, validate all of it, and return a Task in internal units.

Validation happens here, before any work: structure (schema.py), labels, polygons, the
region, the initial pose (no overlap) and the goal (realizable at its pose). Every failure
is a TaskError naming file, line and key path.
"""
from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from compiler.model import geometry
from compiler.errors import TaskError
from compiler.synthesis.approach import default_brake_time, default_touch_speed
from compiler.task.records import Body, ListedTransition, Polygon, Task, Wrist
from compiler.task.schema import TaskSpec
from compiler.task.units import Units
from compiler.task.yamlio import Document, read_yaml

WORKPIECE_LABEL = re.compile(r"^[a-z]+$")
FIXTURE_LABEL = re.compile(r"^[0-9]+$")
PAIR_LABEL = re.compile(r"^([a-z]+|[0-9]+)-([a-z]+|[0-9]+)$")


def load_task(path) -> Task:
    """Load and fully validate a task file (raises TaskError)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TaskError("no such file", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskError(f"cannot read: {exc}", file=str(path)) from None
    return parse_task(text, str(path))


def parse_task(text: str, file: str = "<task>") -> Task:
    doc = read_yaml(text, file)
    if not isinstance(doc.data, dict):
        raise doc.error((), "a task file is a mapping of keys (deca_task, name, units, ...)")
    spec = _validate_schema(doc)
    units = Units(spec.units.length, spec.units.angle, spec.units.force, spec.units.mass)
    workpiece = _body(doc, spec.workpiece.polygons, "workpiece", units, WORKPIECE_LABEL,
                      "letters (a, b, ..., e)")
    fixture = _body(doc, spec.fixture.polygons, "fixture", units, FIXTURE_LABEL,
                    "numbers (1, 2, ..., 10)")
    mm, rad = units.mm, units.rad

    def q_in(v):
        return (float(v[0]) * mm, float(v[1]) * mm, float(v[2]) * rad)

    region = []
    for axis, scale in (("x", mm), ("y", mm), ("alpha", rad)):
        lo, hi = getattr(spec.compile.region, axis)
        if not lo < hi:
            raise doc.error(("compile", "region", axis), f"range [{lo}, {hi}] is empty: "
                                                          f"give [low, high] with low < high")
        region.append((lo * scale, hi * scale))
    region = tuple(region)
    initial = q_in(spec.initial.pose)
    goal = q_in(spec.goal.pose)
    for key, q in ((("initial", "pose"), initial), (("goal", "pose"), goal)):
        for k, axis in enumerate(("x", "y", "alpha")):
            lo, hi = region[k]
            if not lo <= q[k] <= hi:
                raise doc.error(key, f"{axis} = {spec_value(spec, key)[k]} lies outside "
                                     f"compile.region.{axis}")

    if spec.lever == "auto":
        # eq. (21): l is the distance from the contact point to frame b's origin; the
        # farthest workpiece vertex is the largest lever any contact can act through.
        lever = max(math.hypot(*v) for p in workpiece.polygons for v in p.vertices)
        lever_auto = True
    else:
        lever, lever_auto = float(spec.lever) * mm, False

    area_total, inertia_per_density = 0.0, 0.0
    for poly in workpiece.polygons:
        area, _, j = geometry.polygon_inertia(np.array(poly.vertices))
        area_total += area
        inertia_per_density += j
    mass = spec.workpiece.mass * units.kg
    inertia = mass * inertia_per_density / area_total
    touch_speed = (float(spec.contact.touch_speed) * mm if spec.contact.touch_speed
                   else default_touch_speed(spec.contact.damage_force * units.newton, mass))
    if not math.isfinite(touch_speed):
        raise doc.error(("contact",), "the default touch_speed, 0.5 * damage_force * 1 ms / "
                        "mass, overflows: give contact.touch_speed")

    w = spec.wrist
    wrist = Wrist(
        stiffness=(float(w.stiffness) * units.newton / mm if w.stiffness is not None
                   else Wrist.stiffness),
        angular_stiffness=(float(w.angular_stiffness) * units.newton * mm
                           if w.angular_stiffness is not None else None),
        damping_ratio=float(w.damping_ratio))

    net = spec.net
    places = tuple(net.places) if net and net.places is not None else None
    transitions = None
    if net and net.transitions is not None:
        transitions = []
        for i, t in enumerate(net.transitions):
            src, dst = frozenset(t.source), frozenset(t.to)
            # compare spelling-independently ('1-e' and Table 3's 'e-1' are one pair); the
            # exact check is repeated on canonical labels in _check_against_geometry
            changed = _unordered(src) ^ _unordered(dst)
            if len(changed) != 1:
                raise doc.error(("net", "transitions", i), f"transition {t.name} changes "
                                f"{len(changed)} contact pairs; a transition gains or "
                                f"loses exactly one")
            transitions.append(ListedTransition(t.name, src, dst))
        transitions = tuple(transitions)

    task = Task(
        name=spec.name, path=file, text=text,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(), units=units,
        description=spec.description.strip(), y_axis_down=spec.view.y_axis == "down",
        workpiece=workpiece, fixture=fixture, mass=mass, inertia=inertia,
        friction=float(spec.contact.friction),
        damage_force=float(spec.contact.damage_force) * units.newton,
        touch_speed=touch_speed,
        brake_time=float(spec.contact.brake_time or 0.0),   # 0: derived below
        lever=lever, lever_auto=lever_auto,
        initial_pose=initial,
        initial_uncertainty=tuple(float(v) * s for v, s in
                                  zip(spec.initial.uncertainty, (mm, mm, rad))),
        goal_marking=frozenset(spec.goal.marking), goal_pose=goal,
        goal_tolerance=tuple(float(v) * s for v, s in zip(spec.goal.tolerance, (mm, mm, rad))),
        region=region, grid=tuple(spec.compile.grid),
        net_mode=net.mode if net else "restrict", net_places=places,
        net_transitions=transitions, lines=dict(doc.lines),
        wrist=wrist, reaction_time=float(spec.contact.reaction_time),
        force_bound=bool(spec.contact.force_bound),
        calibration=tuple(float(v) * s for v, s in zip(spec.calibration, (mm, mm, rad))),
    )
    if spec.contact.brake_time is None:
        from dataclasses import replace
        brake_time = default_brake_time(task)
        if not math.isfinite(brake_time):
            raise doc.error(("contact",), "the default brake_time, (reaction_time + the "
                            "wrist's lag) / (pi / 4), is not finite: the wrist's stiffness, "
                            "or stiffness x lever^2 about the grip, is too small for its "
                            "damping; give contact.brake_time")
        task = replace(task, brake_time=brake_time)
    return _check_against_geometry(task, doc)


def _unordered(labels) -> frozenset:
    return frozenset(frozenset(x.split("-", 1)) for x in labels)


def spec_value(spec, key):
    obj = spec
    for k in key:
        obj = getattr(obj, k)
    return obj


def _validate_schema(doc: Document) -> TaskSpec:
    try:
        return TaskSpec.model_validate(doc.data)
    except ValidationError as exc:
        errors = exc.errors()
        # a misspelt key shows up as both 'missing' and 'extra_forbidden'; the unknown key
        # is the one to name (pydantic reports the missing one first)
        err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
        loc = tuple(err["loc"])
        # pydantic reports union branches as extra loc parts (e.g. 'int', 'str'); keep the
        # path into the document only.
        path = _doc_path(doc.data, loc)
        kind = err["type"]
        if kind == "extra_forbidden":
            allowed = _allowed_keys(path[:-1])
            msg = f"unknown key '{path[-1]}'" + (f" (allowed: {', '.join(allowed)})"
                                                  if allowed else "")
        elif kind == "missing":
            msg = f"missing required key '{path[-1]}'" if path else "missing key"
            path_for_line = path[:-1]
            raise doc.error(path_for_line, msg) from None
        else:
            got = err.get("input")
            shown = repr(got) if not isinstance(got, (dict, list)) else type(got).__name__
            msg = f"{err['msg'].rstrip('.')} (got {shown})"
        raise doc.error(path, msg) from None


def _doc_path(data, loc) -> tuple:
    """The prefix of a pydantic loc that addresses real document nodes."""
    out, node = [], data
    for part in loc:
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and not out or isinstance(node, dict):
            out.append(part)  # a missing or unknown key
            break
        else:
            break
    return tuple(out)


def _allowed_keys(path) -> list:
    from compiler.task.schema import TaskSpec as model
    cls = model
    for part in path:
        if isinstance(part, int):
            continue
        field = cls.model_fields.get(part)
        if field is None:
            return []
        ann = field.annotation
        cls = _model_in(ann)
        if cls is None:
            return []
    return [f.alias or name for name, f in cls.model_fields.items()]


def _model_in(ann):
    from pydantic import BaseModel
    import typing
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in typing.get_args(ann):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _body(doc, polygons, name, units, pattern, hint) -> Body:
    seen: dict = {}
    out = []
    for pi, poly in enumerate(polygons):
        base = (name, "polygons", pi, "outline")
        pts, vlabels, slabels = [], [], []
        for vi, entry in enumerate(poly.outline):
            for key in ("vertex", "surface"):
                label = str(getattr(entry, key))
                where = base + (vi, key)
                if not pattern.fullmatch(label):  # not match: '$' would accept "a\n"
                    raise doc.error(where, f"{name} labels are {hint}; got '{label}'")
                if label in seen:
                    raise doc.error(where, f"duplicate label '{label}' (already used at "
                                           f"{seen[label]}); vertices and surfaces of one "
                                           f"body share one set of labels")
                seen[label] = f"line {doc.line_of(where)}"
            vlabels.append(str(entry.vertex))
            slabels.append(str(entry.surface))
            pts.append((float(entry.at[0]) * units.mm, float(entry.at[1]) * units.mm))
        arr = np.array(pts)
        for i in range(len(arr)):
            if np.linalg.norm(arr[(i + 1) % len(arr)] - arr[i]) < 1e-9:
                raise doc.error(base + (i,), f"surface '{slabels[i]}' has zero length "
                                             f"(vertex repeated)")
        bad = geometry.self_intersection(arr)
        if bad is not None:
            i, j = bad
            raise doc.error(base, f"outline intersects itself: surface '{slabels[i]}' "
                                  f"meets surface '{slabels[j]}'")
        area = geometry.signed_area(arr)
        if area <= 0:
            raise doc.error(base, "outline is listed clockwise (negative signed area "
                                  f"{area / units.mm ** 2:.4g} {units.length}^2); list it "
                                  "counter-clockwise in x-y, i.e. with positive signed area "
                                  "(with y pointing down this looks clockwise on screen)")
        out.append(Polygon(tuple(map(tuple, arr.tolist())), tuple(vlabels), tuple(slabels)))
    return Body(name, tuple(out))


def parse_pair(label: str):
    """'b-5' -> ('b', '5', True); '1-e' -> ('1', 'e', False); None if malformed."""
    m = PAIR_LABEL.fullmatch(label)
    if not m:
        return None
    v, s = m.groups()
    if v.isalpha() and s.isdigit():
        return v, s, True
    if v.isdigit() and s.isalpha():
        return v, s, False
    return None


def canonical_pair(label: str, known) -> str:
    """Pairs are written vertex-surface ('b-5', '1-e'); Table 3 of the paper writes some
    surface-first ('e-2' for fixture vertex 2 on surface e). Accept both, return the former."""
    if label in known:
        return label
    v, _, s = label.partition("-")
    swapped = f"{s}-{v}"
    return swapped if swapped in known else label


def _check_against_geometry(task: Task, doc: Document) -> Task:
    from dataclasses import replace

    from compiler.model.contact import ContactModel  # the contact model needs the Task it validates

    model = ContactModel(task)
    known = set(model.labels)

    def canon(labels):
        return frozenset(canonical_pair(x, known) for x in labels)

    task = replace(
        task, goal_marking=canon(task.goal_marking),
        net_places=(tuple(canonical_pair(x, known) for x in task.net_places)
                    if task.net_places is not None else None),
        net_transitions=(tuple(replace(t, source=canon(t.source), target=canon(t.target))
                               for t in task.net_transitions)
                         if task.net_transitions is not None else None))

    def check_pairs(labels, path):
        for i, label in enumerate(labels):
            label = canonical_pair(label, known)
            if label in ("null",):
                raise doc.error(path + (i,), "write no contact as an empty list [], "
                                             "not 'null'")
            if parse_pair(label) is None:
                raise doc.error(path + (i,), f"'{label}' is not a contact pair: write "
                                             f"vertex-surface, e.g. b-5 or 1-e")
            if label not in known:
                raise doc.error(path + (i,), f"'{label}' is not a candidate contact pair of "
                                             f"this geometry ({_why_unknown(task, label)})")
        canonical = [canonical_pair(x, known) for x in labels]  # 'e-1' is '1-e'
        if len(set(canonical)) != len(canonical):
            raise doc.error(path, "a contact pair is listed twice")

    for i, t in enumerate(task.net_transitions or ()):
        if len(t.source ^ t.target) != 1:
            raise doc.error(("net", "transitions", i), f"transition {t.name} changes "
                            f"{len(t.source ^ t.target)} contact pairs; a transition gains "
                            f"or loses exactly one")

    raw = doc.data
    check_pairs(raw["goal"]["marking"], ("goal", "marking"))
    net = raw.get("net") or {}
    if net.get("places") is not None:
        check_pairs(net["places"], ("net", "places"))
    for i, t in enumerate(net.get("transitions") or ()):
        src = "from" if "from" in t else "source"  # the schema takes the field name too
        check_pairs(t[src], ("net", "transitions", i, src))
        check_pairs(t["to"], ("net", "transitions", i, "to"))

    sep = float(model.separation(np.array([task.initial_pose]))[0])
    if sep < -model.tol_overlap:
        raise doc.error(("initial", "pose"), f"the workpiece overlaps the fixture at the "
                        f"initial pose (by {-sep / task.units.mm:.4g} {task.units.length})")
    q = np.array([task.goal_pose])
    sep = float(model.separation(q)[0])
    at_goal = model.marking_at(task.goal_pose)
    if sep < -model.tol_overlap:
        raise doc.error(("goal", "pose"), f"the workpiece overlaps the fixture at the goal "
                        f"pose (by {-sep / task.units.mm:.4g} {task.units.length})")
    if at_goal != task.goal_marking:
        shown = "{" + ", ".join(sorted(at_goal)) + "}" if at_goal else "no contact"
        raise doc.error(("goal", "marking"), f"not realizable at goal.pose: the contacts "
                        f"there are {shown}")
    return task


def _why_unknown(task, label) -> str:
    parsed = parse_pair(label)
    v, s, wp_vertex = parsed
    vb, sb = (task.workpiece, task.fixture) if wp_vertex else (task.fixture, task.workpiece)
    vlabels = {lab for p in vb.polygons for lab in p.vertex_labels}
    slabels = {lab for p in sb.polygons for lab in p.surface_labels}
    if v not in vlabels:
        return f"no vertex '{v}' on the {vb.name}"
    if s not in slabels:
        return f"no surface '{s}' on the {sb.name}"
    return f"vertex '{v}' is a reflex (concave) corner and cannot touch a surface"
