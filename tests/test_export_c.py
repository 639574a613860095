"""`deca export` as a user meets it, and the exported rule against hostile input.

- the export builds with `make` under -std=c99 -O2 -Wall -Wextra -Werror -ffp-contract=off,
  and its example loop, fed a recorded insertion as text, prints the Python executor's
  commands (to the last bit, through %.17g);
- a table file that does not verify is refused with one line, nothing written;
- random and hostile observations (NaN, infinities, absurd positions, unknown pair bits,
  a clock running back, any contact state) never give an unknown status, a non-finite
  command or one faster than the commanded speed, and a refused observation leaves the
  state as it was (hypothesis, through ctypes);
- the same streams under -fsanitize=address,undefined (a C driver, tests/c/hostile.c):
  no read outside an array, no undefined behaviour.
"""
from __future__ import annotations

import ctypes
import json
import math
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from deca.cli import main
from export.ffi import CController, compiler, load_rule
from export.write import build_export
from runtime.executor import Plan
from runtime.run import (LatencyConfig, MonitorConfig, RunConfig, build_controller,
                         run_insertion, setup_of)
from runtime.tableset import TableSet

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
HERE = Path(__file__).resolve().parent
BAD = 3


@pytest.fixture(scope="module")
def dual(dual_table_8):
    tables = TableSet.load(dual_table_8)
    setup = setup_of(tables)
    cfg = RunConfig(speed=1500.0, seed=2, calibration_error=(1.2, -0.8, 0.006), start_lift=3.0,
                    monitor=MonitorConfig(kind="wrench", noise=0.5),
                    latency=LatencyConfig(fixed=3e-6))
    stream = run_insertion(tables, cfg).observations
    export = build_export(tables, setup, "float32", "sparse")
    return dual_table_8, tables, setup, cfg, stream, export


def test_export_builds_with_make_and_its_example_decides_as_python(dual, tmp_path, capsys):
    path, tables, setup, cfg, stream, _ = dual
    out = tmp_path / "c"
    # the band reaches a whole 8^3 cell (4-5 mm): with the default 2 mm a cell the run
    # visits ({a-10} at 0.234 s, a closing-corner choice) had corners not stored, where the
    # sparse export answers otherwise, by design (docs/export.md)
    assert main(["export", path, "-o", str(out), "--precision", "float32", "--band", "5mm",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == ["Makefile", "deca_tables.c",
                                                     "deca_tables.h", "example.c"]
    head = (out / "deca_tables.h").read_text()
    assert report["table_sha256"] in head and report["task_sha256"] in head
    assert report["object_bytes"]["data"] == 0           # no global that changes
    assert set(report["table_bytes_by_precision"]) == {"float64", "float32", "int16"}
    if shutil.which("make") is None:
        pytest.skip("no make")
    built = subprocess.run(["make", "-C", str(out)], capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    assert "warning" not in built.stderr.lower()
    lines = []
    for o in stream:
        pairs = ",".join(sorted(o.marking)) or "-"
        lines.append(" ".join(repr(float(v)) for v in (o.t, *o.q, *o.wrench)) + " " + pairs)
    run = subprocess.run([str(out / "example"), repr(cfg.speed), "0.0035"],
                         input="\n".join(lines) + "\n", capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    py = build_controller("table", setup, cfg, 0.0035)
    got = run.stdout.splitlines()
    assert len(got) == len(stream)
    for o, line in zip(stream, got):
        d = py.decide(o)
        status, mode, transition, *qdot = line.split()
        assert mode == d.mode and transition == (d.transition or "-")
        assert tuple(float(v) for v in qdot) == d.qdot


def test_a_table_file_that_does_not_verify_is_refused_in_one_line(dual, tmp_path, capsys):
    path = dual[0]
    bad = tmp_path / "bad.h5"
    data = bytearray(Path(path).read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad.write_bytes(bytes(data))
    out = tmp_path / "c"
    assert main(["export", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.h5" in err and "Traceback" not in err
    assert not out.exists()


# --- hostile input ---------------------------------------------------------------------
FINITE = st.floats(-200.0, 200.0, allow_nan=False)
WILD = st.one_of(FINITE, st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 2e6]))


def _raw(rule, words_bits, q, t, wrench):
    o = rule.Observation()
    for k, b in enumerate(words_bits[:rule.words]):
        o.marking.bits[k] = b & 0xFFFFFFFF
    o.q[0], o.q[1], o.q[2] = q
    o.t = t
    o.wrench[0], o.wrench[1], o.wrench[2] = wrench
    return o


@pytest.fixture(scope="module")
def rule(dual):
    return load_rule(dual[5].files)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(steps=st.lists(st.tuples(
    st.lists(st.integers(0, 2 ** 32 - 1), min_size=5, max_size=5), st.integers(0, 99),
    st.tuples(WILD, WILD, st.one_of(st.floats(-4.0, 4.0), st.sampled_from([math.nan, 1e4]))),
    st.floats(-0.01, 0.05), st.tuples(WILD, WILD, WILD)), min_size=1, max_size=40),
    box=st.booleans())
def test_hostile_observations_give_a_status_never_undefined_behaviour(dual, rule, steps, box):
    _, tables, setup, cfg, _, _ = dual
    lever, speed = float(tables.lever), 1500.0
    states = [rule.marking(m) for m in tables.policy] + [rule.Marking()]
    calib = tuple(setup.task.calibration) if box else (0.0, 0.0, 0.0)
    ctl = CController(rule, Plan.of(tables), speed, lead=0.0035, box=calib)
    twin = CController(rule, Plan.of(tables), speed, lead=0.0035, box=calib)   # valid only
    cmd, again, t = rule.Command(), rule.Command(), 0.0
    for bits, pick, q, dt, wrench in steps:
        if pick < 70:              # mostly a contact state of the task, not random bits
            bits = list(states[pick % len(states)].bits)
        t += dt
        o = _raw(rule, bits, q, t, wrench)
        status = rule.lib.deca_decide(ctl.state, ctypes.byref(o), ctypes.byref(cmd))
        assert status in (0, 1, 2, 3)
        v = (cmd.qdot[0], cmd.qdot[1], cmd.qdot[2])
        assert all(math.isfinite(x) for x in v)
        assert math.sqrt(v[0] ** 2 + v[1] ** 2 + (v[2] * lever) ** 2) <= speed * (1 + 1e-6)   # |u| 1 +- 6e-8
        if status == BAD:          # refused: a zero command, and nothing remembered
            assert v == (0.0, 0.0, 0.0)
            continue
        # the twin never saw the refused ones: the same answer means they left no trace
        assert rule.lib.deca_decide(twin.state, ctypes.byref(o), ctypes.byref(again)) == status
        assert (again.qdot[0], again.qdot[1], again.qdot[2]) == v
        assert (again.mode, again.transition) == (cmd.mode, cmd.transition)


def test_the_same_streams_under_address_and_undefined_behaviour_sanitizers(dual, tmp_path):
    _, tables, setup, cfg, stream, export = dual
    for name in ("deca_tables.h", "deca_tables.c"):
        (tmp_path / name).write_text(export.files[name])
    cc = compiler()
    exe = tmp_path / "hostile"
    build = subprocess.run([cc, "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror",
                            "-ffp-contract=off", "-fsanitize=address,undefined",
                            "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-I.",
                            "deca_tables.c", str(HERE / "c" / "hostile.c"), "-lm", "-o",
                            str(exe)], cwd=tmp_path, capture_output=True, text=True)
    if build.returncode != 0 and "sanitize" in build.stderr:
        pytest.skip(f"the compiler has no sanitizers: {build.stderr[-300:]}")
    assert build.returncode == 0, build.stderr
    rule = load_rule(export.files)
    rng = np.random.default_rng(5)
    records = list(rule.observations(stream))
    hostile = [math.nan, math.inf, -math.inf, 1e300, -1e7, 5e5]
    t = stream[-1].t
    for k in range(3000):
        q = [float(rng.uniform(-120, 120)), float(rng.uniform(-120, 120)),
             float(rng.uniform(-4, 4))]
        w = [float(v) for v in rng.normal(0, 40, 3)]
        if k % 7 == 0:
            q[k % 3] = hostile[k % len(hostile)]
        if k % 11 == 0:
            w[k % 3] = hostile[(k // 11) % len(hostile)]
        t += float(rng.uniform(-0.001, 0.004))
        bits = [int(b) for b in rng.integers(0, 2 ** 32, rule.words)]
        if k % 2:                                   # mostly real pairs
            bits = [b & m for b, m in zip(bits, _pair_mask(rule))]
            bits = [b & int(rng.integers(0, 2 ** 32)) & int(rng.integers(0, 2 ** 32))
                    for b in bits]
        records.append(_raw(rule, bits, q, t, w))
    blob = b"".join(bytes(r) for r in records)
    path = tmp_path / "observations.bin"
    path.write_bytes(blob)
    run = subprocess.run([str(exe), str(path), repr(float(tables.lever))], capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    counts = [int(v) for v in run.stdout.split()]
    assert sum(counts) == 2 * len(records) and counts[BAD] > 0 and counts[0] > 0


def _pair_mask(rule):
    mask = [0] * rule.words
    for i in range(rule.n_pairs):
        mask[i >> 5] |= 1 << (i & 31)
    return mask


def test_observation_record_matches_the_c_layout(rule):
    # the driver reads what ctypes writes: the same struct on this compiler's ABI
    size = ctypes.sizeof(rule.Observation)
    assert size == 4 * rule.words + (4 if rule.words % 2 else 0) + 7 * 8
    assert struct.calcsize("<d") == 8


def test_table_c_in_the_closed_loop_is_the_table_controller(dual):
    # `deca run --controller table-c`: the same trial, the same decision time -> the same
    # insertion (the loop's lead contains the decision time: with each controller's own
    # measured time the trajectories part, as two Python runs at two decision times do)
    path, tables, _, _, _, _ = dual
    for seed in (0, 1):
        out = {}
        for name in ("table", "table-c"):
            cfg = RunConfig(controller=name, speed=1500.0, seed=seed, start_lift=3.0,
                            calibration_error=(1.0, 0.5, -0.005),
                            latency=LatencyConfig(fixed=40e-6), record=False)
            r = run_insertion(tables, cfg)
            out[name] = (r.success, r.cause, r.time_s, r.peak_force_n, r.estimate)
        assert out["table"] == out["table-c"], out


def test_the_table_c_cache_is_rebuilt_when_the_exporter_changes(dual, tmp_path, monkeypatch):
    # the exported constants (tolerances, margins) are read from the Python modules, not the
    # table file: the cached rule is keyed by that Python too (a changed constant there
    # once kept serving the library built before it)
    from export import ffi
    path, tables, _, _, _, _ = dual
    setup = setup_of(tables)
    monkeypatch.setenv("DECA_CACHE", str(tmp_path))
    ffi._RULES.clear()
    first = ffi.table_rule(tables, setup).path
    ffi._RULES.clear()
    assert ffi.table_rule(tables, setup).path == first          # the same sources: cached
    ffi._RULES.clear()
    monkeypatch.setattr(ffi, "_EXPORTER", ["another exporter"])
    assert ffi.table_rule(tables, setup).path != first
    ffi._RULES.clear()
