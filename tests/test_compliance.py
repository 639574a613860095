"""The compliance peer: an accommodation law on the wrist wrench behind guarded moves."""
from __future__ import annotations

import numpy as np
import pytest

from runtime.compliance import ACCOMMODATION_SHARE, STABILITY, accommodation_gain
from runtime.robot import RobotConfig
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet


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
