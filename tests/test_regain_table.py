"""The regain move's cap, tabulated at compile time (compiler/tables/regain.py), against the
executor's scalar computation of the same cap (compiler/synthesis/scalar.py cap_one along
the executor's own regain direction): at every grid node the two agree to float32
rounding, and a regain decision looked up off the nodes is within the cell's spread of
the computed one. Also: replaying observations resets the controller between passes, so
the decision-time profile holds no regain moves the insertion did not make."""
from __future__ import annotations

import numpy as np
import pytest

from compiler.synthesis.scalar import cap_one, geometry
from compiler.tables.regain import regain_direction_one
from runtime.latency import time_decisions
from runtime.run import RunConfig, build_controller, reference_observations, setup_of
from runtime.tableset import TableSet

NOTHING = frozenset()


@pytest.fixture(scope="module")
def single(compiled_table):
    ts = TableSet.load(compiled_table("single_peg", 24))
    setup = setup_of(ts)
    ctl = build_controller("table", setup, RunConfig(speed=1500.0), 0.002)
    return ts, ctl


def _scalar_regain(ctl, marking, q):
    """The executor's scalar regain direction (unit, u-space) and its cap at q, computed
    by cap_one (scalar.py) -- independently of the table's vectorised speed_cap."""
    geom, lever = geometry(ctl._model), ctl.lever
    u = np.array(regain_direction_one(geom, marking, *q, lever))
    task = ctl._model.task
    cap = cap_one(geom, NOTHING, tuple(q), (u[0], u[1], u[2] / lever), task.touch_speed,
                  task.brake_time, ctl._cap_pairs)
    return u, cap


def _nodes(table, k, rng):
    axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(table.lo, table.hi, table.shape)]
    idx = rng.integers(0, table.shape, size=(k, 3))
    q = np.stack([axes[d][idx[:, d]] for d in range(3)], 1)
    flat = (idx[:, 0] * table.shape[1] + idx[:, 1]) * table.shape[2] + idx[:, 2]
    return q, flat


def test_the_tabulated_cap_equals_the_scalar_one_at_every_sampled_node(single):
    ts, ctl = single
    rng = np.random.default_rng(0)
    checked = 0
    for marking, entry in ts.entries.items():
        if not marking:
            continue
        tab = entry.regain
        q, flat = _nodes(tab, 60, rng)
        for qi, n in zip(q, flat):
            if not tab.feasible[n]:
                continue
            _, cap = _scalar_regain(ctl, marking, tuple(map(float, qi)))
            stored = float(tab.vmax[n])
            expect = min(cap, 1.0e5)                       # approach.STORED_CAP
            assert stored == pytest.approx(expect, rel=1e-6, abs=1e-3), (sorted(marking), qi)
            checked += 1
    assert checked > 500


def test_a_regain_decision_looks_up_what_it_would_compute(single):
    """Off the nodes the lookup is the smallest cap of the cell's corners: never more than
    the computed cap by more than the cell's own spread, and the direction is the same."""
    ts, ctl = single
    ctl._region = None          # the regain's own command (the region rule acts after it)
    rng = np.random.default_rng(1)
    ratios = []
    for marking, entry in sorted(ts.entries.items(), key=lambda kv: sorted(kv[0])):
        if not marking:
            continue
        tab = entry.regain
        q = rng.uniform(tab.lo, tab.hi, size=(40, 3))
        for qi in q:
            qi = tuple(map(float, qi))
            ctl.reset()
            d = ctl._regain_toward(marking, qi)
            u, cap = _scalar_regain(ctl, marking, qi)
            v = np.array(d.qdot) * [1.0, 1.0, ctl.lever]
            speed = float(np.linalg.norm(v))
            assert np.allclose(v / speed, u, atol=1e-9)
            ratios.append(speed / min(ctl.speed, cap))
    ratios = np.array(ratios)
    # the cell minimum is conservative almost everywhere; where a corner's cap is higher
    # than at q (a pair closing faster between nodes), by a few per cent at most. The
    # largest: a pair that crosses its surface's line inside the cell (approach.py's
    # behind rule), measured 1.69 once in these 1,920 ({a-7, c-7}, alpha -0.05 deg: a hole
    # corner on the line of the peg's flush bottom face; 1.34 at a 40 ms brake time, where
    # the distance term d / brake_time that the corner's cap adds was half); 1.22 the next
    assert np.median(ratios) <= 1.0 + 1e-9
    assert np.percentile(ratios, 99) <= 1.05
    assert ratios.max() <= 1.8


def test_replayed_passes_start_from_a_reset_controller(dual_table_8):
    ts = TableSet.load(dual_table_8)
    cfg = RunConfig(speed=640.0, angle=float(np.radians(30.0)), seed=0)
    obs = reference_observations(ts, cfg)
    ctl = build_controller("table", setup_of(ts), cfg, cfg.robot.latency)
    for o in obs:                      # what one insertion's decisions do
        ctl.decide(o)
    once = dict(ctl.events)
    ctl.events.clear()
    time_decisions(ctl, obs, repeats=2)           # three passes
    for key in ("regain_move", "lost_contact"):
        assert ctl.events.get(key, 0) == 3 * once.get(key, 0), key
