"""The pure parts of benchmarks/bench_gallery.py: Wilson intervals, the "never below" rule,
the seat share of a trial record, the report's points and markdown, and the README block
replacement (on a temporary file). No simulation, no compile: well under a second."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

from runtime.sweep import wilson

ROOT = Path(__file__).resolve().parents[1]


def _load():
    spec = importlib.util.spec_from_file_location("bench_gallery",
                                                  ROOT / "benchmarks" / "bench_gallery.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


bg = _load()
Z = 1.959964


def wilson_by_hand(k, n, z=Z):
    """The Wilson score interval written out from its formula."""
    p = k / n
    centre = (p + z ** 2 / (2 * n)) / (1 + z ** 2 / n)
    half = z / (1 + z ** 2 / n) * math.sqrt(p * (1 - p) / n + z ** 2 / (4 * n ** 2))
    return centre - half, centre + half


@pytest.mark.parametrize("k", [0, 1, 15, 29, 30])
def test_wilson_matches_the_formula(k):
    lo, hi = wilson(k, 30)
    elo, ehi = wilson_by_hand(k, 30)
    assert lo == pytest.approx(max(0.0, elo), abs=1e-12)
    assert hi == pytest.approx(min(1.0, ehi), abs=1e-12)


def test_wilson_known_values():
    # closed forms at the ends: 0/n -> [0, z^2/(n+z^2)], n/n -> [n/(n+z^2), 1]
    z2 = Z * Z
    assert wilson(0, 30) == pytest.approx((0.0, z2 / (30 + z2)), abs=1e-12)
    assert wilson(30, 30) == pytest.approx((30 / (30 + z2), 1.0), abs=1e-12)
    assert wilson(0, 30)[1] == pytest.approx(0.1135, abs=1e-4)
    assert wilson(30, 30)[0] == pytest.approx(0.8865, abs=1e-4)
    # 15/30: the textbook 0.3315 .. 0.6685, symmetric about one half
    lo, hi = wilson(15, 30)
    assert (lo, hi) == pytest.approx((0.3315, 0.6685), abs=1e-4)
    assert lo + hi == pytest.approx(1.0, abs=1e-12)


def test_never_below_rule():
    assert bg.never_below((0.3, 0.7), (0.5, 0.9))          # overlap
    assert bg.never_below((0.8, 1.0), (0.1, 0.4))          # above
    assert bg.never_below((0.2, 0.5), (0.5, 0.8))          # touching counts as overlap
    assert not bg.never_below((0.0, 0.11), (0.89, 1.0))    # strictly below
    # on Wilson intervals of 30 trials against 30/30 ([0.886, 1]): 24/30 ([0.627, 0.905])
    # overlaps it, 23/30 ([0.591, 0.882]) lies below it
    assert bg.never_below(wilson(24, 30), wilson(30, 30))
    assert not bg.never_below(wilson(23, 30), wilson(30, 30))
    assert bg.never_below(wilson(30, 30), wilson(0, 30))


def _record(seat=0, decisions=500, latency=2e-5, tick=1e-3, time_s=0.5, success=True,
            controller="table", speed=370.0, force=20.0, cause=None):
    return {"controller": controller, "speed_mm_s": speed, "success": success,
            "cause": cause or ("success" if success else "jam"), "time_s": time_s,
            "peak_force_n": force, "events": {"seat": seat, "goal": 1} if seat else {"goal": 1},
            "latency_s": [latency] * decisions, "compute_s": [], "unwanted": 0,
            "recoveries": 0, "decisions": decisions, "tick_s": tick}


def test_seat_share_of_a_record():
    r = _record(seat=120, decisions=500, time_s=0.5)
    assert bg.decision_period(r) == pytest.approx(1e-3)     # max(tick, 20 us)
    assert bg.seat_seconds(r) == pytest.approx(0.120)
    assert bg.seat_share(r) == pytest.approx(0.24)
    # a decision slower than the tick sets the period
    slow = _record(seat=50, decisions=100, latency=4e-3, time_s=0.4)
    assert bg.seat_share(slow) == pytest.approx(50 * 4e-3 / 0.4)
    # mixed: the mean of max(tick, latency) over the decisions
    mixed = dict(_record(seat=10, time_s=0.1), latency_s=[2e-5] * 50 + [3e-3] * 50)
    assert bg.decision_period(mixed) == pytest.approx(2e-3)
    assert bg.seat_share(mixed) == pytest.approx(10 * 2e-3 / 0.1)
    assert bg.seat_share(_record(seat=0)) == 0.0
    # an errored trial (no decisions, no time) has no share
    assert bg.seat_share(dict(_record(), latency_s=[], time_s=None)) is None


def test_points_pair_the_controllers_and_flag_below():
    trials = ([_record(seat=100, time_s=0.5, speed=370.0) for _ in range(3)]
              + [_record(success=False, speed=370.0, force=90.0)]
              + [_record(controller="compliance", speed=370.0, time_s=0.7)] * 4
              + [_record(success=False, speed=1500.0, force=300.0)] * 4
              + [_record(controller="compliance", speed=1500.0)] * 4)
    pts = bg.points_of(trials, "wrench", {370.0: "37cm/s", 1500.0: "150cm/s"})
    assert [p["speed"] for p in pts] == ["37cm/s", "150cm/s"]
    p37, p150 = pts
    assert p37["monitor"] == "wrench" and p37["noise_n"] == 0.5
    assert p37["table"]["successes"] == 3 and p37["table"]["trials"] == 4
    assert p37["table"]["wilson95"] == pytest.approx(list(wilson(3, 4)))
    assert p37["table"]["median_seat_share"] == pytest.approx(0.2)   # successes only
    assert p37["table"]["median_peak_force_n"] == pytest.approx(20.0)  # over all trials
    assert p37["compliance"]["median_time_s"] == pytest.approx(0.7)
    assert p37["never_below"] is True
    assert p150["table"]["successes"] == 0 and p150["table"]["median_time_s"] is None
    assert p150["table"]["median_seat_share"] is None
    assert p150["never_below"] is False

    report = {"commit": "abc", "dirty": False, "trials": 4, "speeds": ["37cm/s", "150cm/s"],
              "speeds_mm_s": [370.0, 1500.0], "monitors": ["wrench"], "decision_s": 2e-5,
              "grid": "task",
              "tasks": [{"task": "peg", "compile": {"seconds": 1.5, "guaranteed_mm_s": 366.0,
                                                    "accuracy_deg": {"p95": 0.25}},
                         "points": pts, "causes": {"table": {"jam": 5}, "compliance": {}}}]}
    md = bg.markdown(report)
    rows = [ln for ln in bg.table_md(report).splitlines()[2:]]
    assert len(rows) == 2                                   # one per task x speed
    assert "| peg | 37 | 1.5 | 0.25 | 37 | 3 vs 4 |" in rows[0]     # 366 mm/s: 37 cm/s
    assert "0 vs 4 ✗" in rows[1]
    assert "(s)" in md and "(N)" in md and "(%)" in md      # units in the headers
    assert "Below: peg 150cm/s wrench" in md
    # compile seconds measured apart (--compile-report) are named in the caption
    apart = dict(report, grid="tables", tables_dir="/tmp/t",
                 compile_report={"file": "c.json", "commit": "def", "dirty": False})
    assert "from c.json, `--compile-only` at def, measured apart" in bg.caption(apart)
    assert "| peg | 37 | 1.5 | 0.25 |" in bg.table_md(apart)


def test_readme_block_replacement(tmp_path):
    text = ("# Title\n\nintro\n\n<!-- gallery:begin -->\nold caption\n\n| a |\n|---|\n| 1 |\n"
            "<!-- gallery:end -->\n\nafter the table\n")
    path = tmp_path / "README.md"
    path.write_text(text)
    bg.write_between_markers(path, "new caption\n\n| b |\n|---|\n| 2 |\n")
    out = path.read_text()
    assert out == ("# Title\n\nintro\n\n<!-- gallery:begin -->\nnew caption\n\n| b |\n|---|\n"
                   "| 2 |\n<!-- gallery:end -->\n\nafter the table\n")
    bg.write_between_markers(path, "new caption\n\n| b |\n|---|\n| 2 |")   # idempotent
    assert path.read_text() == out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md"]   # no temp left
    with pytest.raises(ValueError):
        bg.replace_block("no markers here", "x")
    with pytest.raises(ValueError):
        bg.replace_block("<!-- gallery:end --> <!-- gallery:begin -->", "x")
    with pytest.raises(ValueError):
        bg.replace_block(text + text, "x")
    missing = tmp_path / "other.md"
    missing.write_text("nothing\n")
    with pytest.raises(ValueError):
        bg.write_between_markers(missing, "x")
    assert missing.read_text() == "nothing\n"


def test_the_real_readme_has_the_markers_once():
    text = (ROOT / "README.md").read_text()
    assert text.count(bg.BEGIN) == 1 and text.count(bg.END) == 1
    assert bg.replace_block(text, "x").count("x") >= 1
