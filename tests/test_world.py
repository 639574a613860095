"""The pymunk plant: scripted insertions, contact labels vs geometry, wrench balance,
dt-halving convergence, outcome classification. Seeded; tolerances stated per test."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from compiler.task.load import load_task
from runtime.outcome import Judge, JudgeParams
from runtime.scripts import Segment, insertion_script, run_script, waypoint_script
from runtime.world import World, WorldSettings

TASKS = "tasks/{}.yaml"


@pytest.fixture(scope="module")
def single():
    return load_task(TASKS.format("single_peg"))


@pytest.fixture(scope="module")
def dual():
    return load_task(TASKS.format("dual_peg"))


@pytest.fixture(scope="module")
def runs(single, dual):
    """The scripted insertion of each task at 5 cm/s (low speed), run once."""
    out = {}
    for task in (single, dual):
        w = World(task, seed=0)
        out[task.name] = (w, run_script(w, insertion_script(task, 50.0), judge=Judge(task)))
    return out


@pytest.mark.parametrize("name", ["single_peg", "dual_peg"])
def test_scripted_insertion_succeeds_at_low_speed(runs, name):
    world, run = runs[name]
    task = world.task
    assert run.outcome.success, run.outcome
    assert run.outcome.marking == task.goal_marking
    q = run.outcome.q
    for i in range(3):
        assert abs(q[i] - task.goal_pose[i]) <= task.goal_tolerance[i]
    assert world.peak_force < task.damage_force
    assert world.unlabelled <= 2          # arbiter points that matched no pair label


@pytest.mark.parametrize("name", ["single_peg", "dual_peg"])
def test_sensed_labels_equal_geometric_truth(runs, name):
    """Away from events (truth constant for +-5 ticks = 5 ms), the arbiter labels equal the
    contact model's marking at the same pose; overall agreement >= 97 % of ticks."""
    world, run = runs[name]
    truth, sensed = run.truth, [s.contacts for s in run.sensed]
    n = len(truth)
    for k in range(n):
        window = truth[max(0, k - 5):k + 6]
        if all(m == truth[k] for m in window):
            assert sensed[k] == truth[k], (run.sensed[k].t, sorted(truth[k]), sorted(sensed[k]))
    agree = sum(a == b for a, b in zip(truth, sensed)) / n
    assert agree >= 0.97
    # every state seen is a pair label of the contact model
    labels = set(world.model.labels)
    assert all(m <= labels for m in sensed)


def _settle(world, q0, q_robot, seconds=0.3):
    world.reset(q0)
    world.place_robot(q_robot)       # an offset grip: the wrist preloads the contact
    world.command((0.0, 0.0, 0.0))
    world.step(seconds)
    return world.sense()


def _contact_wrench(world, s):
    """sum_i lambda_i a_i over the sensed labels, (N, N, N mm)."""
    model = world.model
    total = np.zeros(3)
    for lab, f in s.contact_forces.items():
        total += f * model.constraint_matrix(s.q, [lab])[0]
    return total


@pytest.mark.parametrize("state", ["b-5", "flush"])
def test_quasi_static_wrench_balances_contact_forces(single, state):
    """Frictionless copy of the single peg, at rest in contact under a wrist preload:
    wrench + sum lambda_i a_i = 0 to 1 % of |wrench| + 0.01 N (moments / lever).
    'flush' is {1-e, b-6}, a two-point arbiter: it checks the per-point force split. The
    wrist's moment must lie between 15 F and 30 F (F = 1.5 N, corner 1 and b 15 and 30 mm
    below the grip) for both contacts to hold: 5000 N mm/rad * 0.0068 rad = 34 N mm."""
    task = dataclasses.replace(single, friction=0.0)
    world = World(task, seed=0)
    if state == "b-5":
        q0, qr = task.initial_pose, (20.0, 20.5, task.initial_pose[2])
        want = frozenset({"b-5"})
    else:
        q0, qr = (10.0, 36.28, 0.0), (10.3, 36.28, -0.0068)
        want = frozenset({"1-e", "b-6"})
    s = _settle(world, q0, qr)
    assert s.contacts == want == world.truth()
    w = np.array(s.wrench)
    c = _contact_wrench(world, s)
    scale = np.array([1.0, 1.0, 1.0 / task.lever])
    err = np.linalg.norm((w + c) * scale)
    assert err <= 0.01 * np.linalg.norm(w * scale) + 0.01, (w, c)
    assert np.linalg.norm(w[:2]) > 1.0          # a real preload, not a trivial zero


def test_wrench_within_friction_cone_with_friction(single):
    """With the task's friction (mu = 0.2) the normal forces alone leave a residual no larger
    than the friction the contacts can carry: |Fx, Fy residual| <= mu * sum(lambda) + 0.01 N."""
    world = World(single, seed=0)
    s = _settle(world, single.initial_pose, (20.5, 20.5, single.initial_pose[2]))
    assert s.contacts == {"b-5"}
    res = np.array(s.wrench) + _contact_wrench(world, s)
    assert np.hypot(res[0], res[1]) <= single.friction * sum(s.contact_forces.values()) + 0.01


def _metrics(task, dt, segments, q0=None):
    w = World(task, dt=dt, seed=0)
    w.reset(q0)
    run = run_script(w, segments, judge=Judge(task), stop=False)
    return {"cause": run.outcome.cause, "t": run.outcome.t, "q": np.array(run.sensed[-1].q),
            "peak": w.peak_force, "overlap": w.max_overlap,
            "events": [m for k, m in enumerate(run.truth) if k == 0 or m != run.truth[k - 1]]}


@pytest.mark.parametrize("case", ["single_peg 20cm/s", "single_peg 2m/s", "dual_peg impact 2m/s"])
def test_halving_dt_changes_outcome_metrics_little(single, dual, case):
    """dt = 2e-5 s (the default) against 1e-5 s. Tolerances: same outcome and the same
    sequence of true markings; decision time within 1 control tick (1 ms); final pose
    within 0.02 mm and 1e-3 rad; peak force within 10 %; overlap below 0.02 mm at both."""
    if case.startswith("single"):
        speed = 200.0 if case.endswith("20cm/s") else 2000.0
        task, segments, q0 = single, insertion_script(single, speed, settle=0.05), None
    else:  # free flight, then corner a hits surface 10 at 2 m/s, then held pressed
        task = dual
        pts = [(-22.5, -69.0, 30 * math.pi / 180), (-22.5, -63.3, 30 * math.pi / 180)]
        segments = waypoint_script(pts, 2000.0, task.lever) + [Segment(0.05, (0.0, 0.0, 0.0))]
        q0 = (-22.5, -75.0, 30 * math.pi / 180)
        segments = [Segment(6.0 / 2000.0, (0.0, 2000.0, 0.0))] + segments
    dt = WorldSettings().dt
    a, b = _metrics(task, dt, segments, q0), _metrics(task, dt / 2, segments, q0)
    assert a["cause"] == b["cause"]
    assert a["events"] == b["events"]
    assert abs(a["t"] - b["t"]) <= 1e-3 + 1e-9
    assert np.all(np.abs(a["q"][:2] - b["q"][:2]) <= 0.02)
    assert abs(a["q"][2] - b["q"][2]) <= 1e-3
    assert abs(a["peak"] - b["peak"]) <= 0.10 * max(a["peak"], b["peak"])
    assert a["overlap"] < 0.02 and b["overlap"] < 0.02


def test_pushing_into_the_fixture_exceeds_the_damage_limit(single):
    world = World(single, seed=0)
    run = run_script(world, [Segment(1.0, (0.0, 200.0, 0.0))], judge=Judge(single))
    assert run.outcome.cause == "damage"
    assert run.outcome.t < 1.0
    assert world.peak_force > single.damage_force


def test_a_run_that_goes_nowhere_times_out(single):
    world = World(single, seed=0)
    run = run_script(world, [Segment(0.1, (0.0, 0.0, 0.0))], judge=Judge(single))
    assert run.outcome.cause == "timeout"
    assert run.outcome.t == pytest.approx(0.1, abs=1e-3)


def test_slow_push_without_progress_is_a_jam(single):
    """The peg flat on surface 5 ({b-5, c-5}), pushed straight down at 20 mm/s: the wrist
    force builds (100 N/s) and nothing moves -> jam (at 1 N, 0.1 s window) before damage."""
    world = World(single, seed=0)
    world.reset((35.0, 21.28071440, 0.0))
    assert world.truth() == {"b-5", "c-5"}
    judge = Judge(single, params=JudgeParams(jam_force=1.0, jam_window=0.1))
    run = run_script(world, [Segment(2.0, (0.0, 20.0, 0.0))], judge=judge)
    assert run.outcome.cause == "jam", run.outcome


def test_leaving_the_workspace(single):
    world = World(single, seed=0)
    run = run_script(world, [Segment(1.0, (0.0, -100.0, 0.0))], judge=Judge(single))
    assert run.outcome.cause == "left_workspace"


def test_units_and_api(single):
    """Frame b at body.position; forces leave in N; sensed is immutable."""
    world = World(single, seed=0)
    s = world.sense()
    assert s.q == pytest.approx(single.initial_pose, abs=1e-12)
    assert s.q_robot == pytest.approx(single.initial_pose, abs=1e-12)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.t = 1.0
    with pytest.raises(ValueError, match="3 finite"):
        world.command((1.0, float("nan"), 0.0))
    with pytest.raises(ValueError, match="dt"):
        World(single, dt=0.0)
    # a 1 mm wrist offset in free space = stiffness * 1 mm, in N
    world.reset((0.0, 0.0, 0.0))
    world.place_robot((1.0, 0.0, 0.0))
    world.step(world.dt)
    assert world.sense().wrench[0] == pytest.approx(world.wrist.stiffness * 1.0, rel=1e-3)


def test_an_isolated_state_is_a_dead_end(single):
    """Flat on the hole's bottom against the right wall, {b-6, b-9, c-9, d-6}: realizable but
    outside the net (no single-pair transition leaves it) -> dead_end after 20 ms."""
    from compiler.model.analysis import analyse
    an = analyse(single)
    world = World(single, seed=0)
    world.reset((10.0, 61.2807144, 0.0))
    world.place_robot((10.3, 61.5807144, 0.0))
    run = run_script(world, [Segment(0.2, (0.0, 0.0, 0.0))], judge=Judge(single, an))
    assert run.outcome.cause == "dead_end", run.outcome
    assert run.outcome.marking == {"b-6", "b-9", "c-9", "d-6"}
    assert 0.02 <= run.outcome.t < 0.1


def test_private_contact_adapter_matches_pymunk_public_api(dual):
    """runtime/pymunk_contacts.py reads chipmunk's arbiter struct (per-point impulses are
    not public). At every arbiter of a sliding insertion its points must be pymunk's public
    contact points and its impulses must sum to the public total impulse (up to the
    arbiter's swap sign): a pymunk release that changes the struct fails here."""
    from runtime.pymunk_contacts import read_arbiter
    world = World(dual)
    world.reset(dual.initial_pose)
    checked, failures = [], []

    def probe(arbiter, space, data):
        world._post_solve(arbiter, space, data)
        try:                                   # pymunk swallows a callback's exceptions
            check(arbiter)
        except AssertionError as exc:
            failures.append(exc)

    def check(arbiter):
        ka, kb, nx, ny, pts = read_arbiter(arbiter)
        cps = arbiter.contact_point_set
        assert len(pts) == len(cps.points)
        body_a = arbiter.shapes[0].body
        for (r1x, r1y, r2x, r2y, _, _), cp in zip(pts, cps.points):
            # r1/r2 are relative to chipmunk's body a / b centres of gravity, either order
            ends = {(round(cp.point_a.x, 6), round(cp.point_a.y, 6)),
                    (round(cp.point_b.x, 6), round(cp.point_b.y, 6))}
            for body in (body_a, arbiter.shapes[1].body):
                g = body.local_to_world(body.center_of_gravity)
                for rx, ry in ((r1x, r1y), (r2x, r2y)):
                    ends.discard((round(g.x + rx, 6), round(g.y + ry, 6)))
            assert not ends, ends
        sx = sum(nx * jn - ny * jt for *_, jn, jt in pts)
        sy = sum(ny * jn + nx * jt for *_, jn, jt in pts)
        total = arbiter.total_impulse
        scale = 1e-9 * (1.0 + math.hypot(sx, sy))
        assert (math.hypot(sx - total.x, sy - total.y) <= scale
                or math.hypot(sx + total.x, sy + total.y) <= scale), (sx, sy, total)
        checked.append(1)

    world.space.on_collision(1, 2, post_solve=probe)
    world.command((-60.0, 80.0, 0.0))          # toward the goal: lands on the top and slides
    for _ in range(400):
        world.step(1e-3)
    assert not failures, failures[:3]
    assert len(checked) > 1000


def test_servo_ramps_the_robot_at_its_acceleration(single):
    """With servo_accel set, a velocity step reaches the target after v / accel (to one
    substep), the speed rising linearly in between."""
    world = World(single)
    world.servo_accel = 1.0e5                   # mm/s^2
    world.reset(single.initial_pose)
    world.command((200.0, 0.0, 0.0))            # 200 mm/s: 2 ms at 1e5 mm/s^2
    world.step(1e-3)
    assert world.robot_velocity[0] == pytest.approx(100.0, abs=world.dt * 1e5)
    world.step(1.2e-3)
    assert world.robot_velocity == pytest.approx((200.0, 0.0, 0.0))
