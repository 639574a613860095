"""Figures of runs: force profiles (the paper's Figs. 11-15), an animation, success vs speed.

matplotlib is imported on demand only (compiler.draw._plt sets the Agg backend), so the
runtime itself never needs it.

    force_profile(result, task, path)   wrist Fx, Fy (N), Mz (N*length unit) against time (ms),
                                        recognised and true contact states as labelled spans
    animation(result, task, path)       a GIF of the part moving in the fixture (<= 150 frames)
    success_vs_speed(report, path)      success rate against speed, one line per controller
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from compiler.task.records import marking_label

PAPER_LIMIT_CM_S = 75.0      # §5: the paper's controller was capped here by its computation
MAX_FRAMES = 150


def _plt():
    from compiler.draw import _plt as plt
    return plt()


def state_names(trajectory=()) -> dict:
    """Markings on the optimal trajectory numbered as the paper's states 0, 1, 2, ..."""
    return {frozenset(m): str(k) for k, m in enumerate(trajectory)}


def _label(marking, names, order=None) -> str:
    lab = marking_label(marking, order).strip("{}")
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


def force_profile(result, task, path, trajectory=(), order=None, title=None) -> None:
    """Wrist force and moment against time, the contact state as bands underneath.

    Forces in N, the moment in N times the task's length unit (the simulation's N*mm divided
    by task.units.mm), time in ms as in the paper's figures. The bottom panel has two rows of
    spans: the state the monitor recognised (what the controller acted on) and the true
    geometric state; states on the optimal trajectory are numbered 0, 1, 2, ... as in §5.
    """
    s = _need_samples(result)
    plt = _plt()
    t_ms = np.asarray(s["t"], float) * 1e3
    w = np.asarray(s["wrench"], float).reshape(-1, 3)
    unit = task.units.length
    names = state_names(trajectory)
    t_end = float(t_ms[-1])
    rows = [("recognised", _spans(t_ms, s["marking"], t_end)),
            ("true", _spans(t_ms, s["truth"], t_end))]
    seen = []
    for _, spans in rows:
        for _, _, m in spans:
            if m not in seen:
                seen.append(m)
    light = [*plt.get_cmap("Set3").colors, *plt.get_cmap("Pastel2").colors]
    colour = {m: light[k % len(light)] for k, m in enumerate(seen)}

    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True,
                             gridspec_kw={"height_ratios": [1, 1, 1, 0.8]})
    series = [(w[:, 0], "Fx [N]"), (w[:, 1], "Fy [N]"),
              (w[:, 2] / task.units.mm, f"Mz [N·{unit}]")]
    for ax, (y, lab) in zip(axes, series):
        ax.plot(t_ms, y, lw=0.8, color="#1d3f6e")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        for t0, _, m in rows[0][1][1:]:            # recognised state changes
            ax.axvline(t0, color="#999999", lw=0.5, ls=":")
    ax = axes[3]
    for k, (name, spans) in enumerate(rows):
        y0 = 1 - k
        for t0, t1, m in spans:
            ax.broken_barh([(t0, max(t1 - t0, 1e-9))], (y0 - 0.4, 0.8),
                           facecolors=colour[m], edgecolors="#555555", lw=0.4)
            if t1 - t0 > 0.04 * max(t_end, 1e-9):
                ax.text(0.5 * (t0 + t1), y0, _label(m, names, order), ha="center",
                        va="center", fontsize=6, clip_on=True)
    ax.set_yticks([1, 0], [r[0] for r in rows])
    ax.set_ylim(-0.6, 1.6)
    ax.set_xlabel("time [ms]")
    handles = [plt.Rectangle((0, 0), 1, 1, fc=colour[m], ec="#555555", lw=0.4) for m in seen]
    ax.legend(handles, [_label(m, names, order) for m in seen], fontsize=6, ncol=4,
              loc="upper center", bbox_to_anchor=(0.5, -0.45), frameon=False)
    verdict = "success" if result.success else f"failed: {result.cause}"
    axes[0].set_title(title or f"{task.name}: {verdict} at {result.time_s * 1e3:.0f} ms, "
                      f"peak force {result.peak_force_n:.1f} N", fontsize=9)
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


def success_vs_speed(report, path, unit="cm/s") -> None:
    """Success rate against speed, one line per controller (a `deca compare` report)."""
    from compiler.task.units import LENGTH_MM
    plt = _plt()
    per = LENGTH_MM[unit.split("/")[0]]
    fig, ax = plt.subplots(figsize=(7, 4.2))
    by_ctl = {}
    for r in report["results"]:
        by_ctl.setdefault(r["controller"], []).append((r["speed_mm_s"] / per, r["success_rate"]))
    styles = [("o", "-", 9), ("s", "--", 7), ("^", ":", 5), ("D", "-.", 4)]
    for k, (ctl, pts) in enumerate(by_ctl.items()):
        pts.sort()
        x, y = zip(*pts)
        marker, ls, size = styles[k % len(styles)]      # overlapping lines stay visible
        ax.plot(x, np.asarray(y) * 100, marker=marker, ls=ls, ms=size, label=ctl)
    ax.axhline(90, color="#999999", lw=0.7, ls="--")
    if unit == "cm/s":
        ax.axvline(PAPER_LIMIT_CM_S, color="#c44", lw=0.7, ls=":")
        ax.text(PAPER_LIMIT_CM_S, 3, " paper's limit", color="#c44", fontsize=7)
    ax.set_xlabel(f"commanded speed [{unit}]")
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    counts = sorted({r["trials"] for r in report["results"] if "trials" in r})
    n = ("?" if not counts else str(counts[0]) if len(counts) == 1
         else f"{counts[0]}-{counts[-1]}")
    bits = [f"{n} trials per point", f"seed {report.get('seed', '?')}",
            f"monitor {report.get('monitor', '?')}", f"cpu-scale {report.get('cpu_scale', '?')}"]
    ax.set_title(f"{report.get('task', '')}: success against speed ({', '.join(bits)})",
                 fontsize=8)
    fig.tight_layout()
    _save(fig, path, plt)


def _save(fig, path, plt) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
