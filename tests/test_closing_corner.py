"""The executor's choice in a cell of two regimes (runtime/executor.py _closing_corner).

The single peg resting on its bottom on the hole's right corner, {1-f}, plans to make b-6
(b onto the hole's right wall). Its table's nodes are solved where the state occurs
nearest to them: with b inside the hole the command moves right, with b a little past the
corner, over the top, it moves left. A query between the two takes the nearest feasible
corner, and in 1,697 of 2,782 such queries (24^3 table, b 0.05-2 mm past the corner, up to
0.05 mm above the top, tilt within 1 deg) its command does not bring b toward the wall:
with the wrench monitor at 10 cm/s the gallery's peg pushed b along the top and jammed (4
of 30). The rule applies only past a segment's end (here: past the wall's top end, corner
1); within a segment's span the nodes' commands are one regime's, and replacing them there
(the dual peg sliding toward 2-e) damaged 12 of 30 dual-peg insertions. Checked against the
geometry computed apart, by ContactModel.evaluate and segment_gradients.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from compiler.model import geometry
from runtime.records import Observation
from runtime.run import RunConfig, build_controller, setup_of
from runtime.tableset import TableSet

STATE = frozenset({"1-f"})


@pytest.fixture(scope="module")
def peg(compiled_table):
    tables = TableSet.load(compiled_table("single_peg", 24))
    setup = setup_of(tables)
    ctl = build_controller("table", setup, RunConfig(speed=100.0), 0.0)
    field = ctl._field_of(STATE, tables.policy[STATE])
    return tables, ctl, field


def _past_the_corner(rng):
    """q with corner b 0.05-2 mm right of the hole's corner 1 (x = 20 mm), 0-0.05 mm above
    the top (y = 51.2807 mm, y down), tilted within 1 deg."""
    off, lift = rng.uniform(0.05, 2.0), rng.uniform(0.0, 0.05)
    alpha = math.radians(rng.uniform(-1.0, 1.0))
    b = np.array([20.0 + off, 51.2807144 - lift])
    p = b - geometry.rotation(np.array([alpha]))[0] @ np.array([10.0, 30.0])
    return float(p[0]), float(p[1]), alpha


def test_a_command_that_does_not_bring_b_to_the_wall_is_replaced(peg):
    """Where the nearest corner's command opens b's distance to the wall's segment and a
    feasible corner's closes it, the decision closes it (rate < 0, mm/s); where the nearest
    closes it, the decision is the nearest's direction (to 1e-12)."""
    tables, ctl, field = peg
    model = ctl._model
    pair = model.index["b-6"]
    rng = np.random.default_rng(0)
    replaced = kept = 0
    for _ in range(600):
        q = _past_the_corner(rng)
        cmd = field.command_at(*q)
        if cmd is None or cmd[4] != "nearest":
            continue
        d, g = model.segment_gradients(q, which=[pair])
        g = g[0, 0] * np.sign(d[0, 0])                 # the unsigned distance's gradient
        lever = tables.lever

        def rate(u):
            return g[0] * u[0] + g[1] * u[1] + g[2] * u[2] / lever

        closable = [c for c in field.corners_at(*q) if rate(c) < -1e-9]
        ctl.reset()
        qdot = ctl.decide(Observation(STATE, q, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))).qdot
        u = (qdot[0], qdot[1], qdot[2] * lever)
        if rate(cmd[:3]) < -1e-9:
            n = math.sqrt(sum(v * v for v in u))
            assert np.allclose(np.array(u) / n, cmd[:3], atol=1e-12)
            kept += 1
        elif closable:
            assert rate(u) < 0.0, q
            replaced += 1
    assert replaced > 20 and kept > 20, (replaced, kept)


def test_within_the_segment_s_span_the_nearest_command_stands(peg):
    """b inside the hole, 0.05-1 mm left of the wall and 0.1-3 mm below its top (b-6's
    projection within the wall's span): the decision is the nearest corner's, to 1e-12."""
    tables, ctl, field = peg
    model = ctl._model
    pair = model.index["b-6"]
    rng = np.random.default_rng(1)
    seen = 0
    for _ in range(300):
        alpha = math.radians(rng.uniform(0.0, 8.0))
        b = np.array([20.0 - rng.uniform(0.05, 1.0), 51.2807144 + rng.uniform(0.1, 3.0)])
        p = b - geometry.rotation(np.array([alpha]))[0] @ np.array([10.0, 30.0])
        q = (float(p[0]), float(p[1]), alpha)
        cmd = field.command_at(*q)
        if cmd is None or cmd[4] != "nearest":
            continue
        assert 0.0 <= model.evaluate((q,), (pair,)).t[0, 0] <= 1.0
        ctl.reset()
        qdot = ctl.decide(Observation(STATE, q, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))).qdot
        u = np.array((qdot[0], qdot[1], qdot[2] * tables.lever))
        assert np.allclose(u / np.linalg.norm(u), cmd[:3], atol=1e-12)
        seen += 1
    assert seen > 20, seen
