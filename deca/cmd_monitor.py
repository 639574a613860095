"""deca monitor TASK.yaml --speeds ...: contact-state monitors against ground truth.

Runs the task's scripted insertion (runtime/scripts.py) in the pymunk world at each speed
and scores every monitor tick by tick against the geometric truth (World.truth()).

JSON shape:
  {"task": str, "seed": int, "rate_hz": float, "noise_n": float, "pose_noise_mm": float,
   "inertia": bool, "control_dt_s": float,
   "speeds": [{"speed": "5cm/s", "speed_mm_s": float, "outcome": {...},
               "ticks": int, "true_events": int,
               "monitors": {"contact": {"accuracy", "delay_ms": {"median", "p95"},
                                        "events", "detected"},
                            "wrench": {...}}}, ...]}
delay_ms values are null when no event was detected.
"""
from __future__ import annotations

from compiler.model.analysis import analyse
from compiler.errors import DecaError
from compiler.task.units import parse_speed

from .cli import emit_json, load_task_file

HELP = "measure the contact-state monitors' accuracy and delay on scripted insertions"


def add_arguments(p):
    p.add_argument("task", help="task file (YAML)")
    p.add_argument("--speeds", default="5cm/s,20cm/s,50cm/s",
                   help="comma-separated speeds with units (default: %(default)s)")
    p.add_argument("--noise", type=float, default=0.0, metavar="N_STD",
                   help="wrench sensor noise, N std (moments: N_STD * lever N mm)")
    p.add_argument("--pose-noise", type=float, default=0.0, metavar="MM_STD",
                   help="pose estimate noise, mm std (angle: MM_STD / lever rad)")
    p.add_argument("--rate", type=float, default=300.0, metavar="HZ",
                   help="wrench monitor sample rate (default: %(default)s Hz, the paper's)")
    p.add_argument("--seed", type=int, default=0,
                   help="seeds the wrench and pose noise and the world (default: %(default)s)")
    p.add_argument("--no-inertia", dest="inertia", action="store_false",
                   help="wrench monitor: quasi-static balance only, no inertia compensation")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def evaluate(task, an, speed, noise=0.0, pose_noise=0.0, rate=300.0, seed=0,
             control_dt=1e-3, inertia=True) -> dict:
    """One scripted run at `speed` mm/s with both monitors; their scores."""
    from runtime.monitor import ContactMonitor, WrenchMonitor, WrenchMonitorConfig, recognition_metrics
    from runtime.outcome import Judge
    from runtime.scripts import insertion_script, run_script
    from runtime.world import World

    world = World(task, seed=seed)
    world.reset()
    initial = world.truth()
    monitors = [ContactMonitor(initial),
                WrenchMonitor(an.model, an.net, WrenchMonitorConfig(
                    task.friction, task.lever, rate=rate, noise=noise, pose_noise=pose_noise,
                    seed=seed, inertia=inertia), initial=initial,
                    extra_markings=an.space.markings)]
    seen = {m.name: [] for m in monitors}

    def tick(s, truth):
        for m in monitors:
            seen[m.name].append(m.update(s))

    run = run_script(world, insertion_script(task, speed, settle=0.02), control_dt=control_dt,
                     judge=Judge(task, an), on_tick=tick, stop=False)
    times = [s.t for s in run.sensed]
    return {"outcome": run.outcome.as_dict(task), "ticks": len(times),
            "true_events": sum(1 for a, b in zip(run.truth, run.truth[1:]) if a != b),
            "monitors": {name: recognition_metrics(times, run.truth, rec)
                         for name, rec in seen.items()}}


def run(args) -> int:
    task = load_task_file(args.task)
    speeds = []
    for text in args.speeds.split(","):
        try:
            speeds.append((text.strip(), parse_speed(text.strip())))
        except ValueError as exc:
            raise DecaError(f"--speeds: {exc}") from None
    if args.rate <= 0:
        raise DecaError(f"--rate must be positive, got {args.rate}")
    if args.noise < 0 or args.pose_noise < 0:
        raise DecaError("--noise and --pose-noise must be >= 0")
    from runtime.scripts import WAYPOINTS
    if task.name not in WAYPOINTS:
        raise DecaError(f"{task.path}: no scripted insertion for task '{task.name}' "
                        f"(scripts exist for: {', '.join(sorted(WAYPOINTS))})")
    an = analyse(task)
    rows = []
    for text, v in speeds:
        r = evaluate(task, an, v, args.noise, args.pose_noise, args.rate, args.seed,
                     inertia=args.inertia)
        rows.append({"speed": text, "speed_mm_s": v, **r})
    report = {"task": task.name, "seed": args.seed, "rate_hz": args.rate, "noise_n": args.noise,
              "pose_noise_mm": args.pose_noise, "inertia": args.inertia, "control_dt_s": 1e-3,
              "speeds": rows}
    if args.json:
        emit_json(report)
        return 0
    print(f"task {task.name}: wrench monitor at {args.rate:g} Hz, noise {args.noise:g} N, "
          f"pose noise {args.pose_noise:g} mm, inertia {'on' if args.inertia else 'off'}, "
          f"seed {args.seed}")
    print(f"{'speed':>9} {'outcome':>15} {'events':>6}  {'monitor':8} {'accuracy':>8} "
          f"{'delay med':>9} {'p95 ms':>7} {'detected':>8}")
    for r in rows:
        for k, (name, m) in enumerate(r["monitors"].items()):
            d = m["delay_ms"]
            fmt = lambda x: "-" if x is None else f"{x:.1f}"
            head = (f"{r['speed']:>9} {r['outcome']['cause']:>15} {r['true_events']:>6}" if k == 0
                    else " " * 32)
            print(f"{head}  {name:8} {m['accuracy']:8.3f} {fmt(d['median']):>9} "
                  f"{fmt(d['p95']):>7} {m['detected']:>4}/{m['events']}")
    return 0
