"""The table decision in Python floats (issue 14) makes the decisions the numpy one made.

runtime/executor.py's NetController and compiler/tables/interp.py's command_at / cap_at
replaced a formulation on numpy 3-vectors (np.asarray, weights @ u, a Lookup record per
query). That formulation is kept below, verbatim but for names, as the reference: the
observations of recorded insertions (runtime.run.reference_observations) and of the
off-the-map cases are replayed through both, and every Decision must match -- the same
mode and transition, qdot within 1e-12 (the interpolation sums the same weighted corners
in another order), the same events. The rules added since that the controller applies
without a contact model (the goal turn) are in the reference too, written anew.
"""
from __future__ import annotations

import functools
import pickle
from pathlib import Path

import numpy as np
import pytest

from compiler.tables.interp import INTERP, NEAREST, NONE, Table
from runtime.executor import (Decision, NetController, Observation, Plan, TableSource,
                              _decision, table_controller)
from runtime.run import RunConfig, reference_observations
from runtime.stopping import GOAL_TURN
from runtime.tableset import TableSet, stand_in

TOL = 1e-12          # mm/s, rad/s: qdot of the two formulations


# --- the reference: the numpy formulation the float one replaced (runtime/executor.py
# before issue 14), on Table.lookup --------------------------------------------------------

SEAT_TIME = 0.05
SEAT_FLOOR = 10.0


class _RefCommand:
    def __init__(self, u, vmax, mode, clamped=False):
        self.u, self.vmax, self.mode, self.clamped = u, vmax, mode, clamped


class _RefTableSource:
    name = "table"

    def __init__(self, tables):
        self.tables = tables

    def covers(self, marking) -> bool:
        return marking in self.tables.entries

    def command(self, marking, transition, q):
        look = self.tables.entries[marking].table.lookup(q)
        if look.mode == "none":
            return None
        return _RefCommand(look.u, look.vmax, look.mode, look.clamped)

    def cap(self, marking, transition, q, u) -> float:
        look = self.tables.entries[marking].table.lookup(q)
        return float("inf") if look.mode == "none" else look.vmax


class _RefController:
    def __init__(self, plan, source, speed, backoff=0.02, regain=0.05, lead=0.0):
        self.speed, self.lever = float(speed), float(plan.lever)
        self.goal, self.goal_pose = frozenset(plan.goal), tuple(plan.goal_pose)
        self.goal_tolerance = plan.goal_tolerance
        self.events: dict = {}
        self._seating = False
        self._last = np.zeros(3)
        self.plan, self.source = plan, source
        self.backoff, self.regain, self.lead = backoff, regain, float(lead)
        self._backoff_until = -1.0
        self._reverse = np.zeros(3)
        self._backing = False
        self._lost_since = None
        self._kept = np.zeros(3)
        self._touched = False
        self._last_contact = None
        self._acting = None
        self._prev = None                # (q, t) of the last observation
        self._moved = np.zeros(3)        # the part's velocity from the last two

    def _count(self, what):
        self.events[what] = self.events.get(what, 0) + 1

    def _at_goal(self, marking, q):
        if not (self.goal <= marking or (self._seating and marking <= self.goal)):
            self._seating = False
            return None
        q = np.asarray(q, float)
        goal = np.asarray(self.goal_pose, float)
        inside = (self.goal_tolerance is None
                  or np.all(np.abs(goal - q) <= self.goal_tolerance))
        if inside and self.goal <= marking:
            self._count("goal")
            return self._send(np.zeros(3), None, "goal")
        floor = 0.0
        if inside:          # a goal contact lost inside the box: toward the goal pose
            err = goal - q
            floor = min(self.speed, SEAT_FLOOR)
        else:
            half = 0.5 * np.asarray(self.goal_tolerance, float)
            err = np.clip(q, goal - half, goal + half) - q
        self._count("seat")
        self._seating = True
        dist = float(np.linalg.norm(err * np.array([1.0, 1.0, self.lever])))
        if dist <= 1e-9:
            return self._send(np.zeros(3), None, "seat")
        speed = max(min(self.speed, dist / SEAT_TIME), floor)
        return self._send(err / dist * speed, None, "seat")

    def decide(self, obs):
        marking, q = obs.marking, np.asarray(obs.q, float)
        prev, self._prev = self._prev, (q, obs.t)
        self._moved = ((q - prev[0]) / (obs.t - prev[1]) if prev is not None
                       and obs.t > prev[1] else np.zeros(3))
        done = self._at_goal(marking, q)
        if done is not None:
            return done
        self._touched = self._touched or bool(marking)
        mode = None
        if marking and marking not in self.plan.policy:
            span = self._span(self._acting)
            if span is not None and span[0] <= marking <= span[1]:
                self._count("in_progress")
                marking, mode = self._acting, "in_progress"
            else:
                sub = stand_in(marking, self.plan.cost_to_go)
                if sub is not None:
                    self._count("subset_state")
                    marking, mode = sub, "subset"
        if not marking and self._touched and self._last_contact is not None:
            self._count("lost_contact")
            marking, mode = self._last_contact, "regain"
        tname = self.plan.policy.get(marking)
        if tname is None or not self.source.covers(marking):
            return self._regain(obs.t) if not marking else self._back_off(obs.t, "unknown_state")
        if marking and mode != "regain":
            self._last_contact = marking
            self._acting = marking
            target = self.plan.targets.get(tname, frozenset())
            if target < marking and target in self.plan.policy:
                self._last_contact = target
        cmd = self.source.command(marking, tname, q)
        if self.lead > 0.0 and cmd is not None:
            vmax = self.source.cap(marking, tname, q + self._last * self.lead, cmd.u)
            if vmax < cmd.vmax:
                cmd = _RefCommand(cmd.u, vmax, cmd.mode, cmd.clamped)
        if cmd is not None and cmd.clamped:
            if not marking and self._touched:
                return self._regain(obs.t)
            self._count("outside_grid")
        if cmd is None or not np.any(cmd.u):
            return self._back_off(obs.t, "no_command")
        if cmd.mode == "nearest":
            self._count("nearest_node")
        return self._send(self._scale(cmd.u, cmd.vmax, tname, not marking), tname,
                          mode or cmd.mode)

    def _span(self, marking):
        # a multi-pair event S -> T under way: the markings between S & T and S | T
        if marking is None or marking not in self.plan.policy:
            return None
        target = self.plan.targets.get(self.plan.policy[marking])
        if target is None or len(marking ^ target) < 2:
            return None
        return marking & target, marking | target

    def _scale(self, u, vmax=np.inf, tname=None, free=False):
        speed = self.speed
        if vmax < speed:
            speed = vmax
            self._count("slowed")
            # the first approach's brake (issue 23, after the numpy rule): before any
            # contact, a part ahead of the capped speed along u lowers it by its excess
            along = float(self._moved @ np.array([u[0], u[1], u[2] * self.lever]))
            if free and along > speed:
                speed = max(2.0 * speed - along, 0.0)
                self._count("approach_brake")
        # the goal turn (issue 23, after the numpy rule): bound for the goal, the part turns
        # at most GOAL_TURN of the goal's angular tolerance during one loop delay
        if (tname is not None and self.plan.targets.get(tname) == self.goal
                and self.goal_tolerance is not None and self.lead > 0.0 and u[2] != 0.0):
            turn_rate = abs(u[2]) / self.lever * speed               # rad/s
            allowed = GOAL_TURN * self.goal_tolerance[2] / self.lead  # rad/s
            if turn_rate > allowed:
                speed *= allowed / turn_rate
                self._count("goal_turn")
        return np.array([u[0], u[1], u[2] / self.lever]) * speed

    def _regain(self, t):
        self._count("lost_contact")
        if self._lost_since is None:
            self._lost_since, self._kept = t, self._last.copy()
        if t - self._lost_since <= self.regain:
            return self._send(self._kept, None, "regain")
        return self._send(np.zeros(3), None, "hold")

    def _back_off(self, t, why):
        self._count(why)
        if not self._backing:
            self._backing = True
            self._reverse = -self._last
            self._backoff_until = t + self.backoff
        if t <= self._backoff_until:
            return self._send(self._reverse, None, "backoff")
        return self._send(np.zeros(3), None, "hold")

    def _send(self, qdot, transition, mode):
        if mode not in ("regain", "hold"):
            self._lost_since = None
        if mode not in ("backoff", "hold"):
            self._backing = False
        self._last = np.asarray(qdot, float)
        return Decision(tuple(float(v) for v in qdot), transition, mode)


# --- helpers ---------------------------------------------------------------------------

def _pair(ts, speed, lead, **kw):
    return (_RefController(Plan.of(ts), _RefTableSource(ts), speed, lead=lead, **kw),
            table_controller(ts, speed, lead=lead, **kw))


def _replay(ts, observations, speed, lead, **kw) -> dict:
    """Both controllers on the same observations: every decision compared; the modes seen."""
    ref, new = _pair(ts, speed, lead, **kw)
    modes: dict = {}
    for k, obs in enumerate(observations):
        a, b = ref.decide(obs), new.decide(obs)
        assert (b.mode, b.transition) == (a.mode, a.transition), (k, obs, a, b)
        assert all(type(v) is float for v in b.qdot), b
        np.testing.assert_allclose(b.qdot, a.qdot, rtol=0, atol=TOL, err_msg=f"decision {k}")
        modes[a.mode] = modes.get(a.mode, 0) + 1
    assert new.events == ref.events
    return modes


@pytest.fixture(scope="module")
def dual(dual_table_8):
    return TableSet.load(dual_table_8)


@pytest.fixture(scope="module")
def single(compiled_table):
    return TableSet.load(compiled_table("single_peg", 8))


# --- recorded insertions -----------------------------------------------------------------

@pytest.mark.parametrize("lead", [0.0, 0.002, 0.0073])
def test_replayed_dual_peg_insertion_decides_as_the_numpy_rule(dual, lead):
    cfg = RunConfig(speed=640.0, angle=float(np.radians(30.0)), seed=0)
    obs = reference_observations(dual, cfg)
    modes = _replay(dual, obs, cfg.speed, lead)
    assert modes.get("interp", 0) > 0 and len(obs) > 50


@pytest.mark.parametrize("speed,angle,seed,error", [(370.0, 20.0, 1, None),
                                                   (1500.0, 45.0, 2, (0.4, -0.3))])
def test_other_recorded_insertions_decide_as_the_numpy_rule(dual, speed, angle, seed, error):
    """Other speeds and poses, and a calibration error (the controller's q is biased)."""
    cfg = RunConfig(speed=speed, angle=float(np.radians(angle)), seed=seed,
                    calibration_error=None if error is None else (*error, 0.0))
    _replay(dual, reference_observations(dual, cfg), speed, 0.002)


def test_off_the_map_cases_decide_as_the_numpy_rule(single, dual):
    """Outside the grid, unknown state (backoff, hold), lost contact (regain, hold), extra
    contacts (subset), goal and seat."""
    for ts in (single, dual):
        goal, tol = np.array(ts.goal_pose), np.array(ts.goal_tolerance)
        some = next(m for m in ts.entries if m)
        lo, hi = ts.entries[some].table.lo, ts.entries[some].table.hi
        mid, beyond = tuple(0.5 * (lo + hi)), tuple(hi + 1.0)
        unknown = frozenset({"zz-1"})
        start = frozenset() if frozenset() in ts.entries else some   # the single peg
        #                                                 starts in contact
        seq = [(start, tuple(ts.entries[start].table.hi + [5.0, 0.0, 0.0]), 0.0),
               (some, mid, 0.01), (some, beyond, 0.02), (some, tuple(lo - 1.0), 0.03),
               (unknown, mid, 0.04), (unknown, mid, 0.05), (unknown, mid, 0.10),
               (some, mid, 0.11), (frozenset(), mid, 0.12),
               (frozenset(), beyond, 0.13), (frozenset(), beyond, 0.20),
               (some | unknown, mid, 0.21),
               (ts.goal, tuple(goal), 0.22),
               (ts.goal, tuple(goal - [0.0, 1.5 * tol[1], 0.0]), 0.23),
               (frozenset(), tuple(goal - [0.0, 1.2 * tol[1], 0.0]), 0.24),
               (ts.goal | {"zz-2"}, tuple(goal + [0.3 * tol[0], 0.0, 0.8 * tol[2]]), 0.25),
               (some, mid, 0.26)]
        obs = [Observation(m, q, t) for m, q, t in seq]
        for lead in (0.0, 0.002):
            modes = _replay(ts, obs, 300.0, lead, backoff=0.02, regain=0.03)
            assert {"goal", "seat", "backoff", "hold", "regain", "subset"} <= set(modes), modes


# --- the table queries -------------------------------------------------------------------

def _queries(table: Table, rng, n=400):
    """Configurations in, near the nodes of, on the faces of and outside the grid."""
    lo, hi, step = table.lo, table.hi, table.step
    m = n // 4
    inside = lo + rng.random((n, 3)) * (hi - lo)
    nodes = lo + rng.integers(0, table.shape, (m, 3)) * step
    faces = inside[:m].copy()
    axis = rng.integers(0, 3, m)
    faces[np.arange(m), axis] = np.where(rng.random(m) < 0.5, lo[axis], hi[axis])
    outside = lo - (hi - lo) + rng.random((m, 3)) * 3 * (hi - lo)
    return np.concatenate([inside, nodes, faces, outside])


def test_command_at_and_cap_at_answer_as_lookup(dual, single):
    rng = np.random.default_rng(14)
    seen = set()
    for ts in (dual, single):
        for e in ts.entries.values():
            t = e.table
            Q = _queries(t, rng)
            for q, p in zip(Q, Q[::-1]):
                look, plook = t.lookup(q), t.lookup(p)
                got = t.command_at(float(q[0]), float(q[1]), float(q[2]),
                                   float(p[0]), float(p[1]), float(p[2]))
                assert t.cap_at(*map(float, p)) == (np.inf if plook.mode == NONE else plook.vmax)
                seen.add(look.mode)
                if look.mode == NONE:
                    assert got is None
                    continue
                ux, uy, ua, vmax, mode, clamped, vp = got
                assert (mode, clamped, vmax) == (look.mode, look.clamped, look.vmax)
                assert vp == (np.inf if plook.mode == NONE else plook.vmax)
                tol = 0.0 if mode == NEAREST else 1e-14
                np.testing.assert_allclose((ux, uy, ua), look.u, rtol=0, atol=tol)
                assert t.command_at(*map(float, q))[:6] == got[:6]
    assert {INTERP, NEAREST} <= seen


def test_a_table_pickles_with_its_queries(single):
    t = next(iter(single.entries.values())).table
    u = pickle.loads(pickle.dumps(t))
    q = tuple(float(v) for v in 0.5 * (t.lo + t.hi))
    assert u.command_at(*q) == t.command_at(*q) and u.cap_at(*q) == t.cap_at(*q)


def test_fast_decision_record_is_a_decision():
    d = _decision((1.0, -2.0, 0.5), "t3", "interp")
    assert type(d) is Decision and d == Decision((1.0, -2.0, 0.5), "t3", "interp")
    assert hash(d) == hash(Decision((1.0, -2.0, 0.5), "t3", "interp"))
    with pytest.raises(AttributeError):
        d.mode = "x"


def test_the_online_source_path_keeps_its_command_protocol(dual):
    """A source without fields (the online one) is asked command() and cap() as before."""
    class Recorder(TableSource):
        field = None                       # no fields: NetController wraps the protocol

        def __init__(self, tables):
            super().__init__(tables)
            self.calls = []

        def command(self, marking, transition, q):
            self.calls.append(("command", tuple(q)))
            return super().command(marking, transition, q)

        def cap(self, marking, transition, q, u):
            self.calls.append(("cap", tuple(q)))
            return super().cap(marking, transition, q, u)

    cfg = RunConfig(speed=640.0, angle=float(np.radians(30.0)), seed=0)
    obs = reference_observations(dual, cfg)
    rec = Recorder(dual)
    wrapped = NetController(Plan.of(dual), rec, cfg.speed, lead=0.002)
    ref = _RefController(Plan.of(dual), _RefTableSource(dual), cfg.speed, lead=0.002)
    for o in obs:
        a, b = ref.decide(o), wrapped.decide(o)
        assert (a.mode, a.transition) == (b.mode, b.transition)
        np.testing.assert_allclose(b.qdot, a.qdot, rtol=0, atol=TOL)
    assert {c for c, _ in rec.calls} == {"command", "cap"}


# --- the compile side: one solve per distinct projected configuration --------------------

def test_distinct_configurations_give_the_arrays_of_every_node(monkeypatch):
    """compiler/tables/grid.py solves each distinct projected q of a block once: the same
    arrays, bit for bit, as solving every node."""
    import compiler.compile as C
    from compiler.model.analysis import analyse
    from compiler.plan.planner import plan as make_plan
    from compiler.tables.grid import compute_block
    from compiler.task.load import load_task

    task = load_task(Path(__file__).resolve().parents[1] / "tasks" / "single_peg.yaml")
    an = analyse(task)
    units = C._table_units(an, make_plan(an), (6, 6, 6))
    fewer = [C.table_unit(u) for u in units]
    monkeypatch.setattr(C, "compute_block", functools.partial(compute_block, distinct=False))
    every = [C.table_unit(u) for u in units]
    assert len(every) == len(units) > 3
    for a, b in zip(every, fewer):
        assert a.rows == b.rows
        for k, v in a.arrays.items():
            w = b.arrays[k]
            assert v.dtype == w.dtype and v.shape == w.shape and np.array_equal(v, w), k
