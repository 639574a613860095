"""The compliance peer: an accommodation law on the wrist wrench behind guarded moves."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from runtime.compliance import ACCOMMODATION_SHARE, STABILITY, accommodation_gain
from runtime.robot import RobotConfig
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def test_gain_rule():
    """a = min(V / (share * F_damage), stability / (k T)): at 37 cm/s, 100 N, 5 N/mm and a
    3 ms loop the force budget rules (7.4 mm/s per N); at 10 m/s the loop's stability."""
    a = accommodation_gain(370.0, 100.0, 5.0, 0.003)
    assert a == pytest.approx(370.0 / (ACCOMMODATION_SHARE * 100.0), rel=1e-12)
    b = accommodation_gain(10000.0, 100.0, 5.0, 0.003)
    assert b == pytest.approx(STABILITY / (5.0 * 0.003), rel=1e-12)


@pytest.fixture(scope="module")
def tables(dual_table_32):
    return TableSet.load(dual_table_32)


def _run(tables, speed, angle):
    return run_insertion(tables, RunConfig(controller="compliance", speed=speed,
                                           angle=np.radians(angle), seed=0, record=False,
                                           latency=LatencyConfig(fixed=1e-5),
                                           robot=RobotConfig(latency=0.002)))


@pytest.mark.parametrize("angle", [20.0, 45.0], ids=["20deg", "45deg"])
def test_compliance_inserts_the_dual_peg_at_37cm_s(tables, angle):
    r = _run(tables, 370.0, angle)
    assert r.success, (r.cause, r.detail)
    assert r.events.get("align", 0) > 0 and r.events.get("insert", 0) > 0


def test_compliance_hits_too_hard_at_150cm_s(tables):
    """No contact model, no approach-speed cap: at 150 cm/s the first impact on the way in
    exceeds the damage limit."""
    r = _run(tables, 1500.0, 30.0)
    assert not r.success and r.cause == "damage"


def test_the_entry_is_the_middle_of_the_hole():
    """The single peg's goal is flush on the hole's right wall (walls at x = -2 and 20 mm,
    the peg 20 mm wide centred at x = 10 mm): the entry aims 1 mm left, at the hole's
    middle. The dual peg's goal is already centred (and its legs straddle a post): 0."""
    from compiler.task.load import load_task
    from runtime.compliance import entry_opening
    single = load_task(TASKS / "single_peg.yaml")
    shift, _ = entry_opening(single, 1, single.initial_pose[1])
    assert shift == pytest.approx(-1.0, abs=1e-9)
    dual = load_task(TASKS / "dual_peg.yaml")
    assert entry_opening(dual, 1, dual.initial_pose[1]) is None


@pytest.mark.parametrize("speed", [370.0, 1500.0], ids=["37cm_s", "150cm_s"])
def test_compliance_inserts_the_single_peg_from_its_contact_start(compiled_table, speed):
    """The single peg starts on corner b on the top surface ({b-5}). Aligning from there
    dragged it across the top until corner 1 caught on side f (a jam, 0 of 100); the peer
    now retreats first and aims at the hole's middle."""
    single = TableSet.load(compiled_table("single_peg", 24))
    r = run_insertion(single, RunConfig(controller="compliance", speed=speed, seed=0,
                                        record=False, latency=LatencyConfig(fixed=1e-5)))
    assert r.success, (r.cause, r.detail)
    assert r.events.get("retreat", 0) > 0 and r.events.get("insert", 0) > 0
    assert r.peak_force_n < single.task.damage_force


def test_a_tight_fit_is_aligned_within_half_its_clearance(compiled_table):
    """The tight peg (0.02 mm per side): the opening's clearance sets the align tolerance
    (0.01 mm, not 0.5 mm), and the peer inserts at 37 cm/s without touching -- it sees the
    true pose (the table controller, through its contact states, wedges there)."""
    from compiler.task.load import load_task
    from runtime.compliance import entry_opening
    tight = load_task(TASKS / "tight_peg.yaml")
    shift, clearance = entry_opening(tight, 1, tight.initial_pose[1])
    assert shift == pytest.approx(0.0, abs=1e-9)
    assert clearance == pytest.approx(0.02, abs=1e-9)
    tables = TableSet.load(compiled_table("tight_peg", 8))
    r = run_insertion(tables, RunConfig(controller="compliance", speed=370.0, seed=0,
                                        record=False, latency=LatencyConfig(fixed=1e-5)))
    assert r.success, (r.cause, r.detail)
    assert r.peak_force_n < tables.task.damage_force
