"""Contact-state monitors: static recognition, NNLS (two methods), metrics, deca monitor."""
from __future__ import annotations

import json

import numpy as np
import pytest

from compiler.model.analysis import analyse
from compiler.task.load import load_task
from deca.cli import main
from runtime.monitor import (ContactMonitor, WrenchMonitor, WrenchMonitorConfig, _nnls_numpy, nnls,
                             recognition_metrics)
from runtime.world import World


@pytest.fixture(scope="module")
def an():
    return analyse(load_task("tasks/single_peg.yaml"))


def _pressed(task, q0, q_robot, seconds=0.2):
    w = World(task, seed=0)
    w.reset(q0)
    w.place_robot(q_robot)
    w.step(seconds)
    return w, w.sense()


def _monitor(an, **kw):
    task = an.task
    initial = kw.pop("initial", frozenset())
    extra = kw.pop("extra_markings", ())
    return WrenchMonitor(an.model, an.net, WrenchMonitorConfig(task.friction, task.lever, **kw),
                         initial=initial, extra_markings=extra)


@pytest.mark.parametrize("case", ["free", "b-5", "flush"])
def test_wrench_monitor_recognises_static_states(an, case):
    task = an.task
    a0 = task.initial_pose[2]
    if case == "free":
        q0, qr, want = (20.0, 10.0, a0), (20.0, 10.0, a0), frozenset()
    elif case == "b-5":
        q0, qr, want = task.initial_pose, (20.0, 20.5, a0), frozenset({"b-5"})
    else:
        q0, qr, want = (10.0, 36.28, 0.0), (10.3, 36.28, -0.0068), frozenset({"1-e", "b-6"})
    world, s = _pressed(task, q0, qr)
    assert world.truth() == want
    # start from a neighbouring state, so the answer comes from the wrench, not the prior
    start = frozenset({"1-e"}) if case == "flush" else frozenset()
    m = _monitor(an, initial=start)
    assert m.update(s) == want
    assert ContactMonitor().update(s) == want


def test_wrench_monitor_holds_between_samples_and_is_seeded(an):
    task = an.task
    _, s = _pressed(task, task.initial_pose, (20.0, 20.5, task.initial_pose[2]))
    m = _monitor(an, rate=100.0)
    m.update(s)
    assert m._next == pytest.approx(s.t + 0.01, abs=0.01)
    runs = []
    for _ in range(2):
        mm = _monitor(an, noise=0.5, seed=7)
        runs.append([mm.recognise(np.array(s.wrench) + mm.rng.normal(0, 0.5, 3), np.array(s.q))
                     for _ in range(5)])
    assert runs[0] == runs[1]
    with pytest.raises(ValueError, match="rate"):
        _monitor(an, rate=0.0)


def test_nnls_numpy_matches_scipy():
    """Differential: the numpy active-set NNLS against scipy's, random 3 x k problems;
    residuals agree to 1e-9 (solutions may differ where the minimiser is not unique)."""
    pytest.importorskip("scipy")
    rng = np.random.default_rng(3)
    for _ in range(200):
        k = rng.integers(1, 9)
        G, c = rng.normal(size=(3, k)), rng.normal(size=3)
        x1, r1 = nnls(G, c)
        x2, r2 = _nnls_numpy(G, c)
        assert (x2 >= 0).all()
        assert r2 == pytest.approx(r1, abs=1e-9)


def test_recognition_metrics_by_hand():
    A, B, C = frozenset(), frozenset({"b-5"}), frozenset({"b-5", "1-e"})
    times = [0.001 * k for k in range(8)]
    truth = [A, A, B, B, B, C, C, C]
    rec = [A, A, A, B, B, B, B, B]    # B 1 ms late, C never detected
    m = recognition_metrics(times, truth, rec)
    assert m["accuracy"] == pytest.approx(4 / 8)     # ticks 0, 1, 3, 4
    assert m["events"] == 2 and m["detected"] == 1
    assert m["delay_ms"]["median"] == pytest.approx(1.0)


def test_deca_monitor_json(capsys):
    assert main(["monitor", "tasks/single_peg.yaml", "--speeds", "20cm/s", "--seed", "3",
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["seed"] == 3 and rep["task"] == "single_peg"
    (row,) = rep["speeds"]
    assert row["speed_mm_s"] == pytest.approx(200.0)
    assert row["outcome"]["cause"] == "success"
    for name in ("contact", "wrench"):
        mon = row["monitors"][name]
        assert 0.9 <= mon["accuracy"] <= 1.0
        assert set(mon["delay_ms"]) == {"median", "p95"}


@pytest.mark.parametrize("argv, match", [
    (["--speeds", "20"], "needs a unit"),
    (["--rate", "0"], "rate"),
    (["--noise", "-1"], "noise"),
])
def test_deca_monitor_user_errors(capsys, argv, match):
    assert main(["monitor", "tasks/single_peg.yaml", *argv]) == 2
    assert match in capsys.readouterr().err


def test_inertia_compensation_explains_free_flight_wrench():
    """Dual peg in free space, robot velocity steps (the wrist's damper jerks the part): the
    wrench is large, the estimated contact wrench (momentum balance over each tick minus
    the wrench) stays below 1 % of it + 0.01 N (moments / lever)."""
    task = load_task("tasks/dual_peg.yaml")
    an_ = analyse(task)
    world = World(task, seed=0)
    m = WrenchMonitor(an_.model, an_.net, WrenchMonitorConfig(task.friction, task.lever))
    scale = np.array([1.0, 1.0, 1.0 / task.lever])
    prev, worst, biggest = None, 0.0, 0.0
    for k in range(40):
        world.command((300.0, -200.0, 2.0) if (k // 10) % 2 == 0 else (-300.0, 100.0, -3.0))
        world.step(1e-3)
        s = world.sense()
        assert not s.contacts
        if prev is not None:
            c = m._inertial(s, prev) - np.array(s.wrench)
            worst = max(worst, np.linalg.norm(c * scale))
            biggest = max(biggest, np.linalg.norm(np.array(s.wrench) * scale))
        prev = (s.t, s.qdot)
    assert biggest > 5.0                       # the wrench is not small
    assert worst <= 0.01 * biggest + 0.01, (worst, biggest)


def test_isolated_states_are_candidates_when_given(an):
    """Realizable states outside the net become candidates only when passed as extras; the
    recognised marking under a load is a subset of the truth carrying force (a wrench cannot
    see a touching pair that carries none: the peg flat on the bottom against the wall is
    statically indeterminate)."""
    task = an.task
    world, s = _pressed(task, (10.0, 61.2807144, 0.0), (10.3, 61.5807144, 0.0))
    want = frozenset({"b-6", "b-9", "c-9", "d-6"})
    assert world.truth() == want
    assert want not in _monitor(an)._markings
    m = _monitor(an, extra_markings=an.space.markings)
    assert want in m._markings
    got = m.update(s)
    assert got and got <= want
    assert all(s.contact_forces.get(p, 0.0) > 0.05 for p in got)


def test_a_strong_unexplained_wrench_is_a_contact_not_free_space(an):
    """A pose estimate 0.6 mm off and sure of itself (spread 0.01 mm) puts b-5 out of
    reach of the plausibility test: the pressed peg's ~10 N would read as free space, and
    a guarded move would go on pressing. Free space cannot push: the monitor asks again
    with its geometric tests widened (runtime.monitor.RELAX) and finds the contact. The
    same pose with no force stays free space."""
    task = an.task
    world, s = _pressed(task, task.initial_pose, (20.0, 22.0, task.initial_pose[2]))
    assert world.truth() == frozenset({"b-5"})
    wrong = np.array(s.q) + np.array([0.0, -0.6, 0.0])         # 0.6 mm above the surface
    sure = np.diag([1e-4, 1e-4, 1e-8])
    m = _monitor(an)
    m.pose_cov = sure
    assert np.linalg.norm(s.wrench[:2]) > 4 * m.quiet          # a real push
    assert m.recognise(np.array(s.wrench), wrong) == frozenset({"b-5"})
    m.reset()
    m.pose_cov = sure
    assert m.recognise(np.zeros(3), wrong) == frozenset()
