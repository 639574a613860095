"""Every task in tasks/ (the gallery of issue 13): compiled at a small grid, its goal reachable
with a plan that ends there, and one table-driven insertion that succeeds below the task's
damage limit.

A task that does not insert at this grid is marked xfail(strict=True) with the diagnosis,
so that it shows up (and turns into a failure the day it starts to insert)."""
from __future__ import annotations

from pathlib import Path

import pytest

from compiler.model.contact import ContactModel
from compiler.plan.entry import ENTRY
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

TASKS = Path(__file__).resolve().parents[1] / "tasks"
GRID = 10                    # n^3 for every task: the whole file in about 2 min on 2 cores
SPEED = 370.0                # mm/s (37 cm/s), the README's middle speed
TABLE_LATENCY = 2e-5         # s: fixed, as tests/test_insertion.py (reproducible)

# name -> reason, for the tasks that do not insert at GRID^3 (pytest.mark.xfail, strict)
XFAIL: dict = {}
# name -> mm/s where a task is inserted slower than SPEED (none since the aligned entry:
# the tight peg wedged above about 20 cm/s along its contact route)
SPEEDS: dict = {}
# name -> n where a task needs a finer grid than GRID: the T-part's stem rocks against the
# slot's wall until the time is up at 10^3 (its file's grid is 16 x 32 x 16); at 16^3 seed 0
# inserts. (The tight peg needed 24^3 and the chamfered peg 12^3 along their contact
# routes; both take the aligned entry now, which no grid limits.)
GRIDS = {"t_slot": 16}


def _names():
    return sorted(p.stem for p in TASKS.glob("*.yaml"))


def _params():
    out = []
    for name in _names():
        marks = ([pytest.mark.xfail(strict=True, reason=XFAIL[name])] if name in XFAIL else [])
        out.append(pytest.param(name, marks=marks, id=name))
    return out


def test_the_gallery_has_the_bundled_tasks():
    assert {"single_peg", "dual_peg", "corner_block", "tight_peg", "chamfered_peg",
            "l_bracket"} <= set(_names())


@pytest.fixture(scope="module")
def tables(compiled_table):
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = TableSet.load(compiled_table(name, GRIDS.get(name, GRID)))
        return cache[name]
    return get


@pytest.mark.parametrize("name", _names())
def test_goal_reachable_and_planned(tables, name):
    """The compiled plan: a path of the compiled net's transitions from the initial
    marking to the goal (deca compile refuses an unreachable goal; this checks what it
    wrote). From the table file alone: the state search runs once, in the insertion."""
    ts = tables(name)
    net = ts.file.net.petri()
    traj = ts.trajectory
    assert traj, "no planned trajectory"
    assert traj[0] == ContactModel(ts.task).marking_at(ts.task.initial_pose)
    assert traj[-1] == ts.task.goal_marking == ts.goal
    assert ts.task.goal_marking in set(map(frozenset, net.markings))
    steps = {(frozenset(t.source), frozenset(t.target)) for t in net.transitions}
    if ts.entry is not None:          # the aligned entry: a move from no contact, no table
        steps.add((frozenset(), ts.targets[ENTRY]))
    assert all((a, b) in steps for a, b in zip(traj, traj[1:])), "a step is not a transition"


@pytest.mark.parametrize("name", _params())
def test_one_insertion_succeeds(tables, name):
    ts = tables(name)
    r = run_insertion(ts, RunConfig(speed=SPEEDS.get(name, SPEED), seed=0, record=False,
                                    latency=LatencyConfig(fixed=TABLE_LATENCY)))
    assert r.success, (r.cause, r.detail, [sorted(m) for _, m in r.trace])
    assert r.peak_force_n < ts.task.damage_force
