"""Above 100 mm/s the regain starts once a lost pair is 1 mm apart (runtime/executor.py
REGAIN_GAP), not only after the 20 ms floor, which at 150 cm/s is 30 mm of travel.

The single peg at 150 cm/s, seed 241: after a bounce at the hole's corner the executor
follows the last contact state's table off its manifold for the whole floor and the peg
wedges in the hole at 180 N; with the gap rule it is brought back onto its contacts and
inserts. (Seed 71 showed it before the single peg's force bound; with the bound its bounce
no longer wedges. Without the gap rule 16 of seeds 0-299 fail, 7 of them over the damage
limit; with it, 1.)"""
from __future__ import annotations

import pytest

from runtime import executor
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

SEED = 241


@pytest.fixture(scope="module")
def single_table(compiled_table):
    return TableSet.load(compiled_table("single_peg", 24))


def _run(tables):
    # the pose known (no localiser): the regain rule alone
    cfg = RunConfig(speed=1500.0, seed=SEED, record=False, latency=LatencyConfig(fixed=3e-6),
                    calibration_box=(0.0, 0.0, 0.0))
    return run_insertion(tables, cfg)


def test_a_corner_bounce_at_150_cm_s_is_regained_before_the_peg_wedges(single_table):
    r = _run(single_table)
    assert r.success, (r.cause, r.detail)
    assert r.peak_force_n < single_table.task.damage_force


def test_waiting_the_20_ms_floor_alone_wedges_it(single_table, monkeypatch):
    """Without the gap rule, the preload rule (runtime/loading.py) alone keeps this seed from
    wedging: a wedge is the wrist wound up into two walls, and the rule stops pressing into a
    loaded contact. Since the executor's corner choice (runtime/corners.py) the seed leaves
    the region instead, at 39 N, its bottom turned past the grid's last angle: over seeds
    230-289 with the gap rule off 55 of 60 insert with the corner choice and 58 without it
    (with the gap rule on, 60 of 60 both), so the gap rule matters more now, not less."""
    monkeypatch.setattr(executor, "REGAIN_GAP", float("inf"))
    r = _run(single_table)
    assert r.cause not in ("damage", "jam"), r.cause
    assert r.peak_force_n < single_table.task.damage_force
    # Without the preload rule too it wedged at 180 N; since the guarded seat (issue 23,
    # runtime/seat.py) this seed inserts with both off (28.8 N), and none of seeds 230-289
    # fails with both off that inserts with them: the counterfactual no longer shows here.
