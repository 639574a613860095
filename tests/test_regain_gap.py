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


def test_waiting_the_20_ms_floor_alone_damages_it(single_table, monkeypatch):
    """Without the gap rule this seed is damaged: 148 N against the 50 N limit, at the hole's
    corner after the bounce (since the approach cap's behind and beside-the-end rules,
    b844120 and 7e5f8eb; before them the preload rule alone kept it from wedging and it left
    the region at 39 N). Over seeds 230-289 with the gap rule off 3 of 60 are damaged (241
    at 148 N, 245 at 53 N, 276 at 54 N); with it on, none fails."""
    monkeypatch.setattr(executor, "REGAIN_GAP", float("inf"))
    r = _run(single_table)
    assert r.cause == "damage", r.cause
    assert r.peak_force_n > single_table.task.damage_force
    # With the preload rule off too it wedged at 180 N before the guarded seat (issue 23,
    # runtime/seat.py); since then this seed inserts with both off (28.8 N then, 29.8 N at
    # 7e5f8eb): the two rules are not independent here, and the gap rule is the one kept on.
