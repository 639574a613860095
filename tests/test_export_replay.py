"""The exported C rule (export/, `deca export`) against the Python executor it is exported
from: recorded insertions of every task in tasks/ replayed through both, decision for
decision.

  float64, float32  identical bit patterns of every command, the same transition, mode
                    and event counts (float64 on every task; float32 -- the compiler
                    stores its tables as float32, so it holds them exactly -- on three);
                    sparse storage the same on its band;
  int16             within the bound derived in export/storage.py: per component
                    |du| <= 0.5 / 32767, so an interpolated unit command moves by at most
                    2 sqrt(3) 0.5/32767 / |s| (s the weighted sum before normalising, |s|
                    >= 0.9 in a smooth cell) < 1.2e-4 in u-space, and a cap lies within
                    0.1 mm/s below its value: |qdot_c - qdot_py| (u-space, mm/s) <=
                    speed * 1.2e-4 + 0.1 -- checked with the loop's lead off, so that a
                    decision depends on the observations alone, not on the last command.

The recorded insertions: each task compiled at a coarse grid (its tables' values do not
matter to the comparison, only that every rule of the executor is met), run by the Python
table controller with the contact monitor at 150 cm/s under a calibration error, with the
wrench monitor (0.5 N noise) at 37 cm/s, and with the pose known at 37 cm/s.
"""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from export.ffi import CController, compiler, load_rule
from export.write import build_export
from runtime.executor import Plan
from runtime.run import (LatencyConfig, MonitorConfig, RunConfig, build_controller,
                         localiser_box, run_insertion, setup_of)
from runtime.tableset import TableSet

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")

ROOT = Path(__file__).resolve().parents[1]
# the six tasks of the first gallery (the later ones, bench_gallery's, share their code
# paths; the counterbore alone compiles for 90 s): CI time
TASKS = ("chamfered_peg", "corner_block", "dual_peg", "l_bracket", "single_peg", "tight_peg")
GRID = 8
LEAD = 0.0035                  # s: the default loop's lead (2 ms interface + 1 ms servo / 2 + ...)
CASES = (                      # (monitor, noise N, speed mm/s, calibration error as x the box)
    ("contact", 0.0, 1500.0, 0.8),
    ("wrench", 0.5, 370.0, 0.8),
    ("contact", 0.0, 370.0, None),
)


def _bits(qdot) -> bytes:
    return struct.pack("<3d", *qdot)


@pytest.fixture(scope="module")
def recorded(compiled_table):
    """{task: (tables, setup, [(cfg, observations)])}, recorded once."""
    out = {}
    for name in TASKS:
        tables = TableSet.load(compiled_table(name, GRID))
        setup = setup_of(tables)
        box = np.asarray(setup.task.calibration, float)
        runs = []
        for seed, (monitor, noise, speed, share) in enumerate(CASES):
            err = None if share is None else tuple(box * share * np.array([1.0, -0.6, 0.5]))
            cfg = RunConfig(speed=speed, seed=seed, calibration_error=err,
                            calibration_box=None if share is not None else (0.0, 0.0, 0.0),
                            start_lift=0.0 if share is None else 3.0,
                            monitor=MonitorConfig(kind=monitor, noise=noise),
                            latency=LatencyConfig(fixed=3e-6))
            runs.append((cfg, run_insertion(tables, cfg).observations))
        out[name] = (tables, setup, runs)
    return out


def _pair(tables, setup, cfg, rule, lead):
    py = build_controller("table", setup, cfg, lead)
    c = CController(rule, Plan.of(tables), cfg.speed, lead=lead, box=localiser_box(setup, cfg))
    py.reset()
    c.reset()
    return py, c


def _events(py) -> dict:
    loc = py.localiser.events if py.localiser is not None else {}
    return {k: v for k, v in {**py.events, **loc}.items() if v}


SOME = ("dual_peg", "single_peg", "tight_peg")   # the paper's two tasks and the tightest fit


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_every_task_replays_bit_for_bit(recorded, precision):
    # float64 on every task; float32 holds the same values (the compiler's own precision),
    # so three tasks show it
    modes, closing, turned, ahead = set(), 0, 0, 0
    for name, (tables, setup, runs) in recorded.items():
        if precision == "float32" and name not in SOME:
            continue
        export = build_export(tables, setup, precision, "dense")
        rule = load_rule(export.files)
        for cfg, stream in runs:
            py, c = _pair(tables, setup, cfg, rule, LEAD)
            expect = [py.decide(o) for o in stream]
            got, status = c.replay(stream)
            for k, (a, b) in enumerate(zip(expect, got)):
                assert (_bits(a.qdot), a.transition, a.mode) == (_bits(b.qdot), b.transition,
                                                                 b.mode), \
                    f"{name} {cfg.monitor.kind} {cfg.speed} mm/s: decision {k} of {len(stream)}"
            assert c.all_events() == _events(py), name
            assert set(status) <= {0, 1, 2}
            if py.localiser is not None:
                assert c.localiser.estimate == py.localiser.estimate
            modes |= {d.mode for d in expect}
            closing += py.events.get("closing_corner", 0)
            turned += py.events.get("goal_turn", 0)
            ahead += py.events.get("loss_ahead", 0)
    # the replays meet the executor's rules, not only the table lookup: a nearest corner
    # replaced by one whose command closes the planned pair among them (all six tasks in
    # float64). Since the regain brake no replay reaches a `goal` decision before the
    # Judge ends it (float32's three had not since the cap's behind and beside-the-end
    # rules): tests/test_seat_c.py holds the goal decision to the bit
    rules = {"interp", "nearest", "seat", "regain", "regain_move"}
    assert rules <= modes, modes
    assert closing > 0
    assert turned > 0, "no command bound for the goal was slowed by its turn per delay"
    assert ahead > 0, "no planned loss was made by its target's command"


def test_a_sparse_export_is_the_dense_one_on_its_band(recorded):
    # float32 sparse at the default band, the loop's lead off (a decision then depends on
    # the observations, and on the last command only where it reverses or keeps it): every
    # decision whose query the C did not move onto the band is the Python executor's, to
    # the bit
    moved = total = 0
    for name, (tables, setup, runs) in recorded.items():
        if name not in SOME:
            continue
        rule = load_rule(build_export(tables, setup, "float32", "sparse").files)
        for cfg, stream in runs:
            py, c = _pair(tables, setup, cfg, rule, 0.0)
            before = 0
            for o in stream:
                a, b = py.decide(o), c.decide(o)
                events = c.all_events()
                now = events.get("outside_band", 0) + events.get("not_stored", 0)
                if now == before and a.mode not in ("backoff", "hold", "regain"):
                    assert (_bits(a.qdot), a.mode) == (_bits(b.qdot), b.mode), name
                moved += now > before
                before = now
                total += 1
    # and the band holds most of them (4.9 % moved over all six tasks, measured: on these
    # 8^3 test grids a cell is ~6 mm across, three times the band; the 32^3 dual peg moved
    # 6 lookups of 11,445 decisions, benchmarks/bench_export.py)
    assert moved < 0.1 * total, (moved, total)


def test_int16_stays_within_its_derived_bound(recorded):
    worst, compared = 0.0, 0
    for name, (tables, setup, runs) in recorded.items():
        if name not in SOME:
            continue
        rule = load_rule(build_export(tables, setup, "int16", "dense").files)
        lever = float(tables.lever)
        for cfg, stream in runs:
            py, c = _pair(tables, setup, cfg, rule, 0.0)
            expect = [py.decide(o) for o in stream]
            got, _ = c.replay(stream)
            bound = cfg.speed * 1.2e-4 + 0.1
            for a, b in zip(expect, got):
                if a.mode != b.mode:        # a threshold met on the other side: counted
                    continue
                d = np.subtract(a.qdot, b.qdot) * (1.0, 1.0, lever)
                err = float(np.sqrt(d @ d))
                # the regain brake (regain.py) sets the speed to 2 cap - the part's speed
                # along the move: twice the cap's rounding on a guarded move back
                allowed = bound * (2.0 if a.mode in ("regain_move", "seat") else 1.0)
                worst = max(worst, err / allowed)
                compared += 1
                assert err <= allowed, (name, a, b)
            same = sum(a.mode == b.mode for a, b in zip(expect, got))
            assert same >= 0.98 * len(stream), name
    assert compared > 1000 and worst > 0.0     # the int16 rounding is really there
