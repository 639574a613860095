"""The region rule (runtime/executor.py, `in_region`): no command carries the part out of
the compile region, where the tables end. The free-space law: from starts across the whole
initial box and every orientation of the region, the null state's commands followed
exactly keep the part inside the region until its first contact."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from compiler.model.contact import ContactModel
from runtime.executor import Observation
from runtime.run import LatencyConfig, RunConfig, build_controller, run_insertion, setup_of
from runtime.stopping import seat_time
from runtime.tableset import TableSet
from runtime.world import WorldSettings

LEAD = 0.003        # s
DT = 5e-4           # s: the kinematic integration step (a sixth of the loop delay)
TOUCH = WorldSettings().truth_gap   # mm: the separation truth() counts as contact


@pytest.fixture(scope="module")
def t_slot(compiled_table):
    setup = setup_of(TableSet.load(compiled_table("t_slot", 16)))
    cfg = RunConfig(speed=1500.0, calibration_box=(0.0, 0.0, 0.0))
    return setup, lambda: build_controller("table", setup, cfg, LEAD)


def test_a_command_toward_a_face_slows_to_the_distance_over_the_seat_time(t_slot):
    setup, make = t_slot
    ctl = make()
    (xlo, xhi), (ylo, yhi), (alo, ahi) = setup.task.region
    T = seat_time(LEAD)
    for q in ((xhi - 0.5, 0.5 * (ylo + yhi), 0.0), (xhi + 1.0, 0.5 * (ylo + yhi), 0.0)):
        ctl._q = q
        out = ctl._in_region((1500.0, -3.0, 0.0))
        assert out[0] == pytest.approx((xhi - q[0]) / T, rel=1e-12)   # <0 outside: back in
        assert out[1:] == (-3.0, 0.0)                                   # inward: untouched
    ctl._q = (xhi + 100.0, 0.5 * (ylo + yhi), 0.0)     # far out: back, no faster than it came
    assert ctl._in_region((50.0, 0.0, 0.0)) == (-50.0, 0.0, 0.0)
    ctl._q = (0.0, 0.5 * (ylo + yhi), alo + 0.01)
    out = ctl._in_region((0.0, 0.0, -100.0))
    assert out[2] == pytest.approx(-0.01 / T, rel=1e-12)
    ctl._q = (0.0, 0.5 * (ylo + yhi), 0.0)           # slower than distance / T: untouched
    assert ctl._in_region((100.0, -100.0, 0.5)) == (100.0, -100.0, 0.5)
    assert ctl.events["in_region"] == 4


def _null_runs(setup, rule: bool):
    """Starts: the corners and centre of the initial box in x and y, at seven orientations
    across the whole region; q integrated exactly along each null-state command (no
    contact, no lag) until the first contact, 0.3 s at most. Returns (starts, reached a
    contact, left the region)."""
    task = setup.task
    model = ContactModel(task)
    region = np.array(task.region)
    q0, half = np.array(task.initial_pose), np.array(task.initial_uncertainty)
    cfg = RunConfig(speed=1500.0, calibration_box=(0.0, 0.0, 0.0))
    starts = reached = left = 0
    for sx, sy, a in itertools.product((-1, 0, 1), (-1, 0, 1),
                                       np.linspace(region[2, 0], region[2, 1], 7)):
        q = np.array([q0[0] + sx * half[0], q0[1] + sy * half[1], a])
        if model.separation(q[None])[0] <= 0.0:
            continue                                   # starts in contact: not free space
        starts += 1
        ctl = build_controller("table", setup, cfg, LEAD)
        if not rule:
            ctl._region = None
        out = False
        for k in range(int(0.3 / DT)):
            d = ctl.decide(Observation(frozenset(), tuple(q), k * DT))
            q = q + np.array(d.qdot) * DT
            out |= bool(np.any(q < region[:, 0] - 1e-9) or np.any(q > region[:, 1] + 1e-9))
            # within the Judge's contact gap or past it: the first contact (the aligned
            # entry approaches its goal, a pose in contact, proportionally: exactly 0 is
            # only reached in the limit)
            if model.separation(q[None])[0] <= TOUCH:
                reached += 1
                break
        left += out
    return starts, reached, left


@pytest.mark.parametrize("name, n", [("dual_peg", 8), ("t_slot", 16)])
def test_the_null_states_commands_keep_the_part_in_the_region(compiled_table, name, n):
    setup = setup_of(TableSet.load(compiled_table(name, n)))
    starts, reached, left = _null_runs(setup, rule=True)
    assert starts >= 50 and reached == starts and left == 0, (starts, reached, left)
    if name == "dual_peg":
        # without the rule, starts near the orientation range's ends leave it
        # (15 of 63 at 16^3, 150 cm/s)
        assert _null_runs(setup, rule=False)[2] > 0


def test_the_l_bracket_stays_in_its_region_at_150_cm_s(compiled_table):
    """Three of twelve seeded insertions left the region at 150 cm/s without the rule."""
    table = compiled_table("l_bracket", 16)
    for seed in range(6):
        r = run_insertion(table, RunConfig(speed=1500.0, seed=seed, record=False,
                                           latency=LatencyConfig(fixed=2e-5)))
        assert r.cause != "left_workspace", (seed, r.detail)
