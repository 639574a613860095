"""tools/cap_time.py: where the dual peg's insertion time goes, against the cap itself."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "cap_time.py"
DECISION = 20e-6     # s: a fixed decision time, so that the runs are deterministic


def _tool():
    spec = importlib.util.spec_from_file_location("cap_time", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_run_at_150_cm_s_split_by_state_and_limiting_pair(dual_table_32):
    out = _tool().cap_time(dual_table_32, 1500.0, seed=1, decision=DECISION)
    assert out["success"]
    states = {tuple(r["marking"]): r for r in out["states"]}
    # every tick is in one recognised state: the states' times add up to the run's (1 ms ticks)
    assert sum(r["taken_ms"] for r in out["states"]) == pytest.approx(out["time_s"] * 1e3,
                                                                       abs=2.0)
    # the executor is slower than the exact cap on its own path (table cells, pose margin,
    # regain delays), and the cap itself costs most of the run (293 of 393 ms at 20 us)
    assert 0.5 * out["time_s"] < out["at_cap_s"] < out["time_s"]
    # the slide on surface 10 is capped by corner 2 closing on the tip n, not by corner a
    # behind wall 13's line nor by corner 2 behind side e (approach.py's behind rule); e
    # meets corner 2 only as a reaches it, at the slide's end (1.1 of 38 ms since the
    # first approach's brake changed the path)
    slide = states[("a-10",)]["limiting_pairs_ms"]
    assert max(slide, key=slide.get) == "2-n"
    assert "a-13" not in slide and slide.get("2-e", 0.0) < 0.05 * sum(slide.values())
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
    # most of the run is on the table path (365 of 393 ms; the rest is the seat and the
    # regain moves), and the executor's last cap is within 25 % of the time it takes
    # there (the wrist and the servo's share; 356 against 365 ms)
    assert out["table_s"] > 0.6 * out["time_s"]
    assert out["spread_s"] == pytest.approx(out["table_s"], rel=0.25)
    # the model's floor only adds margins to the exact cap (the delay's lead point, the
    # spread, the goal turn), tick by tick: never faster than the cap, in every state;
    # and the executor, whose cells add one more, takes longer than the floor over the run
    # (seeds 0-7 at 20 us: the floor 297 ms against 315 taken, 237 at the cap)
    for r in out["states"]:
        assert r["floor_ms"] >= r["at_cap_ms"] - 1e-6
    assert out["at_cap_s"] < out["floor_s"] < out["time_s"]


def test_an_online_controller_is_split_the_same_way(dual_table_32):
    """--controller online-exact: the same columns, its own caps (at q, exactly) as the
    stages: they still only lower the speed, and its time at its own cap is no more than
    the table cells' on their run (the cell's smallest corner is the tables' margin)."""
    tool = _tool()
    online = tool.cap_time(dual_table_32, 1500.0, seed=1, controller="online-exact",
                           decision=DECISION)
    table = tool.cap_time(dual_table_32, 1500.0, seed=1, decision=DECISION)
    assert online["success"] and online["controller"] == "online-exact"
    assert online["table_s"] > 0.6 * online["time_s"]
    for r in online["states"]:
        assert r["cell_ms"] <= r["delay_ms"] + 1e-6 <= r["spread_ms"] + 2e-6
    assert online["cell_s"] <= table["cell_s"]
