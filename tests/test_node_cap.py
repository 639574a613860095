"""A table's approach-speed cap holds where the part is, not only on the table's manifold
(compiler/tables/grid.py compute_block, node_cap), and the regain starts once a lost pair
is 1 mm apart above 100 mm/s (runtime/executor.py REGAIN_GAP).

The single peg at 150 cm/s, seed 26: the monitor sees the corner-on-corner {2-f, 2-h,
c-7, c-8} for 2 ms, the executor acts as in {2-f, c-7} (a full-speed pivot about the
corner), contact is lost, and waiting the regain's 20 ms floor it followed that table 30 mm
off its manifold into the hole, where the peg wedged at 297 N."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compiler.model.analysis import analyse
from compiler.plan.planner import plan as make_plan
from compiler.synthesis.approach import STORED_CAP, speed_cap
from compiler.synthesis.controls import discrete_control, w_inverse
from compiler.tables.grid import compute_block, grid_for, manifold_of
from compiler.task.load import load_task
from runtime import executor
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pivot():
    """The single peg's {2-f, c-7} table on a 6^3 grid, with and without the node cap."""
    task = load_task(ROOT / "tasks" / "single_peg.yaml")
    an = analyse(task)
    plan = make_plan(an)
    m = frozenset({"2-f", "c-7"})
    control = discrete_control(an.net, m, an.net.by_name[plan.policy[m]])
    g = grid_for(plan.support[m], task.region, (6, 6, 6), task.initial_uncertainty)
    pairs = sorted(set().union(*an.space.markings))
    where = manifold_of(an.model, m, plan.support[m], task.lever)
    blocks = {nc: compute_block(an.model, control, g, task.lever, pairs=pairs,
                                manifold=where, node_cap=nc) for nc in (True, False)}
    return task, an, m, g, pairs, where, blocks


def test_the_node_cap_is_the_lower_of_the_caps_at_the_node_and_at_its_image(pivot):
    task, an, m, g, pairs, where, blocks = pivot
    nodes = g.nodes()
    u = blocks[True]["u"].reshape(-1, 3).astype(float)
    qdot = u * w_inverse(task.lever)
    at_node = speed_cap(an.model, m, nodes, qdot, task.touch_speed, task.brake_time, pairs)
    image = where.project(an.model, m, nodes)
    at_image = speed_cap(an.model, m, image, qdot, task.touch_speed, task.brake_time, pairs)
    expect = np.minimum(np.minimum(at_node, at_image), STORED_CAP).astype(np.float32)
    got = blocks[True]["vmax"].ravel()
    # u is stored in float32 and recomputed here from it: caps agree to 1e-4 relative
    assert np.allclose(got, expect, rtol=1e-4, atol=1e-3)
    before = blocks[False]["vmax"].ravel()
    assert np.all(got <= before * (1 + 1e-6))
    assert np.mean(got < 0.99 * before) > 0.05       # it binds off the manifold
    # the command itself is unchanged by where the cap is evaluated
    assert np.array_equal(blocks[True]["u"], blocks[False]["u"])


@pytest.fixture(scope="module")
def single_table(compiled_table):
    return TableSet.load(compiled_table("single_peg", 24))


def _run(tables, seed):
    cfg = RunConfig(speed=1500.0, seed=seed, record=False, latency=LatencyConfig(fixed=3e-6))
    return run_insertion(tables, cfg)


def test_a_corner_bounce_at_150_cm_s_is_regained_before_the_peg_wedges(single_table):
    r = _run(single_table, 26)
    assert r.success, (r.cause, r.detail)
    assert r.peak_force_n < single_table.task.damage_force


def test_waiting_the_20_ms_floor_alone_wedges_it(single_table, monkeypatch):
    monkeypatch.setattr(executor, "REGAIN_GAP", float("inf"))
    r = _run(single_table, 26)
    assert not r.success and r.cause == "damage"
    assert r.peak_force_n > 200.0
