"""One insertion: a table file, a controller, a monitor and the pymunk world, with latency.

The loop, per decision (at least one control tick apart):
  sense -> monitor -> policy -> command, timed on the wall clock (or a fixed latency, for
  reproducible tests); the command reaches the robot only after that time multiplied by
  cpu_scale has passed in the simulation, the old command acting meanwhile; the next
  decision starts one tick later or when the computation ends, whichever is later. A
  slow controller therefore acts late and less often, as the paper's did at 75 cm/s.
The robot's command is rate-limited (accel, mm/s^2) so that a velocity step does not
reach the part through the wrist's damper as an impulse.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from compiler.task.load import parse_task

from .executor import OnlineController, TableController
from .faults import FaultySensor, SensorFaults
from .monitor import ContactMonitor, WrenchMonitor
from .outcome import Judge
from .tableset import TableSet
from .world import World


@dataclass(frozen=True)
class RunConfig:
    controller: str = "table"        # table | online | online-exact
    speed: float = 370.0             # mm/s, ||(x', y', l alpha')|| of the command
    angle: float | None = None       # rad: initial alpha (the paper's relative angle)
    offset: tuple | None = None      # (dx, dy) mm added to the initial position
    position_error: tuple | None = None  # (dx, dy) mm added to the q the controller sees:
    #                                   robot-to-fixture calibration error (the paper's
    #                                   position error of Fig. 15); the world is unchanged
    seed: int = 0                    # draws the initial error when angle/offset are not given
    monitor: str = "contact"         # contact | wrench
    noise: float = 0.0               # N, wrench sensor noise (wrench monitor)
    rate: float = 300.0              # Hz, wrench monitor sampling (the paper's 300 Hz)
    tick: float = 1e-3               # s, shortest control period
    cpu_scale: float = 1.0           # multiplies measured compute time (slower hardware)
    latency: float | None = None     # s per decision, fixed (tests); None: measured
    accel: float = 2.0e5             # mm/s^2, robot command rate limit
    t_max: float | None = None       # s; None: 1 s + 600 mm / speed
    record: bool = True              # keep the per-tick trace (for plots)
    faults: SensorFaults | None = None  # sensor faults between the plant and the monitor /
    #                                   controller (runtime/faults.py); the Judge sees the truth


@dataclass
class RunResult:
    success: bool
    cause: str
    time_s: float
    peak_force_n: float
    q0: tuple                        # initial pose (mm, mm, rad)
    trace: list                      # [(t, marking)] recognised contact-state changes
    true_trace: list                 # [(t, marking)] true contact-state changes
    latency_s: list                  # per decision, as applied (s of simulated delay)
    compute_s: list                  # per decision, measured wall time (s)
    events: dict
    unwanted: int                    # changes of state the controller did not ask for
    recoveries: int                  # unwanted changes after which a planned one followed
    detail: str
    samples: dict = field(default_factory=dict)   # t, wrench, q per tick (when recorded)


@functools.lru_cache(maxsize=4)
def _analysis(task_text: str, path: str):
    from compiler.model.analysis import analyse
    return analyse(parse_task(task_text, path))


def compiled_net(tf):
    """The Petri net as compiled into the table file (what both controllers act on)."""
    return tf.net.petri()


def initial_pose(task, model, cfg: RunConfig) -> tuple:
    """The run's starting pose: nominal, with the angle/offset given or drawn (seeded) from
    the initial uncertainty; a part that starts in contact is put back on its contacts."""
    rng = np.random.default_rng(cfg.seed)
    q = np.array(task.initial_pose, float)
    half = np.array(task.initial_uncertainty, float)
    draw = q + half * (2 * rng.random(3) - 1)
    q[:2] = q[:2] + np.asarray(cfg.offset, float) if cfg.offset is not None else draw[:2]
    q[2] = cfg.angle if cfg.angle is not None else draw[2]
    start = model.marking_at(task.initial_pose)
    if start:                        # Newton steps on the initial contacts, in x-y only
        idx = [model.index[p] for p in sorted(start)]
        for _ in range(8):
            ev = model.evaluate(q[None], idx)
            h, a = ev["h"][0], ev["a"][0, :, :2]
            q[:2] -= np.linalg.lstsq(a, h, rcond=None)[0]
    return tuple(float(v) for v in q)


def run_insertion(table_path_or_set, cfg: RunConfig, world: World | None = None) -> RunResult:
    tables = (table_path_or_set if isinstance(table_path_or_set, TableSet)
              else TableSet.load(table_path_or_set))
    tf = tables.file
    task = parse_task(tf.task_text, tf.meta["task_name"] + ".yaml")
    world = world or World(task, seed=cfg.seed)
    model = world.model
    q0 = initial_pose(task, model, cfg)
    if float(model.separation(np.array([q0]))[0]) < -0.01:
        raise ValueError(f"initial pose {task.q_out(q0)} overlaps the fixture")
    world.reset(q0)
    an = _analysis(tf.task_text, task.path)
    net = compiled_net(tf)
    policy = {frozenset(p["from"]): p["transition"] for p in tf.plan["policy"]}
    if cfg.controller == "table":
        ctl = TableController(tables, cfg.speed)
    elif cfg.controller in ("online", "online-exact"):
        null_entry = tables.entries.get(frozenset())
        box = (null_entry.table.lo, null_entry.table.hi) if null_entry else None
        reach = frozenset(an.graph.nodes)
        ctl = OnlineController(task, model, net, policy, cfg.speed,
                               solver="clarabel" if cfg.controller == "online" else "exact",
                               recoverable=reach, null_box=box,
                               pairs=sorted(set().union(*an.space.markings)),
                               costs=tables.cost_to_go)
    else:
        raise ValueError(f"unknown controller '{cfg.controller}' (table, online, online-exact)")
    start = world.truth()
    if cfg.monitor == "contact":
        monitor = ContactMonitor(initial=start)
    elif cfg.monitor == "wrench":
        monitor = WrenchMonitor(model, net, task.friction, task.lever, rate=cfg.rate,
                                noise=cfg.noise, seed=cfg.seed, initial=start,
                                extra_markings=an.space.markings)
    else:
        raise ValueError(f"unknown monitor '{cfg.monitor}' (contact, wrench)")
    judge = Judge(task, an)
    t_max = cfg.t_max if cfg.t_max is not None else 1.0 + 600.0 / cfg.speed

    bias = np.zeros(3) if cfg.position_error is None else np.array([*cfg.position_error, 0.0])

    def believed(q):
        return np.asarray(q, float) + bias

    faults = cfg.faults
    if isinstance(faults, dict):                  # e.g. a RunConfig passed as plain data
        faults = SensorFaults(**faults)
    sensor = None
    if faults is not None and faults.active:
        sensor = FaultySensor(faults, cfg.seed, lever=task.lever,
                              markings=[frozenset(), *map(frozenset, an.space.markings)])

    trace, true_trace = [(0.0, start)], [(0.0, start)]
    latency, compute = [], []
    samples = {"t": [], "wrench": [], "q": [], "marking": [], "truth": []}
    unwanted = recoveries = 0
    expected, pending_recovery = None, False
    cmd = np.zeros(3)
    outcome = None
    s = world.sense()
    while outcome is None:
        # the monitor and the controller see the faulty sample sf (on the controller's own
        # clock, s.t); s stays the truth for the traces and the Judge
        sf = s if sensor is None else sensor.filter_sample(s)
        t0 = time.perf_counter()
        marking = monitor.update(sf)
        if sensor is not None:
            marking = sensor.filter_marking(marking)
        decision = ctl.decide(marking, believed(sf.q), s.t)
        wall = time.perf_counter() - t0
        compute.append(wall)
        delay = cfg.latency if cfg.latency is not None else wall * cfg.cpu_scale
        latency.append(delay)
        if marking != trace[-1][1]:
            if expected is not None and marking != expected:
                unwanted += 1
                pending_recovery = True
            elif pending_recovery and marking == expected:
                recoveries += 1
                pending_recovery = False
            trace.append((s.t, marking))
        expected = ctl.tables.entries[marking].target if (
            isinstance(ctl, TableController) and marking in ctl.tables.entries) else (
            net.by_name[policy[marking]].target if marking in policy else None)
        period = max(cfg.tick, delay)
        if delay >= 0.5 * world.dt:           # the old command acts until the new one lands
            world.step(delay)
        target = np.asarray(decision.qdot, float)
        # rate-limit the robot command (accel in mm/s^2, rotation scaled by the lever)
        w = np.array([1.0, 1.0, task.lever])
        step_max = cfg.accel * max(period - delay, world.dt)
        diff = (target - cmd) * w
        norm = float(np.linalg.norm(diff))
        cmd = target if norm <= step_max else cmd + diff / norm * step_max / w
        world.command(tuple(cmd))
        world.step(max(period - delay, world.dt))
        s = world.sense()
        truth = world.truth()
        if truth != true_trace[-1][1]:
            true_trace.append((s.t, truth))
        if cfg.record:
            samples["t"].append(s.t)
            samples["wrench"].append(s.wrench)
            samples["q"].append(s.q)
            samples["marking"].append(marking)
            samples["truth"].append(truth)
        outcome = judge.update(s, truth)
        if outcome is None and s.t >= t_max:
            outcome = judge.finish(s, truth)
    return RunResult(outcome.success, outcome.cause, outcome.t, world.peak_force, q0, trace,
                     true_trace, latency, compute,
                     {**ctl.events, **(sensor.events() if sensor is not None else {})},
                     unwanted, recoveries,
                     outcome.detail, samples if cfg.record else {})


def latency_summary(values_s) -> dict:
    v = np.asarray(values_s, float) * 1e6
    if not len(v):
        return {"median": None, "p95": None}
    return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95))}


