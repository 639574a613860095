"""The speed a compiled plan guarantees at contact (compiler/guarantee.py) and what deca
compile says of it: the numbers against the scalar force rate, the warning where the touch
speed lands above it, and its absence where the force bound caps the tables by it."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from compiler.compile import compile_task
from compiler.guarantee import landing_rates, landing_speeds, plan_steps
from compiler.synthesis import impact
from compiler.synthesis.wedge import WEDGE
from compiler.task.load import load_task
from deca.cli import main
from deca.cmd_compile import landing_warnings

from _two_point import two_point

ROOT = Path(__file__).resolve().parents[1]
FIT = ROOT / "tasks" / "friction_fit_in.yaml"


@pytest.fixture(scope="module")
def fit():
    task = load_task(FIT)
    return task, compile_task(task, grid=(8, 8, 8))


def test_the_entry_landing_speed_is_the_scalar_force_rates(fit):
    """The friction fit's plan ends with the aligned entry onto the bottom (b-9): its
    guaranteed speed is limit / kappa with kappa from the online path's plain-float force
    rate (impact.force_rate_one) for the pin upright moving down, to 1e-9."""
    task, result = fit
    speeds = landing_speeds(result)
    entry = [e for e in speeds["landings"] if e["transition"] == "entry"]
    assert len(entry) == 1 and entry[0]["trajectory"]
    model = result.analysis.model
    e = result.plan.entry
    goal = list(task.goal_pose)
    goal[1 - e.axis], goal[2] = e.cross, e.angle
    _, g = model.segment_gradients(np.array([goal]), which=[model.index["b-9"]])
    kappa = impact.force_rate_one(impact.impedance(task), [tuple(-g[0, 0])], (0.0, 1.0, 0.0),
                                  goal[2])
    want = task.damage_force * impact.IMPACT_SHARE / kappa
    assert entry[0]["speed_p05_mm_s"] == pytest.approx(want, rel=1e-9)
    assert speeds["guaranteed_mm_s"] <= entry[0]["speed_p05_mm_s"]
    assert speeds["policy_guaranteed_mm_s"] <= speeds["guaranteed_mm_s"]


def test_every_landing_is_a_plan_step_that_gains_its_pair(fit):
    task, result = fit
    an, plan = result.analysis, result.plan
    steps = {(tuple(sorted(m)), t): p for m, t, p, _ in plan_steps(an, plan)}
    for e in landing_speeds(result)["landings"]:
        if e["transition"] == "entry":
            continue
        key = (tuple(sorted(e["from"])), e["transition"])
        assert steps[key] == e["pair"]
        assert e["pair"] in plan.target(an.net, e["transition"])
        assert 0 <= e["wedged"] + e["stuck"] <= e["configurations"]


def test_the_touch_speed_above_the_guarantee_is_a_warning_the_force_bound_answers(fit):
    """The friction fit's touch speed (490 mm/s) is above what its entry landing allows
    (about 370 mm/s): with the force bound off deca compile says so, naming the landing and
    the force bound; with it on (the task file's choice) the same numbers give no warning."""
    task, result = fit
    speeds = landing_speeds(result)
    assert speeds["touch_speed_mm_s"] > speeds["guaranteed_mm_s"]
    assert speeds["force_bound"] and landing_warnings(speeds, task) == []
    warn = landing_warnings({**speeds, "force_bound": False}, task)
    assert len(warn) == 1 and "force_bound: true caps" in warn[0] and "null + b-9" in warn[0]
    assert landing_warnings({**speeds, "force_bound": True}, task) == []


def test_a_wedged_landing_is_named_with_no_speed(fit):
    """A landing with wedged configurations: a warning that no speed keeps them safe."""
    task, result = fit
    speeds = landing_speeds(result)
    e = dict(speeds["landings"][-1], wedged=3, configurations=40)
    warn = landing_warnings({**speeds, "landings": [e], "force_bound": True}, task)
    assert len(warn) == 1 and "3 of 40 configurations wedge" in warn[0]
    assert "no speed keeps" in warn[0]


def test_landing_rates_call_the_friction_fits_two_point_wedge(fit):
    """landing_rates, the guarantee's kernel, on the friction fit's {1-e} with c landing on
    the left wall 4.5 mm deep (wedged: Whitney's mu D is 6.35 mm): regime wedge, kappa inf."""
    task, result = fit
    model = result.analysis.model
    q, _ = two_point(model, 4.5)
    imp = impact.impedance(task)
    a = -model.segment_gradients(q[None], which=[model.index["1-e"]])[1][0, 0]
    Minv = impact.inverse_mass(imp, np.array([q[2]]))[0]
    u = np.array([0.0, 1.0, 0.0])
    u = u - Minv @ a * (a @ u) / (a @ Minv @ a)
    kappa, regime, dist, rate = landing_rates(model, frozenset({"1-e"}), "c-7", q[None], u[None])
    assert regime[0] == WEDGE and math.isinf(kappa[0])
    assert abs(dist[0]) < 1e-3 and rate[0] > 0


def test_compile_json_reports_the_landing_speeds(tmp_path, capsys):
    """The inclined slot keeps its force bound off (its header says why), and its compile
    report warns that its touch speed is above the speed its plan guarantees."""
    out = tmp_path / "t.h5"
    assert main(["compile", str(ROOT / "tasks" / "inclined_slot.yaml"), "--grid", "6", "-o",
                 str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    sp = r["landing_speeds"]
    for key in ("landings", "guaranteed_mm_s", "policy_guaranteed_mm_s", "limit_n",
                "damage_force_n", "touch_speed_mm_s", "force_bound"):
        assert key in sp
    assert sp["limit_n"] == pytest.approx(0.5 * sp["damage_force_n"])
    assert any("force_bound: true caps" in w for w in r["warnings"])
    for e in sp["landings"]:
        for key in ("from", "transition", "pair", "trajectory", "configurations", "wedged",
                    "stuck", "speed_p05_mm_s", "speed_median_mm_s", "force_at_touch_p95_n"):
            assert key in e
