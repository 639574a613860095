"""Figures of runs: force profiles (the paper's Figs. 11-15), an animation, success vs speed.

matplotlib is imported on demand only (compiler.draw.pyplot sets the Agg backend), so the
runtime itself never needs it.

    force_profile(result, task, path)   contact force with the damage limit, wrist Fx, Fy (N),
                                        Mz (N*length unit) against time (ms), and a state lane
                                        (recognised and true contact states, named rows)
    animation(result, task, path)       a GIF of the part moving in the fixture (<= 150 frames)
    success_vs_speed(report, path)      success rate against speed, one line per controller,
                                        Wilson 95 % intervals, the 90 % line labelled
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from compiler.task.records import marking_label

PAPER_LIMIT_CM_S = 75.0      # §5: the paper's controller was capped here by its computation
MAX_FRAMES = 150


def _plt():
    from compiler.draw import pyplot
    return pyplot()


def state_names(trajectory=()) -> dict:
    """Markings on the optimal trajectory numbered as the paper's states 0, 1, 2, ..."""
    return {frozenset(m): str(k) for k, m in enumerate(trajectory)}


def _label(marking, names, order=None) -> str:
    lab = marking_label(marking, order)          # the one spelling: {a-10, 2-e}, null
    return f"{names[marking]}: {lab}" if marking in names else lab


def _spans(times, markings, t_end):
    """[(t0, t1, marking)] of constant marking from per-tick samples."""
    out = []
    for t, m in zip(times, markings):
        if not out or out[-1][2] != m:
            if out:
                out[-1][1] = t
            out.append([t, t, m])
    if out:
        out[-1][1] = t_end
    return [tuple(s) for s in out]


def _need_samples(result):
    s = result.samples or {}
    if not s.get("t"):
        raise ValueError("the run kept no per-tick samples (run it with record=True)")
    return s


PLANNED = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#17becf", "#bcbd22", "#7f7f7f"]     # one distinct colour per planned state
OFF_PLAN = "#c8c8c8"                             # every other state: one muted colour
LIMIT = "#c0392b"


def force_profile(result, task, path, trajectory=(), order=None, title=None) -> None:
    """Contact force, wrist wrench and the contact state against time.

    Top: the contact force (largest normal force over the contacts, N; samples
    "contact_force" when the run recorded it) with the task's damage limit, the quantity
    `deca run` reports as peak contact force. Then the wrist wrench the monitor senses: Fx, Fy
    (N) and Mz (N times the task's length unit). Bottom: a state lane, one named row per
    contact state: a thick bar while the monitor recognised it (what the controller acted
    on), a thin black line while it truly held. States on the optimal trajectory are numbered
    0, 1, 2, ... as in section 5 and have distinct colours, the rest one muted grey; the
    force panels are shaded with the recognised planned state. Time in ms.
    """
    s = _need_samples(result)
    plt = _plt()
    t_ms = np.asarray(s["t"], float) * 1e3
    w = np.asarray(s["wrench"], float).reshape(-1, 3)
    unit = task.units.length
    names = state_names(trajectory)
    t_end = max(float(t_ms[-1]), result.time_s * 1e3)
    rec, true = _spans(t_ms, s["marking"], t_end), _spans(t_ms, s["truth"], t_end)
    traj = [frozenset(m) for m in trajectory]
    seen = [m for m in traj if any(m == x for *_, x in rec + true)]
    seen += sorted({m for *_, m in rec + true if m not in traj}, key=lambda m: (len(m), sorted(m)))
    colour = {m: (PLANNED[k % len(PLANNED)] if m in names else OFF_PLAN)
              for k, m in enumerate(seen)}
    contact = s.get("contact_force")
    panels = (["contact"] if contact is not None else []) + ["F", "M", "lane"]
    ratios = {"contact": 1.1, "F": 1.0, "M": 0.8, "lane": 0.16 * len(seen) + 0.35}
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.2 * sum(ratios[p] for p in panels)
                                                      + 1.0),
                             sharex=True, gridspec_kw={"height_ratios": [ratios[p] for p in panels]})
    ax_of = dict(zip(panels, axes))
    limit = float(task.damage_force)
    if contact is not None:
        ax = ax_of["contact"]
        f = np.asarray(contact, float)
        ax.plot(t_ms, f, lw=0.9, color="#222222", label="contact force (largest over the contacts)")
        ax.axhline(limit, color=LIMIT, lw=1.2, ls="--", label=f"damage limit {limit:g} N")
        k = int(np.argmax(f))
        ax.plot(t_ms[k], f[k], "o", ms=4, color=LIMIT if f[k] > limit else "#222222")
        right = t_ms[k] > 0.7 * t_end                  # keep the label inside the axes
        ax.annotate(f"largest sample {f[k]:.1f} N", (t_ms[k], f[k]),
                    xytext=(-5 if right else 4, 2), textcoords="offset points", fontsize=7,
                    ha="right" if right else "left")
        ax.set_ylim(0, max(limit, float(f.max())) * 1.4)
        ax.set_ylabel("contact\nforce [N]")
        ax.legend(fontsize=7, loc="upper left", ncol=2, frameon=False)
    ax = ax_of["F"]
    ax.plot(t_ms, w[:, 0], lw=0.8, color="#1d3f6e", label="Fx")
    ax.plot(t_ms, w[:, 1], lw=0.8, color="#8e44ad", label="Fy")
    ax.set_ylabel("wrist\nforce [N]")
    ax.legend(fontsize=7, loc="upper left", ncol=2, frameon=False,
              title="wrist wrench (what the monitor senses)", title_fontsize=7)
    ax = ax_of["M"]
    ax.plot(t_ms, w[:, 2] / task.units.mm, lw=0.8, color="#1d3f6e")
    ax.set_ylabel(f"wrist Mz\n[N·{unit}]")
    for p in panels[:-1]:
        a = ax_of[p]
        a.grid(alpha=0.3)
        for t0, t1, m in rec:                       # shade with the recognised planned state
            if m in names:
                a.axvspan(t0, t1, color=colour[m], alpha=0.10, lw=0)
    lane = ax_of["lane"]
    row = {m: k for k, m in enumerate(seen)}
    min_w = 0.003 * max(t_end, 1e-9)                 # a state held for one tick stays visible
    for t0, t1, m in rec:
        lane.broken_barh([(t0, max(t1 - t0, min_w))], (row[m] - 0.36, 0.72),
                         facecolors=colour[m], edgecolors="none")
    for t0, t1, m in true:
        lane.plot([t0, max(t1, t0 + min_w)], [row[m], row[m]], color="black", lw=1.2,
                  solid_capstyle="butt")
    lane.set_yticks(range(len(seen)), [_label(m, names, order) for m in seen], fontsize=7)
    for tick, m in zip(lane.get_yticklabels(), seen):
        tick.set_color("#000000" if m in names else "#777777")
    lane.set_ylim(len(seen) - 0.5, -0.5)
    lane.grid(axis="x", alpha=0.3)
    lane.set_xlabel("time [ms]")
    lane.set_xlim(0, t_end * 1.01)
    if result.success:
        for a in axes:
            a.axvline(result.time_s * 1e3, color="#2ca02c", lw=1.0)
        axes[0].annotate(f"goal reached, {result.time_s * 1e3:.0f} ms",
                         (result.time_s * 1e3, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(-3, -3), textcoords="offset points", ha="right", va="top",
                         fontsize=7, color="#2ca02c", fontweight="bold")
    lane.set_title("contact state: bar = recognised by the monitor, black line = true; "
                   "numbered = on the planned trajectory", fontsize=7, loc="left")
    verdict = "success" if result.success else f"failed ({result.cause})"
    fmax = float(np.hypot(w[:, 0], w[:, 1]).max())
    axes[0].set_title(title or f"{task.name}: {verdict} at {result.time_s * 1e3:.0f} ms; "
                      f"peak contact force {result.peak_force_n:.1f} N (1 ms mean, as judged; limit "
                      f"{limit:g} N); peak wrist force {fmax:.1f} N", fontsize=9)
    fig.align_ylabels(axes)
    fig.tight_layout()
    _save(fig, path, plt)


def animation(result, task, path, fps=25, order=None) -> None:
    """A GIF of the workpiece moving in the fixture, at most MAX_FRAMES frames."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from compiler.model.geometry import transform
    s = _need_samples(result)
    plt = _plt()
    q = np.asarray(s["q"], float).reshape(-1, 3)
    t = np.asarray(s["t"], float)
    frames = np.unique(np.linspace(0, len(q) - 1, min(MAX_FRAMES, len(q))).round().astype(int))
    k = 1.0 / task.units.mm
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for poly in task.fixture.polygons:
        pts = np.asarray(poly.vertices, float) * k
        ax.fill(pts[:, 0], pts[:, 1], color="#c9c9c9", ec="#444444", lw=0.8)
    parts = [np.asarray(p.vertices, float) for p in task.workpiece.polygons]
    shown = np.vstack([q[frames], np.asarray(task.goal_pose, float)[None]])
    every = np.concatenate([transform(p, shown).reshape(-1, 2) for p in parts]) * k
    lo, hi = every.min(0), every.max(0)
    pad = 0.15 * float(max(hi - lo)) + 1e-9
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    if task.y_axis_down:
        ax.invert_yaxis()
    ax.set_xlabel(f"x [{task.units.length}]")
    ax.set_ylabel(f"y [{task.units.length}]" + (" (down)" if task.y_axis_down else ""))
    patches = [ax.fill(*(transform(p, q[0]) * k).T, alpha=0.6, color="#3b78c4",
                       ec="#1d3f6e", lw=0.8)[0] for p in parts]
    text = ax.set_title("", fontsize=8)

    def draw(i):
        for patch, p in zip(patches, parts):
            patch.set_xy(transform(p, q[i]) * k)
        text.set_text(f"t = {t[i] * 1e3:6.1f} ms   recognised "
                      f"{marking_label(s['marking'][i], order)}   true "
                      f"{marking_label(s['truth'][i], order)}")
        return [*patches, text]

    anim = FuncAnimation(fig, draw, frames=list(frames), blit=False)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)


STYLES = {                  # one look per controller, whatever subset a report holds
    "table": ("#1f77b4", "o", "-", 7),
    "online-exact": ("#d62728", "s", "--", 6),
    "online-daqp": ("#2ca02c", "^", ":", 6),
    "online": ("#9467bd", "D", "-.", 5),
    "compliance": ("#ff7f0e", "v", (0, (5, 1.5, 1, 1.5)), 6),
}
OTHER_STYLES = [("#8c564b", "P", "-", 6), ("#17becf", "X", "--", 6), ("#7f7f7f", "*", ":", 7)]


def success_vs_speed(report, path, unit="cm/s") -> None:
    """Success rate against speed, one line per controller (a `deca compare` report), with
    Wilson 95 % intervals from each point's trial count and the 90 % line labelled; below
    it, the median insertion time of the successful trials. Speeds on a log axis."""
    from compiler.task.units import LENGTH_MM

    from .sweep import wilson        # the interval the report's numbers carry
    plt = _plt()
    per = LENGTH_MM[unit.split("/")[0]]
    fig, (ax, axt) = plt.subplots(2, 1, figsize=(7.5, 6.2), sharex=True,
                                  gridspec_kw={"height_ratios": [2.2, 1]})
    by_ctl = {}
    for r in report["results"]:
        n = int(r.get("trials", 0))
        by_ctl.setdefault(r["controller"], []).append(
            (r["speed_mm_s"] / per, r["success_rate"],
             r.get("wilson95") or wilson(round(r["success_rate"] * n), n),
             r.get("median_time_s")))
    ctls = list(by_ctl)
    speeds = sorted({x for pts in by_ctl.values() for x, *_ in pts})
    others = iter(OTHER_STYLES)
    for k, ctl in enumerate(ctls):
        c, marker, ls, size = STYLES.get(ctl) or next(others, OTHER_STYLES[-1])
        pts = sorted(by_ctl[ctl])
        # side by side on the log axis, so the intervals do not hide each other
        x = np.array([p[0] for p in pts]) * 1.035 ** (k - (len(ctls) - 1) / 2)
        y = np.array([p[1] for p in pts]) * 100
        lo = np.array([p[2][0] for p in pts]) * 100
        hi = np.array([p[2][1] for p in pts]) * 100
        yerr = np.clip([y - lo, hi - y], 0.0, None)   # rounding: the interval holds y
        ax.errorbar(x, y, yerr=yerr, marker=marker, ls=ls, ms=size, color=c,
                    capsize=3, lw=1.2, elinewidth=0.9, label=ctl)
        t = np.array([np.nan if p[3] is None else p[3] * 1e3 for p in pts])
        axt.plot(x, t, marker=marker, ls=ls, ms=size - 1, color=c, lw=1.0)
    ax.axhline(90, color="#555555", lw=0.8, ls="--")
    ax.text(1.0, 90, "90 % success ", transform=ax.get_yaxis_transform(), ha="right",
            va="bottom", fontsize=7, color="#555555")
    if unit == "cm/s" and speeds[0] <= PAPER_LIMIT_CM_S <= speeds[-1] * 1.5:
        for a in (ax, axt):
            a.axvline(PAPER_LIMIT_CM_S, color="#c44", lw=0.7, ls=":")
        ax.text(PAPER_LIMIT_CM_S, 0.45, " paper's limit (75 cm/s)", color="#c44", fontsize=7,
                rotation=90, va="center", ha="right", transform=ax.get_xaxis_transform())
    ax.set_xscale("log")
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(-2, 104)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="lower left", title="controller (bars: Wilson 95 % interval)",
              title_fontsize=7)
    axt.set_ylabel("median insertion\ntime [ms]", fontsize=8)
    axt.set_xlabel(f"commanded speed [{unit}] (log scale)")
    axt.grid(alpha=0.3, which="both")
    axt.set_xticks(speeds)
    axt.set_xticklabels([f"{v:g}" for v in speeds])
    axt.minorticks_off()
    counts = sorted({r["trials"] for r in report["results"] if "trials" in r})
    n = ("?" if not counts else str(counts[0]) if len(counts) == 1
         else f"{counts[0]}-{counts[-1]}")
    bits = [f"{n} trials per point", f"seed {report.get('seed', '?')}",
            f"monitor {report.get('monitor', '?')}", f"cpu-scale {report.get('cpu_scale', '?')}"]
    robot = report.get("robot")
    if robot:
        bits.append(f"robot interface {robot['latency_s'] * 1e3:g} ms")
    ax.set_title(f"{report.get('task', '')}: success against speed ({', '.join(bits)})",
                 fontsize=8)
    fig.tight_layout()
    _save(fig, path, plt)


def _save(fig, path, plt) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def success_vs_calibration(rows, path) -> None:
    """Success rate against the calibration error's half-width (benchmarks/uncertainty.py
    rows): one panel per task and speed, one colour per controller, solid for the contact
    monitor and dashed for the wrench monitor, Wilson 95 % bars; `known` is the pose known
    exactly (no error, no localiser)."""
    plt = _plt()
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    speeds = list(dict.fromkeys(r["speed"] for r in rows))
    mags = list(dict.fromkeys(r["magnitude_mm"] for r in rows))
    mags = (["known"] if "known" in mags else []) + sorted(m for m in mags if m != "known")
    xpos = {m: k for k, m in enumerate(mags)}
    fig, axes = plt.subplots(len(tasks), len(speeds), figsize=(4.2 * len(speeds),
                             3.2 * len(tasks)), squeeze=False, sharey=True)
    others = iter(OTHER_STYLES)
    looks = {}
    for r in rows:
        if r["controller"] not in looks:
            looks[r["controller"]] = STYLES.get(r["controller"]) or next(others,
                                                                         OTHER_STYLES[-1])
    ctls, monitors = list(looks), list(dict.fromkeys(r["monitor"] for r in rows))
    for i, task in enumerate(tasks):
        for j, speed in enumerate(speeds):
            ax = axes[i][j]
            for k, ctl in enumerate(ctls):
                for mon in monitors:
                    pts = sorted((xpos[r["magnitude_mm"]], r) for r in rows
                                 if (r["task"], r["speed"], r["controller"], r["monitor"])
                                 == (task, speed, ctl, mon))
                    if not pts:
                        continue
                    c, marker, _, size = looks[ctl]
                    off = 0.06 * (k - (len(ctls) - 1) / 2) + (0.02 if mon == "wrench" else 0)
                    x = np.array([p[0] for p in pts]) + off
                    y = np.array([p[1]["successes"] / p[1]["trials"] for p in pts]) * 100
                    lo = np.array([p[1]["wilson95"][0] for p in pts]) * 100
                    hi = np.array([p[1]["wilson95"][1] for p in pts]) * 100
                    ax.errorbar(x, y, yerr=np.clip([y - lo, hi - y], 0.0, None),
                                marker=marker, ms=size - 1, color=c,
                                ls="-" if mon == "contact" else "--", lw=1.1, capsize=2,
                                elinewidth=0.8, label=f"{ctl} ({mon})")
            ax.axhline(90, color="#555555", lw=0.7, ls=":")
            ax.set_xticks(range(len(mags)))
            ax.set_xticklabels(["known" if m == "known" else f"±{m:g}" for m in mags],
                               fontsize=7)
            ax.set_ylim(-2, 104)
            ax.grid(alpha=0.3)
            ax.set_title(f"{task}, {speed}", fontsize=8)
            if j == 0:
                ax.set_ylabel("success rate [%]")
            if i == len(tasks) - 1:
                ax.set_xlabel("calibration error half-width in x and y [mm] (and ±1°)",
                              fontsize=7)
    axes[0][-1].legend(fontsize=6, loc="lower left")
    n = sorted({r["trials"] for r in rows})
    counts = str(n[0]) if len(n) == 1 else f"{n[0]}–{n[-1]}"
    fig.suptitle(f"success against calibration error ({counts} trials per point, paired "
                 "draws; bars: Wilson 95 %)", fontsize=9)
    fig.tight_layout()
    _save(fig, path, plt)
