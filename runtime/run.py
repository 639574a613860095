"""One insertion: a table file, a controller, a monitor, the robot and the pymunk world.

Time runs in the simulation, with three clocks:
  the controller   a decision starts from the sample at t; it takes its compute time c
                   (fixed, replayed from a latency profile, or measured: runtime/latency.py)
                   and sends its command at t + c; the next decision starts at
                   t + max(tick, c) -- a slow controller decides less often and later;
  the interface    the command reaches the servo robot_latency later (runtime/robot.py);
  the servo        at servo_rate it takes the latest arrived command as its target and
                   the robot's velocity ramps toward it at its acceleration limit in every
                   physics substep, whatever the controller does.
The Judge sees the truth (true pose, true contacts) after every servo cycle.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .calibration import CalibrationFrame
from .compliance import ComplianceController
from .executor import Observation, Plan, TableSource, NetController
from .faults import FaultySensor, SensorFaults
from .latency import DecisionClock, LatencyProfile
from .monitor import ContactMonitor, WrenchMonitor, WrenchMonitorConfig
from .outcome import Judge, JudgeParams
from .robot import RobotConfig, Interface
from .tableset import TableSet
from .world import World

CONTROLLERS = ("table", "table-c", "online", "online-exact", "online-daqp", "compliance",
               "spiral")


@dataclass(frozen=True)
class MonitorConfig:
    kind: str = "contact"             # contact | wrench
    noise: float = 0.0                # N, wrist wrench sensor noise (std per axis; N mm / l
    #                                   for the moment). The compliance controller sees it too.
    rate: float = 300.0               # Hz, wrench monitor sampling (the paper's 300 Hz)


@dataclass(frozen=True)
class LatencyConfig:
    fixed: float | None = None        # s per decision; None: the profile, else measured
    profile: tuple | None = None      # measured decision times (us) to replay by seed
    profile_states: tuple | None = None  # the contact state (latency.state_key) of each
    cpu_scale: float = 1.0            # multiplies the compute time (slower hardware)


@dataclass(frozen=True)
class RunConfig:
    controller: str = "table"        # one of CONTROLLERS
    speed: float = 370.0             # mm/s, ||(x', y', l alpha')|| of the command
    angle: float | None = None       # rad: initial alpha (the paper's relative angle)
    offset: tuple | None = None      # (dx, dy) mm added to the initial position
    calibration_error: tuple | None = None  # (dx mm, dy mm, dalpha rad): the fixture's
    #                                   true pose in the frame the robot believes in
    #                                   (runtime/calibration.py; the paper's position error
    #                                   of Fig. 15); the world is the truth, the controllers
    #                                   and the monitor see the robot's belief
    calibration_box: tuple | None = None  # half-widths (mm, mm, rad) the net controllers'
    #                                   localiser assumes; None: the task's `calibration`
    start_lift: float = 0.0          # mm the start is moved back along the approach axis,
    #                                   away from the goal (a calibration error larger than
    #                                   the start's clearance would start inside the fixture)
    seed: int = 0                    # draws the initial error, noise, faults, latency replay
    tick: float = 1e-3               # s, shortest control period
    predict: bool = True             # net controllers act for q at the command's landing
    t_max: float | None = None       # s; None: 1 s + 600 mm / speed
    record: bool = True              # keep the per-tick trace (for plots)
    monitor: MonitorConfig = MonitorConfig()
    robot: RobotConfig = RobotConfig()
    latency: LatencyConfig = LatencyConfig()
    faults: SensorFaults | None = None  # sensor faults between the plant and the monitor /
    #                                   controller (runtime/faults.py); the Judge sees the truth

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "RunConfig":
        d = dict(d)
        for key, kind in (("monitor", MonitorConfig), ("robot", RobotConfig),
                          ("latency", LatencyConfig), ("faults", SensorFaults)):
            if isinstance(d.get(key), dict):
                d[key] = kind(**d[key])
        lat = d.get("latency")
        if lat is not None and lat.profile is not None:
            d["latency"] = dataclasses.replace(
                lat, profile=tuple(lat.profile),
                profile_states=None if lat.profile_states is None else tuple(lat.profile_states))
        for key in ("offset", "calibration_error", "calibration_box"):
            if d.get(key) is not None:
                d[key] = tuple(d[key])
        return cls(**d)


@dataclass
class RunResult:
    success: bool
    cause: str
    time_s: float
    peak_force_n: float
    q0: tuple                        # initial pose (mm, mm, rad)
    trace: list                      # [(t, marking)] recognised contact-state changes
    true_trace: list                 # [(t, marking)] true contact-state changes
    latency_s: list                  # per decision, compute time as applied (s, simulated)
    compute_s: list                  # per decision, measured wall time (s)
    events: dict
    unwanted: int                    # changes of state the controller did not ask for
    recoveries: int                  # unwanted changes after which a planned one followed
    detail: str
    latency_mode: str = "measured"   # fixed | replayed | measured
    samples: dict = field(default_factory=dict)   # t, wrench, q per tick (when recorded)
    observations: list = field(default_factory=list)  # per decision (when recorded)
    calibration_error: tuple = (0.0, 0.0, 0.0)   # (mm, mm, rad) the run's true error
    estimate: tuple | None = None    # (mm, mm, rad) the localiser's final estimate of it


@dataclass(frozen=True)
class Setup:
    """What every part of a run is built from (the table file, read once)."""

    tables: TableSet
    task: object                     # compiler.task.records.Task
    analysis: object                 # compiler.model.analysis.Analysis
    net: object                      # compiler.model.petri.PetriNet, as compiled


@functools.lru_cache(maxsize=4)
def _analysis(task_text: str, path: str):
    from compiler.model.analysis import analyse
    from compiler.task.load import parse_task
    return analyse(parse_task(task_text, path))


def compiled_net(tf):
    """The Petri net as compiled into the table file (what every net controller acts on)."""
    return tf.net.petri()


def setup_of(tables: TableSet) -> Setup:
    task = tables.task
    return Setup(tables, task, _analysis(task.text, task.path), compiled_net(tables.file))


def initial_pose(task, model, cfg: RunConfig) -> tuple:
    """The run's starting pose: nominal, with the angle/offset given or drawn (seeded) from
    the initial uncertainty; a part that starts in contact is put back on its contacts."""
    rng = np.random.default_rng(cfg.seed)
    q = np.array(task.initial_pose, float)
    half = np.array(task.initial_uncertainty, float)
    draw = q + half * (2 * rng.random(3) - 1)
    q[:2] = q[:2] + np.asarray(cfg.offset, float) if cfg.offset is not None else draw[:2]
    q[2] = cfg.angle if cfg.angle is not None else draw[2]
    if cfg.start_lift:
        axis, away = approach_axis(task)
        q[axis] += away * cfg.start_lift
    # the robot puts the part where it believes the start is: with a calibration error that
    # is elsewhere relative to the true fixture
    q = np.array(CalibrationFrame(cfg.calibration_error).true_pose(q))
    start = model.marking_at(task.initial_pose)
    if start:                        # onto the initial contacts, at the drawn angle: the
        #                              part is set down on its surface (a guarded placement)
        q = model.project(start, q[None])[0]
    return tuple(float(v) for v in q)


def approach_axis(task) -> tuple:
    """(axis, away): the one of x (0), y (1) along which the goal lies farther from the
    initial pose, and the sign that points away from the goal along it."""
    d = np.asarray(task.goal_pose[:2], float) - np.asarray(task.initial_pose[:2], float)
    axis = 0 if abs(d[0]) > abs(d[1]) else 1
    return axis, (-1.0 if d[axis] >= 0 else 1.0)


def loop_delay(cfg: RunConfig, clock: DecisionClock) -> float:
    """s from a sample to its command's effect: compute + interface + half a servo cycle."""
    return clock.expected() + cfg.robot.latency + 0.5 / cfg.robot.servo_rate


def in_flight_commands(cfg: RunConfig) -> int:
    """How many earlier decisions' commands the robot may still be following when a pair
    lands: the interface delay plus the servo's ramp to a new command at full speed."""
    window = cfg.robot.latency + cfg.speed / cfg.robot.accel
    return max(1, math.ceil(window / cfg.tick - 1e-9))


def build_controller(name: str, setup: Setup, cfg: RunConfig, lead: float):
    """The controller `name` for this run (see CONTROLLERS)."""
    tables, task = setup.tables, setup.task
    if name == "compliance":
        return ComplianceController(tables, task, cfg.speed, task.wrist.stiffness,
                                    cfg.tick + lead)
    if name == "spiral":
        from .spiral import SpiralController
        return SpiralController(tables, task, cfg.speed, task.wrist.stiffness, cfg.tick + lead)
    if name == "table-c":
        from export.ffi import c_controller                   # the exported C rule
        return c_controller(setup, cfg.speed, lead if cfg.predict else 0.0,
                            localiser_box(setup, cfg))
    if name == "table":
        source = TableSource(tables)
    elif name.startswith("online"):
        from .online import SOLVERS, OnlineSource
        if name not in SOLVERS:
            raise ValueError(f"unknown controller '{name}' ({', '.join(CONTROLLERS)})")
        an = setup.analysis
        source = OnlineSource(tables, task, an.model, setup.net, SOLVERS[name],
                              pairs=sorted(set().union(*an.space.markings)),
                              recoverable=frozenset(an.graph.nodes), ceiling=cfg.speed,
                              in_flight=in_flight_commands(cfg))
    else:
        raise ValueError(f"unknown controller '{name}' ({', '.join(CONTROLLERS)})")
    cap_pairs = sorted(set().union(*setup.analysis.space.markings))
    return NetController(Plan.of(tables), source, cfg.speed,
                         lead=lead if cfg.predict else 0.0, model=setup.analysis.model,
                         cap_pairs=cap_pairs, localiser=build_localiser(setup, cfg, cap_pairs))


def localiser_box(setup: Setup, cfg: RunConfig) -> tuple:
    """The calibration half-widths (mm, mm, rad) the net controllers' localiser assumes."""
    box = cfg.calibration_box if cfg.calibration_box is not None else setup.task.calibration
    return tuple(float(b) for b in box)


def build_localiser(setup: Setup, cfg: RunConfig, pairs):
    """The net controllers' calibration estimator (runtime/localise.py), None where the
    assumed box is zero (the believed frame is then the fixture's)."""
    box = localiser_box(setup, cfg)
    if not any(float(b) > 0.0 for b in box):
        return None
    from compiler.synthesis.scalar_geometry import geometry                 # numpy-free, no cvxpy
    from .localise import Localiser
    task = setup.task
    return Localiser(geometry(setup.analysis.model), box, pairs, task.lever,
                     fixture=[p.vertices for p in task.fixture.polygons],
                     workpiece=[p.vertices for p in task.workpiece.polygons])


def build_monitor(setup: Setup, cfg: RunConfig, model, start):
    m = cfg.monitor
    if m.kind == "contact":
        return ContactMonitor(initial=start)
    if m.kind == "wrench":
        task, an = setup.task, setup.analysis
        return WrenchMonitor(model, setup.net, WrenchMonitorConfig(
            friction=task.friction, lever=task.lever, rate=m.rate, noise=m.noise,
            seed=cfg.seed), initial=start, extra_markings=an.space.markings)
    raise ValueError(f"unknown monitor '{m.kind}' (contact, wrench)")


def build_sensor(setup: Setup, cfg: RunConfig):
    faults = cfg.faults
    if faults is None or not faults.active:
        return None
    return FaultySensor(faults, cfg.seed, lever=setup.task.lever,
                        markings=[frozenset(), *map(frozenset, setup.analysis.space.markings)])


def run_insertion(table_path_or_set, cfg: RunConfig, world: World | None = None,
                  controller=None) -> RunResult:
    """One insertion. controller: an object with decide(Observation) -> Decision,
    expected(marking) and events, used instead of cfg.controller (tests, benchmarks)."""
    tables = (table_path_or_set if isinstance(table_path_or_set, TableSet)
              else TableSet.load(table_path_or_set))
    cfg.robot.check()
    setup = setup_of(tables)
    task = setup.task
    world = world or World(task, seed=cfg.seed)
    model = world.model
    q0 = initial_pose(task, model, cfg)
    if float(model.separation(np.array([q0]))[0]) < -0.01:
        why = ("" if not CalibrationFrame(cfg.calibration_error).active else
               f" (the calibration error {task.q_out(cfg.calibration_error)} moves the start"
               f" there: lift the start with start_lift, --start-lift)")
        raise ValueError(f"initial pose {task.q_out(q0)} overlaps the fixture{why}")
    world.reset(q0)
    world.servo_accel = cfg.robot.accel
    lat = cfg.latency
    clock = DecisionClock(lat.fixed, None if lat.profile is None else LatencyProfile(
        tuple(lat.profile), tuple(lat.profile_states or ())), lat.cpu_scale, cfg.seed,
        cfg.controller)
    ctl = controller or build_controller(cfg.controller, setup, cfg, loop_delay(cfg, clock))
    start = world.truth()
    monitor = build_monitor(setup, cfg, model, start)
    sensor = build_sensor(setup, cfg)
    t_max = cfg.t_max if cfg.t_max is not None else 1.0 + 600.0 / cfg.speed
    return _Loop(setup, cfg, world, ctl, monitor, sensor, clock, t_max).run(q0, start)


class _Loop:
    """The three clocks of the module docstring, stepped in simulated time."""

    def __init__(self, setup, cfg, world, ctl, monitor, sensor, clock, t_max):
        self.setup, self.cfg, self.world, self.ctl = setup, cfg, world, ctl
        self.monitor, self.sensor, self.clock, self.t_max = monitor, sensor, clock, t_max
        self.judge = Judge(setup.task, setup.analysis,
                           JudgeParams(dead_end=isinstance(ctl, NetController)
                                               or getattr(ctl, "on_net", False)))
        self.interface = Interface(cfg.robot.latency)
        self.frame = CalibrationFrame(cfg.calibration_error)
        self.localiser = getattr(ctl, "localiser", None)
        self.noise = cfg.monitor.noise
        self.rng = np.random.default_rng([int(cfg.seed) & 0xFFFFFFFF, 7])  # wrench noise
        self.noise_w = np.array([1.0, 1.0, setup.task.lever])

    def run(self, q0, start) -> RunResult:
        cfg, world, ctl = self.cfg, self.world, self.ctl
        trace, true_trace = [(0.0, start)], [(0.0, start)]
        latency, compute, observations = [], [], []
        samples = {"t": [], "wrench": [], "q": [], "marking": [], "truth": [], "robot_qdot": [],
                   "contact_force": []}
        unwanted = recoveries = 0
        expected, pending_recovery = None, False
        servo_dt = 1.0 / cfg.robot.servo_rate
        t_decide = t_servo = 0.0
        outcome = None
        s = world.sense()
        while outcome is None:
            if world.t >= t_decide - 1e-12:
                # the monitor and the controller see the faulty sample sf (on the
                # controller's own clock, sf.t); s stays the truth for traces and the Judge
                # and in the robot's frame: off by the calibration error from the world's
                sf = s if self.sensor is None else self.sensor.filter_sample(s)
                sf = self.frame.belief_sample(sf)
                t0 = time.perf_counter()
                marking = self.monitor.update(self._for_monitor(sf))
                if self.sensor is not None:
                    marking = self.sensor.filter_marking(marking)
                wrench = sf.wrench
                if self.noise > 0:
                    wrench = tuple(np.asarray(wrench) + self.rng.normal(0.0, self.noise, 3)
                                   * self.noise_w)
                obs = Observation(marking, tuple(float(v) for v in sf.q), sf.t, sf.qdot,
                                  wrench)
                decision = ctl.decide(obs)
                wall = time.perf_counter() - t0
                delay = self.clock.next(wall, marking)
                compute.append(wall)
                latency.append(delay)
                if cfg.record:
                    observations.append(obs)
                self.interface.send(world.t + delay, self.frame.true_velocity(decision.qdot))
                t_decide = world.t + max(cfg.tick, delay)
                if marking != trace[-1][1]:
                    if expected is not None and marking != expected:
                        unwanted += 1
                        pending_recovery = True
                    elif pending_recovery and marking == expected:
                        recoveries += 1
                        pending_recovery = False
                    trace.append((s.t, marking))
                expected = ctl.expected(marking)
            if world.t >= t_servo - 1e-12:
                target = self.interface.latest_arrived(world.t)
                if target is not None:
                    world.command(target)
                t_servo += servo_dt
            world.step(max(min(t_decide, t_servo) - world.t, world.dt))
            s = world.sense()
            truth = world.truth()
            if truth != true_trace[-1][1]:
                true_trace.append((s.t, truth))
            if cfg.record:
                samples["t"].append(s.t)
                samples["wrench"].append(s.wrench)
                samples["q"].append(s.q)
                samples["marking"].append(trace[-1][1])
                samples["truth"].append(truth)
                samples["robot_qdot"].append(world.robot_velocity)
                samples["contact_force"].append(max(s.contact_forces.values(), default=0.0))
            outcome = self.judge.update(s, truth)
            if outcome is None and s.t >= self.t_max:
                outcome = self.judge.finish(s, truth)
        loc = self.localiser
        events = {**ctl.events, **(loc.events if loc is not None else {}),
                  **(self.sensor.events() if self.sensor is not None else {})}
        err = cfg.calibration_error
        return RunResult(outcome.success, outcome.cause, outcome.t, world.peak_force, q0,
                         trace, true_trace, latency, compute, events, unwanted, recoveries,
                         outcome.detail, self.clock.mode, samples if cfg.record else {},
                         observations,
                         tuple(float(v) for v in err) if err is not None else (0.0, 0.0, 0.0),
                         loc.estimate if loc is not None else None)

    def _for_monitor(self, sf):
        """The sample a pose-using monitor reads: in the fixture's frame as the net
        controller's localiser estimates it, with that estimate's spread (the robot's belief
        as it is, for a controller without one)."""
        loc = self.localiser
        if loc is None or not hasattr(self.monitor, "pose_cov"):
            return sf
        q = loc.correct(sf.q)
        self.monitor.pose_cov = loc.covariance(q)
        return dataclasses.replace(sf, q=q, qdot=loc.to_corrected(sf.qdot),
                                   wrench=loc.to_corrected(sf.wrench))


def latency_summary(values_s) -> dict:
    """{median, p99, max} in microseconds of per-decision times given in seconds."""
    v = np.asarray(values_s, float) * 1e6
    if not len(v):
        return {"median": None, "p99": None, "max": None}
    return {"median": float(np.median(v)), "p99": float(np.percentile(v, 99)),
            "max": float(v.max())}


def reference_observations(tables: TableSet, cfg: RunConfig) -> list:
    """The observations of one insertion by the table controller at zero compute time
    (cfg's speed, pose, seed and monitor): the inputs every controller's decision time is
    measured on."""
    ref = dataclasses.replace(cfg, controller="table", latency=LatencyConfig(fixed=0.0),
                              record=True, faults=None)
    return run_insertion(tables, ref).observations


def measure_profiles(tables: TableSet, names, cfg: RunConfig, repeats: int = 3,
                     observations=None) -> dict:
    """{controller: LatencyProfile}: each controller's `decide` timed on the same recorded
    observations (runtime/latency.py), a fresh controller per name."""
    from .latency import time_decisions
    obs = observations if observations is not None else reference_observations(tables, cfg)
    setup = setup_of(tables)
    out = {}
    for name in names:
        ctl = build_controller(name, setup, cfg, lead=cfg.robot.latency)
        out[name] = time_decisions(ctl, obs, repeats)
    return out
