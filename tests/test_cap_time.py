"""tools/cap_time.py: where the dual peg's insertion time goes, against the cap itself."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "cap_time.py"


def _tool():
    spec = importlib.util.spec_from_file_location("cap_time", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_run_at_150_cm_s_split_by_state_and_limiting_pair(dual_table_32):
    out = _tool().cap_time(dual_table_32, 1500.0, seed=1)
    assert out["success"]
    states = {tuple(r["marking"]): r for r in out["states"]}
    # every tick is in one recognised state: the states' times add up to the run's (1 ms ticks)
    assert sum(r["taken_ms"] for r in out["states"]) == pytest.approx(out["time_s"] * 1e3,
                                                                       abs=2.0)
    # the executor is slower than the exact cap on its own path (table cells, pose margin,
    # regain delays), and the cap itself costs most of the run (321 of 420 ms measured)
    assert 0.5 * out["time_s"] < out["at_cap_s"] < out["time_s"]
    # the slide on surface 10 is capped by corner 2 closing on the tip n, not by corner a
    # behind wall 13's line nor by corner 2 behind side e (approach.py's behind rule)
    slide = states[("a-10",)]["limiting_pairs_ms"]
    assert max(slide, key=slide.get) == "2-n"
    assert "a-13" not in slide and "2-e" not in slide
    # the time near contact (the limiting pair within touch_speed x brake_time = 4 mm) is
    # part of the time at the cap, state by state, and most of it on this task
    assert all(0.0 <= r["near_ms"] <= r["at_cap_ms"] + 1e-9 for r in out["states"])
    assert 0.4 * out["at_cap_s"] < out["near_s"] <= out["at_cap_s"]
    # the executor's caps, stage by stage, only ever lower the speed: the path takes at
    # least as long at the cell's cap with the delay's as at the cell's alone, and with the
    # spread's as with both (ms summed in the same ticks; 1e-6 ms of rounding)
    for r in out["states"]:
        assert r["cell_ms"] <= r["delay_ms"] + 1e-6 <= r["spread_ms"] + 2e-6
        assert 0.0 <= r["table_ms"] <= r["taken_ms"] + 1e-9
    # most of the run is on the table path, and the executor's last cap is within 25 % of
    # the time it takes there (the wrist and the servo's share; 380 vs 373 ms measured)
    assert out["table_s"] > 0.8 * out["time_s"]
    assert out["spread_s"] == pytest.approx(out["table_s"], rel=0.25)
