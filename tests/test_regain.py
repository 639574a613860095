"""The geometric regain: after an unplanned loss of contact the executor moves back onto the
last contact state's pairs (event regain_move) instead of following that state's table
off its manifold. The single peg at 10 cm/s with the wrench monitor bounces off the hole's
corner: without the regain the tangent command of {1-e} carries it out of the region."""
from __future__ import annotations

import pytest

from runtime.run import (LatencyConfig, MonitorConfig, RunConfig, build_controller,
                         run_insertion, setup_of)
from runtime.tableset import TableSet


@pytest.fixture(scope="module")
def single(compiled_table):
    ts = TableSet.load(compiled_table("single_peg", 24))
    return ts, setup_of(ts)


def _run(single, seed, regain=True):
    ts, setup = single
    # a fixed decision time: the measured one (the default) follows the machine's load, and
    # on a loaded machine seed 1 took another path, with no regain
    # and the pose known (no localiser): the regain rule alone (with the task's calibration
    # box, seed 0 presses to 50.4 N at the hole's mouth: docs/uncertainty.md)
    cfg = RunConfig(speed=100.0, seed=seed, monitor=MonitorConfig(kind="wrench"), record=False,
                    latency=LatencyConfig(fixed=3e-6), calibration_box=(0.0, 0.0, 0.0))
    ctl = build_controller("table", setup, cfg, 0.0025)
    if not regain:
        ctl._model = None                      # the rule without the contact model (and
        ctl._region = None                     # so without its region: runtime/executor.py)
    return run_insertion(ts, cfg, controller=ctl), ctl


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_the_regain_brings_the_peg_back_onto_its_contacts(single, seed):
    r, ctl = _run(single, seed)
    assert r.success, (r.cause, r.detail)
    assert r.peak_force_n < single[0].task.damage_force
    if seed == 1:
        assert ctl.events.get("regain_move", 0) > 0


def test_without_it_the_peg_leaves_the_region(single):
    # seed 2 (0 until the default brake time followed the loop, 1 until the goal turn: each
    # changed its path): over seeds 0-39 all 40 insert with the regain and 21 leave the
    # region without it (2, 3, 8, 9, 10, 11, 13, 14, ...)
    r, ctl = _run(single, 2, regain=False)
    assert not r.success and r.cause == "left_workspace"
    assert "regain_move" not in ctl.events


def test_the_regain_move_slows_for_the_estimates_spread(single):
    """With a localiser, the regain move's approach-speed cap is looked up its spread
    further along the move (Localiser.margin), as the planned commands' cap is: a wide
    calibration box never regains faster than a narrow one, and 3 mm above the surface it
    regains slower."""
    from math import radians
    ts, setup = single
    q = (20.0, 17.0, radians(10.0))                 # the start, lifted 3 mm off b-5
    speeds = {}
    for box in ((0.1, 0.1, radians(0.01)), (5.0, 5.0, radians(1.0))):
        cfg = RunConfig(speed=1500.0, record=False, latency=LatencyConfig(fixed=3e-6),
                        calibration_box=box)
        ctl = build_controller("table", setup, cfg, 0.0035)
        assert ctl.localiser is not None
        ctl._last = (0.0, 300.0, 0.0)              # moving down toward the surface
        d = ctl._regain_toward(frozenset({"b-5"}), q)
        speeds[box[0]] = (d.qdot[0] ** 2 + d.qdot[1] ** 2
                          + (d.qdot[2] * ctl.lever) ** 2) ** 0.5
    assert speeds[5.0] < speeds[0.1] - 1.0, speeds
