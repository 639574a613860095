"""deca run TABLE --speed 150cm/s: one simulated insertion with a controller and a monitor.

JSON shape (times in s, forces in N, q in the task file's units):
  {"task": str, "table": str, "controller": str, "monitor": str, "noise_n": N, "seed": int,
   "speed": "150cm/s", "speed_mm_s": float, "angle": str | null, "offset": [dx, dy] | null,
   "calibration_error": [dx, dy, dalpha] (the run's, task units; zeros: none),
   "calibration_estimate": [dx, dy, dalpha] | null (the localiser's at the end; null: none),
   "calibration_box": [dx, dy, dalpha] (half-widths the localiser assumed),
   "start_lift_mm": mm the start was moved back along the approach axis,
   "robot": {"servo_rate_hz", "latency_s" (interface delay), "accel_m_s2"},
   "cpu_scale": float, "latency_s": float | null (fixed compute time per decision),
   "latency_mode": "fixed" | "replayed" | "measured",
   "latency_profile": {controller: {"n", "median", "p99", "max", "samples_us": [...], "states": [...]}},
                      the decision-time profile replayed (us); pass the report to
                      --latency-profile to replay it exactly; {} with --latency
   "success": bool, "cause": str, "detail": str, "time_s": float, "peak_force_n": float,
   "q0": [x, y, alpha],
   "trace": [{"t": s, "marking": [pair, ...]}, ...],       recognised contact-state changes
   "true_trace": [{"t": s, "marking": [...]}, ...],         true contact-state changes
   "trajectory": [[pair, ...], ...],                        the optimal event trajectory
   "decisions": int,
   "latency_us": {"median", "p99", "max"},  per decision, compute time as applied (us)
   "compute_us": {"median", "p99", "max"},  per decision, wall time in this run (us)
   "events": {name: count}, "unwanted": int, "recoveries": int,
   "faults": {"dropout": P, "delay_s": s, "misread": P, "q_noise_mm": mm,
              "counts": {"dropout": int, "delay": int, "misread": int, "q_noise": int}},
                      sensor faults (runtime/faults.py) and how often each happened;
                      counts are ticks (one per decision), all 0 without faults
   "plot": str | null, "gif": str | null}
A marking is a list of pair labels in place order; [] is no contact.

Exit status: 0 the insertion succeeded, 1 it failed (the outcome is printed as usual),
2 bad input (one line on stderr, before any work).
"""
from __future__ import annotations

import sys

from compiler.errors import DecaError
from compiler.task.records import marking_label, marking_list

from .cli import emit_json
from .outputs import FIGURE, check_output
from .values import (angle_arg, calibration_args, check_positive, length_arg,  # noqa: F401
                     offset_arg, pose_arg, probability_arg, speed_arg, time_arg)

HELP = "simulate one insertion with the table-driven or an online controller"
CONTROLLERS = ("table", "table-c", "online", "online-exact", "online-daqp", "compliance",
               "spiral")
MONITORS = ("contact", "wrench")
EXIT_FAILED = 1       # exit status of a run whose insertion failed (0: success, 2: bad input)


def add_arguments(p):
    p.add_argument("table", help="table file from `deca compile` (.h5)")
    p.add_argument("--controller", choices=CONTROLLERS, default="table",
                   help="table: the compiled tables; online: cvxpy + Clarabel at every "
                   "decision (the paper's way); online-exact: the exact solver at every "
                   "decision; online-daqp: the DAQP embedded QP solver at every decision; "
                   "compliance: an accommodation law on the wrist wrench, no net; "
                   "spiral: a guarded approach, a spiral search pressing on the surface and "
                   "a compliant insertion, no net (default: %(default)s)")
    p.add_argument("--speed", required=True,
                   help="commanded speed with a unit, e.g. 37cm/s, 1.5m/s")
    p.add_argument("--angle", help="initial relative angle with a unit, e.g. 30deg "
                   "(default: drawn from the task's initial uncertainty with --seed)")
    p.add_argument("--offset", metavar="DX,DY",
                   help="initial position error added to the task's initial pose, in the "
                   "task file's length unit (e.g. cm for the dual peg), or with a unit on "
                   "each value (0.5mm,-1mm); write --offset=-1,0 when DX is negative (default: drawn with "
                   "--seed)")
    p.add_argument("--calibration-error", metavar="DX,DY,DA",
                   help="where the fixture really is against where the robot believes it "
                   "is: translation in the task file's length unit and rotation (about frame "
                   "a's origin) in its angle unit, or each with a unit (2mm,-1mm,0.5deg); "
                   "write --calibration-error=-2mm,0,0 when DX is negative (default: none)")
    p.add_argument("--position-error", metavar="DX,DY",
                   help="the same as --calibration-error DX,DY,0 (the paper's Fig. 15)")
    p.add_argument("--calibration-box", metavar="DX,DY,DA",
                   help="the half-widths the net controllers' localiser assumes, units as "
                   "--calibration-error (default: the task's `calibration`)")
    add_start_lift(p)
    p.add_argument("--seed", type=int, default=0,
                   help="seeds the initial error, sensor noise and sensor faults (default: "
                   "%(default)s)")
    p.add_argument("--monitor", choices=MONITORS, default="contact",
                   help="contact: contacts read from the simulation; wrench: recognised from "
                   "the wrist wrench at --rate (default: %(default)s)")
    p.add_argument("--noise", type=float, default=0.0, metavar="N",
                   help="wrench sensor noise, N std (wrench monitor; default 0)")
    add_loop_arguments(p)
    p.add_argument("--t-max", type=float, metavar="S",
                   help="simulated time budget in s (default: 1 s + 600 mm / speed)")
    p.add_argument("--dropout", metavar="P", default="0",
                   help="sensor fault: probability that a tick's sample is lost and the "
                   "previous one is used again (default 0)")
    p.add_argument("--sensor-delay", metavar="S", default="0",
                   help="sensor fault: constant extra age of every sample, in s or with a "
                   "unit (0.005, 5ms; default 0)")
    p.add_argument("--misread", metavar="P", default="0",
                   help="sensor fault: probability that the monitor's marking is replaced by "
                   "another known marking for one tick (default 0)")
    p.add_argument("--q-noise", metavar="L", default="0",
                   help="sensor fault: std of Gaussian noise on the sensed x and y (the angle: "
                   "L / lever), in the task file's length unit or with a unit (0.5mm; "
                   "default 0)")
    p.add_argument("--plot", metavar="FILE", help="write the force profile (.png, .svg, .pdf)")
    p.add_argument("--gif", metavar="FILE", help="write an animation of the insertion (.gif)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def add_start_lift(p):
    p.add_argument("--start-lift", metavar="L", default="0",
                   help="move the start back along the approach axis, away from the goal, "
                   "in the task file's length unit or with a unit (5mm): where a calibration "
                   "error larger than the start's clearance would put it inside the fixture "
                   "(default 0)")


def add_loop_arguments(p):
    """The control loop's timing: decision time, robot interface and servo (run, compare)."""
    p.add_argument("--cpu-scale", type=float, default=1.0, metavar="X",
                   help="multiply every decision time by X (slower controller hardware; "
                   "default 1)")
    p.add_argument("--latency", metavar="S",
                   help="fixed compute time per decision, in s or with a unit (3.3ms, 20us), "
                   "instead of the controller's measured profile")
    p.add_argument("--latency-profile", metavar="REPORT",
                   help="replay the decision-time profile of an earlier `deca run` or "
                   "`deca compare --json` report (default: measure it now, on the "
                   "observations of a reference insertion)")
    p.add_argument("--robot-latency", metavar="S", default="0.002",
                   help="robot interface delay from a sent command to the servo, in s or "
                   "with a unit (default 0.002: one cycle of a 500 Hz streaming interface)")
    p.add_argument("--servo-rate", type=float, default=1000.0, metavar="HZ",
                   help="rate at which the robot's velocity servo takes the latest "
                   "command (default 1000)")
    p.add_argument("--robot-accel", type=float, default=200.0, metavar="M_S2",
                   help="robot acceleration limit in m/s^2 of ||(x'', y'', l a'')|| "
                   "(default 200)")


def load(table):
    """The table set and its task (TableError, a DecaError, passes through)."""
    from runtime.tableset import TableSet
    tables = TableSet.load(table)
    task = tables.file.task()
    if not tables.file.plan.get("policy") or not tables.file.plan.get("trajectory"):
        raise DecaError(f"{table}: its plan is empty (no trajectory from the initial state "
                        f"to the goal, no policy): nothing to run; deca compile now refuses "
                        f"such a task")
    return tables, task


def place_order(tables) -> list:
    return tables.file.net.pairs


def robot_args(args):
    """RobotConfig from --robot-latency, --servo-rate, --robot-accel."""
    from runtime.robot import RobotConfig
    check_positive(args.servo_rate, "--servo-rate")
    check_positive(args.robot_accel, "--robot-accel")
    return RobotConfig(servo_rate=args.servo_rate, accel=args.robot_accel * 1e3,
                       latency=time_arg(args.robot_latency, "--robot-latency"))


def latency_args(args):
    """(fixed s | None, {controller: LatencyProfile} | None) from --latency and
    --latency-profile (not both)."""
    fixed = time_arg(args.latency, "--latency") if args.latency is not None else None
    if fixed is not None and args.latency_profile:
        raise DecaError("--latency and --latency-profile: give one of them")
    profiles = None
    if args.latency_profile:
        from runtime.latency import load_profiles
        try:
            profiles = load_profiles(args.latency_profile)
        except ValueError as exc:
            raise DecaError(f"--latency-profile {exc}") from None
    return fixed, profiles


def profiles_for(tables, names, cfg, given, quiet):
    """The decision-time profile of each controller: from the report given, else measured
    now (runtime/run.py measure_profiles)."""
    if given is not None:
        missing = [n for n in names if n not in given]
        if missing:
            raise DecaError(f"--latency-profile has no profile for {', '.join(missing)} "
                            f"(it has {', '.join(sorted(given))})")
        return {n: given[n] for n in names}
    from runtime.run import measure_profiles
    if not quiet:
        print(f"measuring decision times of {', '.join(names)} ...", file=sys.stderr)
    return measure_profiles(tables, names, cfg)


def run(args) -> int:
    speed = speed_arg(args.speed)
    angle = angle_arg(args.angle) if args.angle is not None else None
    check_positive(args.cpu_scale, "--cpu-scale")
    check_positive(args.t_max, "--t-max")
    check_positive(args.noise, "--noise", allow_zero=True)
    if args.plot:
        check_output(args.plot, FIGURE, "--plot", make_parents=True)       # before any work (deca/outputs.py)
    if args.gif:
        check_output(args.gif, (".gif",), "--gif", make_parents=True)
    dropout = probability_arg(args.dropout, "--dropout")
    misread = probability_arg(args.misread, "--misread")
    sensor_delay = time_arg(args.sensor_delay, "--sensor-delay")
    robot = robot_args(args)
    fixed, given = latency_args(args)
    tables, task = load(args.table)
    from runtime.robot import slower_than_compiled
    reaction_warning = slower_than_compiled(robot, task)
    if reaction_warning:
        print(f"warning: {reaction_warning}", file=sys.stderr)
    q_noise = length_arg(args.q_noise, task, "--q-noise")
    offset = offset_arg(args.offset, task) if args.offset is not None else None
    error = calibration_args(args, task)
    box = (pose_arg(args.calibration_box, task, "--calibration-box", non_negative=True)
           if args.calibration_box is not None else None)

    import dataclasses

    from runtime.faults import SensorFaults
    from runtime.run import LatencyConfig, MonitorConfig, RunConfig, run_insertion
    faults = SensorFaults(dropout=dropout, delay=sensor_delay, misread=misread,
                          q_noise=q_noise)
    cfg = RunConfig(controller=args.controller, speed=speed, angle=angle, offset=offset,
                    calibration_error=error, calibration_box=box, seed=args.seed,
                    start_lift=length_arg(args.start_lift, task, "--start-lift"),
                    monitor=MonitorConfig(kind=args.monitor, noise=args.noise),
                    robot=robot, latency=LatencyConfig(fixed=fixed, cpu_scale=args.cpu_scale),
                    t_max=args.t_max, record=True, faults=faults if faults.active else None)
    try:
        profiles = ({} if fixed is not None else
                    profiles_for(tables, [args.controller], cfg, given, args.json))
        if profiles:
            prof = profiles[args.controller]
            cfg = dataclasses.replace(cfg, latency=dataclasses.replace(
                cfg.latency, profile=prof.samples_us, profile_states=prof.states or None))
        result = run_insertion(tables, cfg)
    except ValueError as exc:          # e.g. the initial pose overlaps the fixture
        raise DecaError(str(exc)) from None
    order = place_order(tables)
    report = run_report(result, task, tables, cfg, args, order, profiles)
    if args.plot:
        from runtime.figures import force_profile
        force_profile(result, task, args.plot, trajectory=tables.trajectory, order=order)
    if args.gif:
        from runtime.figures import animation
        animation(result, task, args.gif, order=order)
    if args.json:
        emit_json(report)
    else:
        _print_text(report, task, order)
    return 0 if report["success"] else EXIT_FAILED


def _trace(trace, order):
    return [{"t": round(float(t), 6), "marking": marking_list(m, order)} for t, m in trace]


def run_report(result, task, tables, cfg, args, order, profiles) -> dict:
    from runtime.robot import slower_than_compiled
    from runtime.run import latency_summary
    return {
        "task": task.name, "table": str(args.table), "controller": cfg.controller,
        "monitor": cfg.monitor.kind, "noise_n": cfg.monitor.noise, "seed": cfg.seed,
        "speed": args.speed.strip(), "speed_mm_s": cfg.speed,
        "angle": args.angle, "offset": (list(task.units.q_from_internal((*cfg.offset, 0.0))[:2])
                                        if cfg.offset is not None else None),
        "calibration_error": task.q_out(result.calibration_error),
        "calibration_estimate": (task.q_out(result.estimate) if result.estimate is not None
                                 else None),
        "calibration_box": task.q_out(cfg.calibration_box if cfg.calibration_box is not None
                                      else task.calibration),
        "start_lift_mm": cfg.start_lift,
        "robot": {"servo_rate_hz": cfg.robot.servo_rate, "latency_s": cfg.robot.latency,
                  "accel_m_s2": cfg.robot.accel * 1e-3},
        "reaction_warning": slower_than_compiled(cfg.robot, task),
        "cpu_scale": cfg.latency.cpu_scale, "latency_s": cfg.latency.fixed,
        "latency_mode": result.latency_mode,
        "latency_profile": {k: p.to_json() for k, p in profiles.items()},
        "success": bool(result.success), "cause": result.cause, "detail": result.detail,
        "time_s": float(result.time_s), "peak_force_n": float(result.peak_force_n),
        "q0": task.q_out(result.q0),
        "trace": _trace(result.trace, order), "true_trace": _trace(result.true_trace, order),
        "trajectory": [marking_list(m, order) for m in tables.trajectory],
        "decisions": len(result.latency_s),
        "latency_us": latency_summary(result.latency_s),
        "compute_us": latency_summary(result.compute_s),
        "events": {k: int(v) for k, v in result.events.items()},
        "unwanted": int(result.unwanted), "recoveries": int(result.recoveries),
        "faults": _faults(cfg, result),
        "plot": args.plot, "gif": args.gif,
    }


def _faults(cfg, result) -> dict:
    from runtime.faults import FAULTS, SensorFaults
    f = cfg.faults or SensorFaults()
    return {"dropout": f.dropout, "delay_s": f.delay, "misread": f.misread,
            "q_noise_mm": f.q_noise,
            "counts": {k: int(result.events.get(f"fault_{k}", 0)) for k in FAULTS}}


def _us(d):
    return ("-" if d["median"] is None else
            f"median {d['median']:.1f} us, p99 {d['p99']:.1f} us, max {d['max']:.1f} us")


def _print_text(r, task, order=None) -> None:
    u = task.units
    q0 = ", ".join(f"{v:.3f}" for v in r["q0"])
    print(f"{r['task']}: {r['controller']} controller, {r['monitor']} monitor, "
          f"{r['speed']}, seed {r['seed']}, start q0 = ({q0}) [{u.length}, {u.length}, {u.angle}]")
    verdict = "SUCCESS" if r["success"] else f"FAILED ({r['cause']})"
    print(f"outcome: {verdict} at {r['time_s'] * 1e3:.1f} ms: {r['detail']}")
    print(f"peak contact force: {r['peak_force_n']:.1f} N")
    if any(r["calibration_error"]) or r["calibration_estimate"] is not None:
        est = r["calibration_estimate"]
        print(f"calibration error ({u.length}, {u.length}, {u.angle}): "
              f"{', '.join(f'{v:.3f}' for v in r['calibration_error'])}; estimated "
              + ("(no localiser)" if est is None else ", ".join(f"{v:.3f}" for v in est)))
    names = {tuple(m): k for k, m in enumerate(r["trajectory"])}
    print("recognised contact states:")
    for e in r["trace"]:
        k = names.get(tuple(e["marking"]))
        tag = f"state {k}" if k is not None else "off-plan"
        print(f"  {e['t'] * 1e3:8.1f} ms  {marking_label(frozenset(e['marking']), order):<28} {tag}")
    true = " -> ".join(marking_label(frozenset(e["marking"]), order) for e in r["true_trace"])
    print(f"true states: {true}")
    rb = r["robot"]
    print(f"decisions: {r['decisions']}; decision time applied ({r['latency_mode']}) "
          f"{_us(r['latency_us'])}; wall time in this run {_us(r['compute_us'])} "
          f"(cpu-scale {r['cpu_scale']:g}); robot: {rb['servo_rate_hz']:g} Hz servo, "
          f"{rb['latency_s'] * 1e3:g} ms interface delay, {rb['accel_m_s2']:g} m/s^2")
    ev = ", ".join(f"{k} {v}" for k, v in sorted(r["events"].items())) or "none"
    print(f"events: {ev}; unwanted transitions {r['unwanted']}, recoveries {r['recoveries']}")
    f = r["faults"]
    if any(f[k] for k in ("dropout", "delay_s", "misread", "q_noise_mm")):
        print(f"sensor faults: dropout {f['dropout']:g} ({f['counts']['dropout']} ticks), "
              f"delay {f['delay_s'] * 1e3:g} ms ({f['counts']['delay']}), misread "
              f"{f['misread']:g} ({f['counts']['misread']}), q noise {f['q_noise_mm']:g} mm "
              f"({f['counts']['q_noise']})")
    for key in ("plot", "gif"):
        if r[key]:
            print(f"wrote {r[key]}")
