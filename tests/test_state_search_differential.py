"""Differential test of the state search (issue 13): an independent dense sampler against
compiler/model/states.py on random planar tasks.

The tasks are peg-in-hole-like layouts drawn by hypothesis: a peg (convex, with random
chamfers, or concave with a wider head, sometimes with a second, separate polygon) and a
fixture (a plate, or a block with a hole: random clearance per side down to 0.02 mm, a
counterbore step, mouth chamfers, sometimes a separate floating obstacle), written as task
YAML and read by the loader.

The sampler shares nothing with states.py, and not even the contact model's arithmetic: it
derives the candidate pairs from the polygons, evaluates h (the vertex's signed distance to
the surface's line), the contact point's fraction t along the segment and the cone margin
itself, and measures overlap itself (the deepest vertex of one body inside the other, and
edges crossing away from their ends). For every candidate set of up to three pairs that
distance bounds do not rule out, it solves h_k(q) = 0 by Gauss-Newton (minimum-norm steps in
x, y, l alpha) from random starts in the compile region; one-pair formations are sampled
directly (a vertex at a random point of a surface, at a random angle). Angles are drawn
uniformly and, as often, a log-uniform hair (1e-7 .. 0.1 rad) from an angle where an edge
of one body is parallel to an edge of the other (tight fits live there). Every solution in
the region, free of overlap, whose classification is unambiguous (no pair within a factor
100 of a tolerance) gives a formation: the set of ALL its active pairs. Each must be one of
deca's markings; a miss is reported with the configuration as the counterexample.

The random tasks are in tests/_state_search_cases.py, the independent model in
tests/_state_search_geometry.py and the sampler in tests/_state_search_sampler.py.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings

from compiler.model.analysis import analyse
from compiler.task.load import load_task

from _state_search_cases import load_case, tasks
from _state_search_geometry import Geometry
from _state_search_sampler import sample_formations


def _check(task, seed, text=""):
    an = analyse(task)
    geo = Geometry.from_task(task)
    assert set(geo.labels) == set(an.model.labels)
    markings = set(an.space.markings)
    # the initial and goal markings, at their poses
    for name, pose in (("initial", task.initial_pose), ("goal", task.goal_pose)):
        act, amb = geo.classify(np.array([pose]))
        m = frozenset(geo.labels[i] for i in np.flatnonzero(act[0]))
        assert amb[0] or m in markings, f"{name} marking {sorted(m)} at {pose} not found"
    assert an.initial in markings and task.goal_marking in markings
    found, stats = sample_formations(geo, np.random.default_rng(seed))
    missed = {m: q for m, q in found.items() if m not in markings}
    if missed:
        import os
        if os.environ.get("DECA_DIFF_DUMP"):
            with open(os.environ["DECA_DIFF_DUMP"], "w") as fh:
                fh.write(text)
        lines = [f"{sorted(m)} at q = ({q[0]!r}, {q[1]!r}, {q[2]!r}) "
                 f"[{math.degrees(q[2]):.6f} deg]" for m, q in sorted(
                     missed.items(), key=lambda mq: (len(mq[0]), sorted(mq[0])))]
        raise AssertionError(f"{len(missed)} formations the state search missed "
                             f"({len(found)} sampled, {len(markings)} found; {stats}):\n  "
                             + "\n  ".join(lines) + f"\ntask:\n{text}")
    return found, markings, stats


@settings(max_examples=10, deadline=None, derandomize=True, database=None,
          phases=[Phase.explicit, Phase.generate],   # no shrinking: the message has the task
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(tasks())
def test_every_sampled_formation_is_a_marking(example):
    from hypothesis import assume
    doc, seed = example
    task, text = load_case(doc)
    assume(task is not None)
    _check(task, seed, text)


@pytest.mark.parametrize("name", ["tight_peg", "single_peg"])
def test_bundled_tasks(name):
    from pathlib import Path
    task = load_task(Path(__file__).resolve().parents[1] / "tasks" / f"{name}.yaml")
    _check(task, 1)
