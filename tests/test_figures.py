"""runtime/figures.py and compiler/draw.py: the figures are written and say what they show
(synthetic inputs: no simulation, a few seconds)."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from compiler.task.load import load_task
from runtime import figures

ROOT = Path(__file__).resolve().parents[1]


def test_wilson_interval():
    from runtime.sweep import wilson
    lo, hi = wilson(9, 10)
    assert lo == pytest.approx(0.5958, abs=1e-3) and hi == pytest.approx(0.9821, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    assert wilson(0, 0) == (0.0, 1.0)
    for n in range(1, 40):                      # the interval always holds the rate
        for k in range(n + 1):
            lo, hi = wilson(k, n)
            assert lo <= k / n <= hi


def _result(task):
    a, b, goal = frozenset(), frozenset({"a-10"}), frozenset(task.goal_marking)
    t = [k * 1e-3 for k in range(1, 401)]
    marking = [a] * 100 + [b] * 200 + [frozenset({"b-12", "2-e"})] * 99 + [goal]
    return SimpleNamespace(
        success=True, cause="success", time_s=0.4, peak_force_n=97.2,
        samples={"t": t, "wrench": [(1.0, 2.0, 30.0)] * 400, "q": [(0, 0, 0)] * 400,
                 "marking": marking, "truth": marking,
                 "contact_force": [10.0] * 200 + [97.2] + [20.0] * 199})


@pytest.mark.parametrize("with_contact", [True, False])
def test_force_profile_written(tmp_path, monkeypatch, with_contact):
    task = load_task(ROOT / "tasks" / "dual_peg.yaml")
    res = _result(task)
    if not with_contact:
        del res.samples["contact_force"]
    titles = []
    plt = figures._plt()
    orig = plt.Axes.set_title
    monkeypatch.setattr(plt.Axes, "set_title",
                        lambda self, t, *a, **k: titles.append(t) or orig(self, t, *a, **k))
    out = tmp_path / "run.png"
    figures.force_profile(res, task, out, trajectory=[frozenset(), frozenset({"a-10"}),
                                                      frozenset(task.goal_marking)])
    assert out.stat().st_size > 10_000
    assert any("peak contact force 97.2 N" in t and "limit 100 N" in t for t in titles)


def test_success_vs_speed_written(tmp_path):
    report = {"task": "dual_peg", "seed": 0, "monitor": "contact", "cpu_scale": 1.0,
              "results": [{"controller": c, "speed_mm_s": v, "success_rate": r, "trials": 20}
                          for c, pts in (("table", ((370, 1.0), (1500, 0.9))),
                                         ("online", ((370, 0.95), (1500, 0.4))))
                          for v, r in pts]}
    out = tmp_path / "speed.png"
    figures.success_vs_speed(report, out)
    assert out.stat().st_size > 10_000
