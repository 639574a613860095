"""The calibration error in the closed loop: no controller sees the truth, an insertion
with an error, and the command line (runtime/run.py, deca run / compare)."""
from __future__ import annotations

import json
from math import degrees, radians
from pathlib import Path

import numpy as np
import pytest

from runtime.calibration import compose, draw_errors, rotate
from runtime.latency import DecisionClock
from runtime.run import (LatencyConfig, MonitorConfig, RunConfig, build_controller,
                         loop_delay, run_insertion, setup_of)
from runtime.tableset import TableSet

ROOT = Path(__file__).resolve().parents[1]


# --- no truth in any controller's inputs --------------------------------------------------
ERROR_A = (1.5, -0.8, radians(0.7))
ERROR_B = (-1.2, 1.9, radians(-0.9))
FIXED = LatencyConfig(fixed=3e-6)


@pytest.fixture(scope="module")
def tables(dual_table_32):
    return TableSet.load(dual_table_32)


@pytest.fixture(scope="module")
def recorded(tables):
    """{controller: RunResult} of a recorded 37 cm/s run with calibration error A."""
    return {name: run_insertion(tables, RunConfig(controller=name, record=True,
                                                  calibration_error=ERROR_A, latency=FIXED,
                                                  speed=370.0))
            for name in ("table", "compliance")}


@pytest.mark.parametrize("name", ["table", "online-exact", "compliance"])
def test_decisions_do_not_depend_on_the_true_error(tables, recorded, name):
    """Two controllers built by build_controller, one under calibration_error A and one
    under B (all else equal), replay the table run's observations: bit-identical
    decisions (velocity, transition, mode), and not trivially (some move, and a net
    controller's localiser updated)."""
    setup = setup_of(tables)
    obs = recorded["table"].observations
    ctl = []
    for err in (ERROR_A, ERROR_B):
        cfg = RunConfig(controller=name, calibration_error=err, latency=FIXED, speed=370.0)
        lead = loop_delay(cfg, DecisionClock(FIXED.fixed, None, 1.0, cfg.seed, name))
        ctl.append(build_controller(name, setup, cfg, lead))
    da = [ctl[0].decide(o) for o in obs]
    db = [ctl[1].decide(o) for o in obs]
    assert [(d.qdot, d.transition, d.mode) for d in da] == \
        [(d.qdot, d.transition, d.mode) for d in db]
    assert sum(any(d.qdot) for d in da) > len(da) // 2
    loc = getattr(ctl[0], "localiser", None)
    if name != "compliance":
        assert loc is not None and loc.events["localise_update"] > 0
        assert loc.estimate == ctl[1].localiser.estimate


@pytest.mark.parametrize("name", ["table", "compliance"])
def test_observations_are_the_belief_never_the_truth(recorded, name):
    """Every Observation of a run with error A: q == compose(A, true q) and the wrench ==
    rotate(ea, true wrench) at the sample of the same time (result.samples; the first
    decision reads the initial pose q0 at t = 0), within 1e-9 mm / rad / N."""
    r = recorded[name]
    assert r.calibration_error == ERROR_A
    true_q = dict(zip(r.samples["t"], r.samples["q"]))
    true_w = dict(zip(r.samples["t"], r.samples["wrench"]))
    first, *rest = r.observations
    assert first.t == 0.0 and first.q == pytest.approx(compose(ERROR_A, r.q0), abs=1e-9)
    assert len(rest) > 100
    for o in rest:
        assert o.t in true_q, o.t
        assert o.q == pytest.approx(compose(ERROR_A, true_q[o.t]), abs=1e-9), o.t
        assert o.wrench == pytest.approx(rotate(ERROR_A[2], true_w[o.t]), abs=1e-9), o.t
    offset = max(abs(a - b) for o in rest for a, b in zip(o.q[:2], true_q[o.t][:2]))
    assert offset > 1.0                       # mm: the error is really there


# --- an insertion with a calibration error -------------------------------------------------
SCENARIO = dict(speed=1500.0, calibration_error=(2.0, -1.0, radians(0.5)), seed=0,
                monitor=MonitorConfig(kind="contact"), latency=FIXED, record=False)


def test_dual_peg_at_150cm_s_with_a_calibration_error(tables):
    """150 cm/s, e = (2 mm, -1 mm, 0.5 deg), contact monitor, fixed 3 us, seed 0, the
    32^3 table: success, peak force below the damage limit (100 N; measured 43.7 N), final
    estimate within 0.3 mm and 0.15 deg of e (measured 0.000 mm, 0.005 mm, 0.020 deg; seeds
    0-5 all succeed, peak <= 78.6 N, errors <= 0.011 mm and 0.029 deg)."""
    r = run_insertion(tables, RunConfig(**SCENARIO))
    assert r.success, (r.cause, r.detail)
    assert r.peak_force_n < tables.task.damage_force
    e = SCENARIO["calibration_error"]
    assert r.calibration_error == e and r.estimate is not None
    assert abs(r.estimate[0] - e[0]) <= 0.3 and abs(r.estimate[1] - e[1]) <= 0.3, r.estimate
    assert degrees(abs(r.estimate[2] - e[2])) <= 0.15, r.estimate
    assert r.events["localise_update"] > 0


def test_dual_peg_without_a_localiser(tables):
    """calibration_box (0, 0, 0): no localiser, the belief taken as the truth. It is not
    reliably worse at this seed (measured: success, peak 68.9 N; seed 2 of 0-5 ends in a
    dead end, against 6 of 6 with the localiser), so only its shape is asserted."""
    r = run_insertion(tables, RunConfig(**SCENARIO, calibration_box=(0.0, 0.0, 0.0)))
    assert r.estimate is None
    assert r.calibration_error == SCENARIO["calibration_error"]
    assert not any(k.startswith("localise") for k in r.events)


# --- the command line --------------------------------------------------------------------
def _main(argv, capsys):
    from deca.cli import main
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap


def test_run_with_a_calibration_error(dual_table_32, capsys):
    """deca run at 150 cm/s with --calibration-error 2mm,-1mm,0.5deg, the wrench monitor
    at 0.5 N: exit 0 (measured: success, 48.5 N); the error reported in task units (cm,
    cm, deg), 1e-9; an estimate reported, near the truth."""
    rc, cap = _main(["run", dual_table_32, "--speed", "150cm/s", "--calibration-error",
                     "2mm,-1mm,0.5deg", "--seed", "0", "--monitor", "wrench", "--noise", "0.5",
                     "--json", "--latency", "0.000003"], capsys)
    r = json.loads(cap.out)
    assert rc == 0, (r["cause"], r["detail"])
    assert r["calibration_error"] == pytest.approx([0.2, -0.1, 0.5], abs=1e-9)
    assert r["calibration_estimate"] is not None and len(r["calibration_estimate"]) == 3
    assert r["calibration_box"] == pytest.approx([0.2, 0.2, 1.0], abs=1e-9)
    est = np.array(r["calibration_estimate"])
    # near the truth: within 0.05 mm, 0.05 mm, 0.15 deg (measured 0.0005 mm, 0.0024 mm,
    # 0.092 deg; 0.019 deg before the loss made by the next command, runtime/ahead.py,
    # with which the run leaves {2-e, a-11} 15-30 ms sooner); a contact's equation may
    # take it past the box (EQUALITY_ROOM)
    assert np.all(np.abs(est - [0.2, -0.1, 0.5]) <= [0.005, 0.005, 0.15]), est


@pytest.mark.parametrize("extra, option", [
    (("--calibration-error", "1,2"), "--calibration-error"),
    (("--calibration-error", "1mm,x,0"), "--calibration-error"),
    (("--calibration-error", "1,2,0", "--position-error", "1,2"),
     "--calibration-error and --position-error"),
], ids=["two-values", "not-a-number", "both-options"])
def test_run_calibration_user_errors(dual_table_32, capsys, extra, option):
    rc, cap = _main(["run", dual_table_32, "--speed", "150cm/s", *extra], capsys)
    assert rc == 2
    lines = cap.err.strip().splitlines()
    assert cap.out == "" and len(lines) == 1, cap.err
    assert lines[0].startswith("deca run: error:") and option in lines[0], lines[0]


COMPARE = ("--controllers", "table", "--speeds", "150cm/s", "--trials", "2",
           "--latency", "0.000003", "--json", "--workers", "1", "--fresh")


def test_compare_draws_per_trial_errors_in_the_box(dual_table_32, tmp_path, capsys,
                                                   monkeypatch):
    """--calibration box: every trial's error inside the task's box (cm, cm, deg), trial k
    the k-th row of draw_errors(box, trials, seed); the same command twice gives the same
    trials (error, estimate, outcome, time, force)."""
    monkeypatch.chdir(tmp_path)                  # the trial journal goes to ./.deca
    task = TableSet.load(dual_table_32).task
    runs = []
    for _ in range(2):
        rc, cap = _main(["compare", dual_table_32, *COMPARE, "--calibration", "box"], capsys)
        assert rc == 0, cap.err
        runs.append(json.loads(cap.out))
    first = runs[0]
    assert first["calibration"] == "box"
    assert first["calibration_draw"] == pytest.approx([0.2, 0.2, 1.0], abs=1e-9)
    rows = first["trials_detail"]
    assert [t["trial"] for t in rows] == [0, 1]
    draw = draw_errors(task.calibration, 2, 0)
    for t in rows:
        assert all(abs(v) <= b + 1e-12 for v, b in zip(t["calibration_error"], [0.2, 0.2, 1.0]))
        assert t["calibration_error"] == pytest.approx(task.q_out(draw[t["trial"]]), abs=1e-12)
        assert t["calibration_estimate"] is not None
    assert rows[0]["calibration_error"] != rows[1]["calibration_error"]
    assert runs[1]["trials_detail"] == rows
    assert [{k: e[k] for k in ("successes", "causes")} for e in runs[1]["results"]] == \
        [{k: e[k] for k in ("successes", "causes")} for e in first["results"]]


def test_compare_draws_within_a_given_box(dual_table_32, tmp_path, capsys, monkeypatch):
    """--calibration 1mm,1mm,0.5deg: draws within (0.1 cm, 0.1 cm, 0.5 deg)."""
    monkeypatch.chdir(tmp_path)
    rc, cap = _main(["compare", dual_table_32, *COMPARE, "--calibration", "1mm,1mm,0.5deg",
                     "--t-max", "0.05"], capsys)
    assert rc == 0, cap.err
    r = json.loads(cap.out)
    assert r["calibration_draw"] == pytest.approx([0.1, 0.1, 0.5], abs=1e-9)
    for t in r["trials_detail"]:
        assert all(abs(v) <= b + 1e-12 for v, b in zip(t["calibration_error"], [0.1, 0.1, 0.5]))
        assert any(t["calibration_error"])


def test_compare_box_on_a_task_without_one(compiled_table, tmp_path, capsys, monkeypatch):
    """The corner block states no calibration box: --calibration box exits 2, one line."""
    monkeypatch.chdir(tmp_path)
    table = compiled_table("corner_block", 8)
    rc, cap = _main(["compare", table, *COMPARE, "--calibration", "box"], capsys)
    assert rc == 2 and cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "--calibration box" in lines[0], lines
    assert not (tmp_path / ".deca").exists()
