"""runtime.sweep: paired seeds, the same results on one or two workers, the summary."""
from __future__ import annotations

from pathlib import Path

import pytest

from runtime.latency import LatencyProfile
from runtime.run import LatencyConfig, MonitorConfig, RunConfig
from runtime.sweep import SweepGrid, run_trial, summarise, sweep, wilson, work_units

ROOT = Path(__file__).resolve().parents[1]
BASE = RunConfig(latency=LatencyConfig(fixed=0.0005), t_max=0.05)   # deterministic trials


@pytest.fixture(scope="module")
def table(dual_table_8):
    return dual_table_8


def _deterministic(trials):
    return [{k: v for k, v in t.items() if k != "compute_s"} for t in trials]   # wall time


def test_one_and_two_workers_agree(table):
    args = (table, SweepGrid(("table", "online-exact"), (370.0, 1500.0), (None,), 2, 7))
    one = sweep(*args, workers=1, base=BASE)
    two = sweep(*args, workers=2, base=BASE)
    assert len(one) == 2 * 2 * 2
    assert _deterministic(one) == _deterministic(two)          # exact equality
    assert all(t["cause"] != "error" for t in one), [t["detail"] for t in one]


def test_seeds_are_paired(table):
    trials = sweep(table, SweepGrid(("table", "online-exact"), (370.0,), (None,), 3, 11),
                   BASE, workers=1)
    by = {(t["controller"], t["trial"]): t for t in trials}
    for k in range(3):
        assert by["table", k]["seed"] == by["online-exact", k]["seed"] == 11 + k
        assert by["table", k]["q0"] == by["online-exact", k]["q0"]    # same initial error
    assert by["table", 0]["q0"] != by["table", 1]["q0"]
    assert "samples" not in by["table", 0]


def test_work_units_are_plain_data():
    units = work_units("t.h5", SweepGrid(("table",), (100.0,), (0.5, None), 2, 5),
                       RunConfig(monitor=MonitorConfig(kind="wrench")))
    assert [u["config"]["seed"] for u in units] == [5, 6, 5, 6]
    assert all(u["config"]["record"] is False and u["config"]["monitor"]["kind"] == "wrench"
               for u in units)
    assert RunConfig.from_dict(units[0]["config"]).monitor == MonitorConfig(kind="wrench")
    assert [u["config"]["angle"] for u in units] == [0.5, 0.5, None, None]


def test_a_failing_trial_is_reported_not_raised(table):
    unit = work_units(table, SweepGrid(("nonsense",), (100.0,)), BASE)[0]
    out = run_trial(unit)
    assert out["success"] is False and out["cause"] == "error" and "nonsense" in out["detail"]


def test_replayed_profiles_give_identical_trials(table):
    """A controller's decision times drawn from a profile by seed: the same profile and
    seeds give the same trials (wall-clock load does not enter), another profile others."""
    base = RunConfig(t_max=0.05)
    slow = {"table": LatencyProfile((900.0, 1500.0, 4000.0))}
    grid = SweepGrid(("table",), (370.0,), (None,), 2, 3)
    a = sweep(table, grid, base, slow, workers=1)
    b = sweep(table, grid, base, slow, workers=2)
    assert _deterministic(a) == _deterministic(b)
    assert {x for t in a for x in t["latency_s"]} <= {0.0009, 0.0015, 0.004}


def test_wilson_interval():
    """Wilson 95 % interval: 0/30 -> [0, 0.114], 30/30 -> [0.886, 1], 15/30 symmetric."""
    assert wilson(0, 30) == pytest.approx((0.0, 0.1135), abs=1e-3)
    assert wilson(30, 30) == pytest.approx((0.8865, 1.0), abs=1e-3)
    lo, hi = wilson(15, 30)
    assert lo == pytest.approx(1 - hi, abs=1e-12)


def _trial(ctl, v, ok, t=0.5, lat=(1e-5, 2e-5), unwanted=0, recoveries=0):
    return {"controller": ctl, "speed_mm_s": v, "success": ok,
            "cause": "success" if ok else "jam", "time_s": t, "peak_force_n": 10.0,
            "latency_s": list(lat), "compute_s": list(lat), "unwanted": unwanted,
            "recoveries": recoveries}


def test_summarise_hand_made():
    trials = []
    for v, n_ok in ((370.0, 10), (640.0, 9), (1500.0, 5), (3000.0, 10)):
        trials += [_trial("table", v, k < n_ok, t=0.1 * (k + 1), unwanted=k % 2)
                   for k in range(10)]
        trials += [_trial("online", v, v < 600, lat=(1e-3,), recoveries=1) for _ in range(4)]
    s = summarise(trials)
    rows = {(r["controller"], r["speed_mm_s"]): r for r in s["results"]}
    assert [r["controller"] for r in s["results"]] == ["table"] * 4 + ["online"] * 4
    t640 = rows["table", 640.0]
    assert t640["success_rate"] == pytest.approx(0.9, abs=1e-12) and t640["trials"] == 10
    assert t640["median_time_s"] == pytest.approx(0.5, abs=1e-12)   # median of 0.1..0.9
    assert t640["unwanted"] == pytest.approx(0.5, abs=1e-12)
    assert t640["causes"] == {"jam": 1, "success": 9}
    assert t640["latency_us"]["median"] == pytest.approx(15.0, abs=1e-9)
    assert rows["table", 1500.0]["success_rate"] == pytest.approx(0.5, abs=1e-12)
    assert rows["online", 640.0]["median_time_s"] is None            # no success
    assert rows["online", 370.0]["recoveries"] == pytest.approx(1.0, abs=1e-12)
    assert rows["online", 370.0]["latency_us"] == {"median": pytest.approx(1000.0),
                                                   "p99": pytest.approx(1000.0),
                                                   "max": pytest.approx(1000.0)}
    # 0.9 is not below 90 %; the first speed below is 1500 (the later 100 % does not undo it)
    assert s["speed_at_90"] == {"table": 1500.0, "online": 640.0}
    assert s["max_speed_90"] == {"table": 640.0, "online": 370.0}
    assert summarise([_trial("x", 1.0, True)])["speed_at_90"] == {"x": None}


def test_success_vs_speed_figure(tmp_path):
    from runtime.figures import success_vs_speed
    s = summarise([_trial(c, v, v < 1000) for c in ("table", "online")
                   for v in (370.0, 1500.0)])
    path = tmp_path / "s.png"
    success_vs_speed({"results": s["results"], "task": "t", "trials": 1}, path)
    assert path.stat().st_size > 10_000


def test_success_figure_with_every_count(tmp_path):
    """Every k of n from 0 to n draws (the interval may end a rounding error inside the
    rate: 6/6 gave hi = 0.99999999, a negative error bar, and a ValueError)."""
    from runtime.figures import success_vs_speed
    trials = [_trial("table", 100.0 * (k + 1), j < k) for k in range(7) for j in range(6)]
    s = summarise(trials)
    success_vs_speed({"results": s["results"], "task": "t", "trials": 6}, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 10_000
