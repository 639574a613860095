"""A loaded table file, ready for the executor: policy and interpolating tables by marking.

numpy (and h5py, to read the file) only: no cvxpy, no networkx.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compiler.plan.entry import EntrySpec
from compiler.tables.interp import Table
from compiler.tables.tablefile import TableFile, read_table_file


def stand_in(marking, costs: dict):
    """For a marking outside the policy, the policy marking whose contacts are a proper
    subset of it with the least cost-to-go (ties: more contacts), or None.

    The monitor sees extra contacts the single-pair net has no state for: a wall touched
    inside the clearance while the planned contacts hold ({2-e, 7-h, a-11} on the dual
    peg, where e-to-h equals corner-2-to-corner-7). Acting as in the planned sub-state
    carries on along the plan; backing off and holding would end the run there."""
    subs = [m for m in costs if m and m < marking]
    if not subs:
        return None
    return min(subs, key=lambda m: (costs[m], -len(m), sorted(m)))


@dataclass(frozen=True)
class Entry:
    """What the executor needs for one marking of the policy."""

    marking: frozenset
    transition: str          # the policy's next transition
    target: frozenset        # the marking it leads to
    table: Table             # the velocity field for (marking, transition)
    rows: tuple              # the inequality rows (dicts), rows[0] enabling
    regain: Table            # the cap of a regain move back onto the marking's pairs
    #                          (compiler/tables/regain.py): its cap_at


class TableSet:
    def __init__(self, tf: TableFile):
        self.file = tf
        self.goal = tf.net.goal
        self.initial = tf.net.initial
        self.trajectory = tuple(frozenset(m) for m in tf.plan["trajectory"])
        self.known = frozenset(tf.net.reachable)
        targets = {p["transition"]: frozenset(p["to"]) for p in tf.plan["policy"]}
        self.targets = targets                              # transition name -> marking
        self.policy = {frozenset(p["from"]): p["transition"] for p in tf.plan["policy"]}
        self.entries = {}
        for rec in tf.tables:
            self.entries[rec.marking] = Entry(
                rec.marking, rec.transition, targets.get(rec.transition, frozenset()),
                Table.from_arrays(rec.lo, rec.hi, rec.arrays), tuple(rec.rows),
                _regain_table(rec))
        self.lever = float(tf.meta["lever_mm"])
        self.cost_to_go = {frozenset(p["from"]): float(p["cost_to_go"]) for p in tf.plan["policy"]}
        entry = tf.plan.get("entry")       # the aligned entry from no contact, if planned
        self.entry = None if entry is None else EntrySpec.from_json(entry)
        task = tf.task()                                   # numpy, yaml, pydantic: no solver
        self.task = task                                   # compiler.task.records.Task
        self.goal_pose = tuple(task.goal_pose)             # mm, mm, rad
        self.goal_tolerance = tuple(task.goal_tolerance)

    @classmethod
    def load(cls, path, task_file=None) -> "TableSet":
        return cls(read_table_file(path, task_file=task_file))


def _regain_table(rec) -> Table:
    """A record's regain cap as a Table for its cap_at (no command: u zero, margin 1,
    nothing dropped; compiler/tables/regain.py)."""
    a = rec.arrays
    f = a["regain_feasible"]
    return Table(rec.lo, rec.hi, np.zeros(f.shape + (3,)), np.ones(f.shape), f,
                 np.zeros(f.shape, np.uint32), a["regain_smooth"], a["regain_vmax"])
