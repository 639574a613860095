"""The exported C's seat against the Python's (runtime/seat.py, export/csrc/deca_seat.c):
the pose rule's close in the box, off the normals of the goal pairs still made."""
from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest

from export.ffi import CController, compiler, load_rule
from export.write import build_export
from runtime.executor import Observation, Plan
from runtime.run import LatencyConfig, RunConfig, build_controller, localiser_box, setup_of
from runtime.seat import CLOSE_ANGLE
from runtime.tableset import TableSet

ROOT = Path(__file__).resolve().parents[1]
LEAD = 0.0035


def _bits(qdot) -> bytes:
    return struct.pack("<3d", *qdot)


def test_the_c_close_angle_is_the_python_one(compiled_table):
    tables = TableSet.load(compiled_table("single_peg", 8))
    text = build_export(tables, setup_of(tables), "float64", "dense").files["deca_tables.c"]
    (value,) = re.findall(r"#define DECA_CLOSE_ANGLE (\S+)", text)
    assert float(value) == CLOSE_ANGLE


def _single_peg_pair(compiled_table):
    """(setup, the Python executor, the exported C) on the single peg's 8^3 tables, reset."""
    tables = TableSet.load(compiled_table("single_peg", 8))
    setup = setup_of(tables)
    cfg = RunConfig(speed=1500.0, latency=LatencyConfig(fixed=3e-6))
    rule = load_rule(build_export(tables, setup, "float64", "dense").files)
    py = build_controller("table", setup, cfg, LEAD)
    c = CController(rule, Plan.of(tables), cfg.speed, lead=LEAD, box=localiser_box(setup, cfg))
    py.reset()
    c.reset()
    return setup, py, c


@pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
def test_the_close_in_the_box_keeps_off_the_made_pair_in_c_too(compiled_table):
    # the single peg's pose-rule close with 1-e made and b-6 open (tests/test_seat.py), then
    # tilting on toward the wall: the C turns about the corner with the Python, to the bit
    setup, py, c = _single_peg_pair(compiled_table)
    stream = [Observation(py.goal, (10.671, 24.016, 0.0062), 0.0)]
    stream += [Observation(frozenset({"1-e"}), (10.171 - 0.01 * k, 24.016, 0.0062 - 4e-4 * k),
                           0.001 * (k + 1)) for k in range(8)]
    expect = [py.decide(o) for o in stream]
    got, _ = c.replay(stream)
    assert [d.mode for d in expect] == ["seat"] * len(stream)
    for a, b in zip(expect, got):
        assert (_bits(a.qdot), a.mode) == (_bits(b.qdot), b.mode)
    loc = py.localiser.events if py.localiser is not None else {}
    assert c.all_events() == {k: v for k, v in {**py.events, **loc}.items() if v}


@pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
def test_the_goal_decision_in_c_too(compiled_table):
    # the goal's contacts made at the goal pose: both stop (mode goal), to the bit. The
    # replays of tests/test_export_replay.py end before a `goal` decision since the regain
    # brake (the Judge sees the seat first), so the goal path is held here
    setup, py, c = _single_peg_pair(compiled_table)
    goal = tuple(float(v) for v in setup.task.goal_pose)
    stream = [Observation(py.goal, goal, 0.001 * k) for k in range(3)]
    expect = [py.decide(o) for o in stream]
    got, _ = c.replay(stream)
    assert [d.mode for d in expect] == ["goal"] * len(stream)
    for a, b in zip(expect, got):
        assert (_bits(a.qdot), a.mode) == (_bits(b.qdot), b.mode)
