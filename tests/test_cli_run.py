"""deca run and deca compare, in-process: JSON shapes, figures written, user errors."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from compiler.task.load import load_task
from deca.cli import main

ROOT = Path(__file__).resolve().parents[1]
FAST = ("--latency", "0", "--t-max", "0.06")      # fixed latency, short budget: reproducible


@pytest.fixture(scope="module")
def table(dual_table_8):
    return dual_table_8


def _json(capsys, *argv):
    """The JSON report; deca run's exit status says whether the insertion succeeded."""
    rc = main([*argv, "--json"])
    r = json.loads(capsys.readouterr().out)
    assert rc == (0 if argv[0] == "compare" or r["success"] else 1), (rc, r.get("cause"))
    return r


def test_run_json_shape_and_plot(table, tmp_path, capsys):
    plot = tmp_path / "profile.png"
    r = _json(capsys, "run", table, "--speed", "37cm/s", "--angle", "30deg", *FAST,
              "--plot", str(plot))
    for key in ("success", "cause", "time_s", "peak_force_n", "trace", "true_trace",
                "latency_us", "compute_us", "events", "unwanted", "recoveries", "seed",
                "q0", "speed", "speed_mm_s", "controller", "monitor", "detail"):
        assert key in r, key
    assert isinstance(r["success"], bool) and isinstance(r["cause"], str)
    assert r["speed"] == "37cm/s" and r["speed_mm_s"] == pytest.approx(370.0, rel=1e-12)
    assert r["seed"] == 0 and r["controller"] == "table"
    assert r["q0"][2] == pytest.approx(30.0, abs=1e-9)                 # task units: deg
    assert r["trace"][0] == {"t": 0.0, "marking": []}                 # starts out of contact
    for e in r["trace"] + r["true_trace"]:
        assert set(e) == {"t", "marking"} and isinstance(e["marking"], list)
        assert all(isinstance(p, str) for p in e["marking"])
    ts = [e["t"] for e in r["trace"]]
    assert ts == sorted(ts) and ts[-1] <= 0.06 + 1e-3
    assert r["latency_us"] == {"median": 0.0, "p99": 0.0, "max": 0.0}  # fixed at 0 s
    assert r["compute_us"]["median"] > 0 and r["compute_us"]["p99"] >= r["compute_us"]["median"]
    assert r["latency_mode"] == "fixed" and r["latency_profile"] == {}
    assert r["robot"] == {"servo_rate_hz": 1000.0, "latency_s": 0.002, "accel_m_s2": 200.0}
    assert r["decisions"] > 0
    assert plot.stat().st_size > 10_000


def test_run_offset_in_task_units(table, capsys):
    task = load_task(ROOT / "tasks" / "dual_peg.yaml")
    x0, y0, _ = task.q_out(task.initial_pose)
    a = _json(capsys, "run", table, "--speed", "37cm/s", "--angle", "30deg",
              "--offset", "0.1,-0.05", *FAST)
    b = _json(capsys, "run", table, "--speed", "37cm/s", "--angle", "30deg",
              "--offset", "1mm,-0.5mm", *FAST)
    assert a["q0"][:2] == pytest.approx([x0 + 0.1, y0 - 0.05], abs=1e-9)   # cm
    assert a["q0"] == pytest.approx(b["q0"], abs=1e-12)
    assert a["offset"] == pytest.approx([0.1, -0.05], abs=1e-12)


def test_run_text(table, capsys):
    assert main(["run", table, "--speed", "64cm/s", "--angle", "30deg", *FAST]) == 1  # timeout
    out = capsys.readouterr().out
    assert "outcome: FAILED (timeout)" in out
    assert "recognised contact states:" in out and "decision time" in out


@pytest.mark.parametrize("json_flag", [(), ("--json",)])
def test_run_exit_status_success_and_failure(table, capsys, json_flag):
    """0: the insertion succeeded; 1: it failed, the outcome still printed; 2: bad input."""
    # succeeds at the 8^3 grid from 30 deg (from 20 deg it did before the first approach's
    # brake; on these 4-5 mm cells that start now lands on wall 12 at 143 N)
    ok = ["run", table, "--speed", "37cm/s", "--angle", "30deg", "--latency", "0", *json_flag]
    assert main(ok) == 0
    out = capsys.readouterr().out
    assert ('"success": true' in out) if json_flag else ("outcome: SUCCESS" in out)
    assert main(["run", table, "--speed", "37cm/s", "--angle", "20deg", *FAST, *json_flag]) == 1
    cap = capsys.readouterr()
    assert ('"cause": "timeout"' in cap.out) if json_flag else ("FAILED (timeout)" in cap.out)
    assert cap.err == ""
    assert main(["run", table, "--speed", "fast", *json_flag]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and len(cap.err.strip().splitlines()) == 1


def test_animation_written(table, tmp_path):
    from PIL import Image

    from compiler.task.load import parse_task
    from runtime.figures import MAX_FRAMES, animation
    from runtime.run import LatencyConfig, RunConfig, run_insertion
    from runtime.tableset import TableSet
    ts = TableSet.load(table)
    task = parse_task(ts.file.task_text, "dual_peg.yaml")
    res = run_insertion(ts, RunConfig(speed=370.0, angle=0.5, latency=LatencyConfig(fixed=0.0), t_max=0.03))
    gif = tmp_path / "run.gif"
    animation(res, task, gif)
    assert gif.stat().st_size > 1000
    with Image.open(gif) as im:
        assert 1 < im.n_frames <= MAX_FRAMES


@pytest.mark.parametrize("extra, message", [
    (("--speed", "37"), "needs a unit"),
    (("--speed", "37kg/s"), "unknown speed unit"),
    (("--speed=-5cm/s",), "must be positive"),
    (("--speed", "37cm/s", "--angle", "30"), "needs a unit"),
    (("--speed", "37cm/s", "--angle", "400deg"), "between -180deg and 180deg"),
    (("--speed", "37cm/s", "--offset", "1"), r"two values DX,DY \(in cm\)"),
    (("--speed", "37cm/s", "--offset", "1,x"), "'x' is neither a number"),
    (("--speed", "37cm/s", "--cpu-scale", "0"), "--cpu-scale must be positive"),
    (("--speed", "37cm/s", "--plot", "out.txt"), "use a .png"),
])
def test_run_user_errors(table, capsys, extra, message):
    assert main(["run", table, *extra]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("deca run: error:")
    assert re.search(message, lines[0]), lines[0]


def test_missing_table_is_a_table_error(tmp_path, capsys):
    assert main(["run", str(tmp_path / "none.h5"), "--speed", "37cm/s"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.h5" in err[0]


def test_compare_json_shape_and_plot(table, tmp_path, capsys):
    plot = tmp_path / "speed.png"
    r = _json(capsys, "compare", table, "--speeds", "37cm/s,150cm/s", "--angles", "30deg",
              "--controllers", "table,online-exact", "--trials", "1", "--workers", "1",
              "--latency", "0.0005", "--t-max", "0.05", "--plot", str(plot))
    for key in ("results", "speed_at_90", "seed", "trials", "workers", "controllers",
                "speeds", "speeds_mm_s", "angles", "monitor", "cpu_scale", "latency_s"):
        assert key in r, key
    assert [(e["controller"], e["speed"]) for e in r["results"]] == [
        ("table", "37cm/s"), ("table", "150cm/s"),
        ("online-exact", "37cm/s"), ("online-exact", "150cm/s")]
    for e in r["results"]:
        for key in ("success_rate", "trials", "median_time_s", "latency_us", "recoveries",
                    "unwanted", "median_peak_force_n", "causes"):
            assert key in e, key
        assert e["trials"] == 1 and 0.0 <= e["success_rate"] <= 1.0
        assert e["latency_us"]["median"] == pytest.approx(500.0, abs=1e-6)   # fixed 0.5 ms
    assert set(r["speed_at_90"]) == {"table", "online-exact"}
    assert r["angles"] == ["30deg"] and r["speeds_mm_s"] == pytest.approx([370.0, 1500.0])
    assert plot.stat().st_size > 10_000


def test_compare_replays_its_latency_profile(table, tmp_path, capsys, monkeypatch):
    """Measured decision times go into the report as profiles; the same command line with
    --latency-profile of that report gives the same per-trial outcomes (no wall clock)."""
    monkeypatch.chdir(tmp_path)                 # the trial journal goes to ./.deca
    argv = ("compare", table, "--speeds", "37cm/s,150cm/s", "--angles", "30deg",
            "--controllers", "table,online-exact,compliance", "--trials", "2",
            "--workers", "1", "--t-max", "0.15", "--fresh")
    first = _json(capsys, *argv)
    prof = first["latency_profile"]
    assert set(prof) == {"table", "online-exact", "compliance"}
    for p in prof.values():
        assert p["n"] == len(p["samples_us"]) > 0
        assert 0 < p["median"] <= p["p99"] <= p["max"]
    saved = tmp_path / "first.json"
    saved.write_text(json.dumps(first))
    again = _json(capsys, *argv, "--latency-profile", str(saved))
    assert again["latency_profile"] == prof
    keys = ("controller", "speed", "successes", "median_time_s", "median_peak_force_n",
            "latency_us", "causes")
    assert [{k: e[k] for k in keys} for e in again["results"]] == \
        [{k: e[k] for k in keys} for e in first["results"]]
    for e in first["results"]:
        assert set(e["latency_us"]) == {"median", "p99", "max"}
        lo, hi = e["wilson95"]
        assert lo <= e["success_rate"] <= hi


@pytest.mark.parametrize("extra, message", [
    (("--speeds", "37cm/s,fast"), "--speeds: speed 'fast' needs a unit"),
    (("--angles", "30deg,45"), "--angles: angle '45' needs a unit"),
    (("--controllers", "table,paper"), "unknown 'paper'"),
    (("--trials", "0"), "--trials must be at least 1"),
])
def test_compare_user_errors(table, capsys, extra, message):
    assert main(["compare", table, *extra]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert cap.out == "" and len(lines) == 1 and message in lines[0], lines
