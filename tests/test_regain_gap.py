"""Above 100 mm/s the regain starts once a lost pair is 1 mm apart (runtime/executor.py
REGAIN_GAP), not only after the 20 ms floor, which at 150 cm/s is 30 mm of travel.

The single peg at 150 cm/s, seed 241, its fixture 1 mm, 0.5 mm and 0.29 deg from where the
robot believes it (the task's calibration box, so the localiser runs): after a bounce at the
hole's corner the executor follows the last contact state's table off its manifold for the
whole floor and lands above the damage limit; with the gap rule it is brought back onto its
contacts and inserts. With the pose known, seed 241 showed it until the goal turn
(runtime/stopping.py: 148 N); since then none of seeds 0-114 and 230-399 fails with the
rule off. (Seed 71 showed it before the single peg's force bound.) All of it at a 40 ms
brake time, the default until the brake time followed the loop; at the new default (20 ms)
none of seeds 230-299 fails with the gap rule on or off, so the tables here keep 40 ms."""
from __future__ import annotations

import pytest

from runtime import executor
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

SEED = 241


@pytest.fixture(scope="module")
def single_table(compiled_with_brake_time):
    # at the 40 ms brake time this was measured at: at the default (20 ms, the brake time
    # following the loop) none of seeds 230-299 fails with the gap rule on or off
    return TableSet.load(compiled_with_brake_time("single_peg", 24, 0.04))


def _run(tables):
    cfg = RunConfig(speed=1500.0, seed=SEED, record=False, latency=LatencyConfig(fixed=3e-6),
                    calibration_error=(1.0, 0.5, 0.005))
    return run_insertion(tables, cfg)


def test_a_corner_bounce_at_150_cm_s_is_regained_before_the_peg_wedges(single_table):
    r = _run(single_table)
    assert r.success, (r.cause, r.detail)
    assert r.peak_force_n < single_table.task.damage_force


def test_waiting_the_20_ms_floor_alone_damages_it(single_table, monkeypatch):
    """Without the gap rule this seed is damaged: 59.7 N against the 50 N limit. Over seeds
    230-289 with this calibration error and the gap rule off, 2 of 60 are damaged (241 at
    59.7 N, 275 at 57.6 N); with it on, none fails."""
    monkeypatch.setattr(executor, "REGAIN_GAP", float("inf"))
    r = _run(single_table)
    assert r.cause == "damage", r.cause
    assert r.peak_force_n > single_table.task.damage_force
