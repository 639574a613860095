"""Figures of the compiler's objects. matplotlib is imported here only, on demand."""
from __future__ import annotations

from pathlib import Path

from compiler.task.records import marking_label


def pyplot():
    """matplotlib.pyplot with the file-only Agg backend (no display needed); the one place
    deca imports matplotlib (runtime/figures.py draws with it too)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


PLAN = "#c0392b"          # the planned trajectory
INITIAL, GOAL, DEAD, OTHER = "#cfe0f7", "#c9eac9", "#f3d6d6", "#f4f4f4"


def _layout(graph):
    """Columns by number of contacts, each column ordered by its neighbours' rows in the
    column before (fewer crossings); positions (x, y) with y downwards in [0, 1]."""
    layers: dict = {}
    for m in graph.nodes:
        layers.setdefault(len(m), []).append(m)
    pos, rank = {}, {}
    for x in sorted(layers):
        col = sorted(layers[x], key=lambda m: sorted(m))
        def bary(m):
            r = [rank[n] for n in (*graph.predecessors(m), *graph.successors(m)) if n in rank
                 and len(n) < len(m)]
            return sum(r) / len(r) if r else 0.5
        col.sort(key=bary)
        for k, m in enumerate(col):
            rank[m] = (k + 0.5) / len(col)
            pos[m] = (float(x), rank[m])
    return pos, max(len(c) for c in layers.values())


def write_graph(an, path, trajectory=(), transitions=()) -> None:
    """The reachability graph as .dot, .png, .svg or .pdf.

    One box per reachable contact state, in columns by number of contacts; an arrow per
    transition, labelled with its name. The initial state is blue, the goal green, dead ends
    (no path to the goal) red; `trajectory` (markings, e.g. a table file's plan) is drawn
    bold in red, its states numbered 0, 1, 2, ... as in the paper's section 5. `transitions`
    (the plan's names along it) label its arrows: the aligned entry from no contact is a
    move the net has no transition for (it is drawn on the arrow of the state it meets).
    """
    import networkx as nx

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    order = an.order()
    graph = an.graph
    goal = an.task.goal_marking
    traj = [frozenset(m) for m in trajectory]
    number = {m: k for k, m in enumerate(traj)}
    plan_edges = set(zip(traj, traj[1:]))
    planned = dict(zip(zip(traj, traj[1:]), transitions))     # (a, b) -> the plan's name

    def name(a, b, data):
        return planned.get((a, b), data["transition"])
    dead = ({m for m in graph.nodes if not nx.has_path(graph, m, goal)}
            if goal in graph else set(graph.nodes))

    def fill(m):
        return (GOAL if m == goal else INITIAL if m == an.initial else
                DEAD if m in dead else OTHER)

    def label(m, sep=None):
        text = marking_label(m, order)          # the one spelling: {a-10, 2-e}, null
        return f"{number[m]}: {text}" if m in number else text

    if path.suffix == ".dot":
        lines = ["digraph reachability {", "  rankdir=LR;", "  node [shape=box, fontsize=10];"]
        ids = {m: f"m{i}" for i, m in enumerate(graph.nodes)}
        for m, i in ids.items():
            bold = f', color="{PLAN}", penwidth=2' if m in number else ""
            lines.append(f'  {i} [label="{label(m)}", style=filled, '
                         f'fillcolor="{fill(m)}"{bold}];')
        for a, b, data in graph.edges(data=True):
            bold = f', color="{PLAN}", penwidth=2' if (a, b) in plan_edges else ""
            lines.append(f'  {ids[a]} -> {ids[b]} [label="{name(a, b, data)}", '
                         f'fontsize=8{bold}];')
        lines.append("}")
        path.write_text("\n".join(lines) + "\n")
        return
    if path.suffix not in (".png", ".svg", ".pdf"):
        raise ValueError(f"--graph {path}: use a .png, .svg, .pdf or .dot file name")
    import matplotlib

    plt = pyplot()
    with matplotlib.rc_context({"svg.fonttype": "none"}):   # text stays text in an SVG
        pos, tallest = _layout(graph)
        ncol = len({x for x, _ in pos.values()})
        fig, ax = plt.subplots(figsize=(max(8.0, 3.2 * ncol), max(5.0, 0.62 * tallest + 1.6)))
        ax.set_xlim(-0.5, ncol - 0.5)
        ax.set_ylim(1.0 + 0.5 / tallest, -0.9 / tallest)
        ax.axis("off")
        boxes = {}
        for m, (x, y) in pos.items():
            on = m in number
            boxes[m] = ax.text(x, y, label(m), ha="center", va="center", zorder=3,
                               fontsize=7 if on else 6.5, fontweight="bold" if on else "normal",
                               bbox=dict(boxstyle="round,pad=0.3", fc=fill(m),
                                         ec=PLAN if on else "#777777", lw=1.6 if on else 0.6))
        fig.canvas.draw()                                  # box sizes, for clipping the arrows
        to_px, to_data = ax.transData.transform, ax.transData.inverted().transform
        rad = 0.15
        for a, b, data in graph.edges(data=True):
            on = (a, b) in plan_edges
            ax.annotate("", xy=pos[b], xytext=pos[a], zorder=4 if on else 1,
                        arrowprops=dict(arrowstyle="-|>", mutation_scale=11 if on else 8,
                                        color=PLAN if on else "#8a8a8a", lw=1.8 if on else 0.6,
                                        patchA=boxes[a], patchB=boxes[b], shrinkA=1, shrinkB=1,
                                        connectionstyle=f"arc3,rad={rad}"))
            (x1, y1), (x2, y2) = to_px(pos[a]), to_px(pos[b])     # arc3's midpoint, in pixels
            mid = to_data((0.5 * (x1 + x2) + 0.5 * rad * (y2 - y1),
                           0.5 * (y1 + y2) - 0.5 * rad * (x2 - x1)))
            ax.text(*mid, name(a, b, data), fontsize=6.5 if on else 5, ha="center", va="center",
                    color=PLAN if on else "#555555", zorder=5 if on else 2,
                    fontweight="bold" if on else "normal",
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.85))
        for x in range(ncol):
            ax.text(x, -0.55 / tallest, f"{x} contact{'s' if x != 1 else ''}", ha="center",
                    fontsize=8, color="#444444")
        handles = [plt.Rectangle((0, 0), 1, 1, fc=c, ec="#777777", lw=0.6)
                   for c in (INITIAL, GOAL, DEAD)]
        names = ["initial", "goal", "dead end (goal unreachable)"]
        if traj:
            handles.append(plt.Line2D([], [], color=PLAN, lw=1.8))
            fired = [name(a, b, graph.edges[a, b]) for a, b in zip(traj, traj[1:])
                     if graph.has_edge(a, b)]
            names.append("planned trajectory (states numbered): " + ", ".join(fired))
        ax.legend(handles, names, fontsize=7, loc="lower center", ncol=len(names),
                  bbox_to_anchor=(0.5, -0.04), frameon=False)
        ax.set_title(f"{an.task.name}: {graph.number_of_nodes()} reachable contact states, "
                     f"{graph.number_of_edges()} transitions (arrows)"
                     + ("" if traj else "; compile and inspect the table file to see the plan"),
                     fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=150)
        plt.close(fig)


FIXTURE, WORKPIECE, GHOST, GOAL_EDGE = "#d9d9d9", "#3b78c4", "#7fa8dc", "#1e8449"


def write_task(sk, path, title="") -> None:
    """A task drawn (.png, .svg or .pdf) from its Sketch (compiler/sketch.py): the fixture,
    the workpiece at the initial pose with every vertex and surface label of both bodies,
    dashed ghosts at the corners of the initial uncertainty box, the goal pose in green and
    the planned trajectory's configurations, numbered, in a sequence of colours. Equal
    aspect, axes in the task's length unit, y down when the task says so. Text is kept as
    text in an SVG (svg.fonttype none), so its labels can be searched."""
    import matplotlib

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        _draw_task(plt, sk, path, title)


def _draw_task(plt, sk, path, title) -> None:
    (xlo, xhi), (ylo, yhi) = sk.bounds
    pad = 0.04 * max(xhi - xlo, yhi - ylo)
    w = 10.0
    h = min(9.0, max(3.5, 0.8 * w * (yhi - ylo + 2 * pad) / (xhi - xlo + 2 * pad) + 1.2))
    fig, ax = plt.subplots(figsize=(w, h))
    handles, names = [], []

    def outline(pts, **kw):
        closed = [*pts, pts[0]]
        return ax.plot([p[0] for p in closed], [p[1] for p in closed], **kw)[0]

    for pts in sk.fixture:
        ax.fill(pts[:, 0], pts[:, 1], fc=FIXTURE, ec="#555555", lw=0.8, zorder=1)
    handles.append(plt.Rectangle((0, 0), 1, 1, fc=FIXTURE, ec="#555555", lw=0.8))
    names.append("fixture")
    for pose in sk.ghosts:
        for pts in pose.outlines:
            g = outline(pts, color=GHOST, lw=0.6, ls=(0, (3, 2)), alpha=0.8, zorder=2)
    if sk.ghosts:
        handles.append(g)
        names.append(f"initial uncertainty: {len(sk.ghosts)} corners of the box")
    for pts in sk.initial.outlines:
        ax.fill(pts[:, 0], pts[:, 1], fc=WORKPIECE, alpha=0.35, ec="none", zorder=3)
        outline(pts, color="#1d3f6e", lw=1.0, zorder=3)
    handles.append(plt.Rectangle((0, 0), 1, 1, fc=WORKPIECE, alpha=0.5, ec="#1d3f6e"))
    names.append("workpiece, initial pose")
    for pts in sk.goal.outlines:
        ax.fill(pts[:, 0], pts[:, 1], fc=GOAL_EDGE, alpha=0.12, ec="none", zorder=2)
        gl = outline(pts, color=GOAL_EDGE, lw=1.4, zorder=4)
    handles.append(gl)
    names.append("goal pose")
    cmap = plt.get_cmap("plasma")
    n = len(sk.trajectory)
    colour = [cmap(0.05 + 0.8 * k / max(n - 1, 1)) for k in range(n)]
    if n:
        handles.append(plt.Line2D([], [], ls="none"))
        names.append("planned trajectory, state k (number at frame b's origin):")
    for k, pose in enumerate(sk.trajectory):
        for pts in pose.outlines:
            line = outline(pts, color=colour[k], lw=0.8, alpha=0.85, zorder=5)
        handles.append(line)
        names.append(f"{k}: {pose.name}")
    if n:
        ax.plot([p.tag[0] for p in sk.trajectory], [p.tag[1] for p in sk.trajectory],
                color="#888888", lw=0.5, ls=":", zorder=5)
    for k, pose in enumerate(sk.trajectory):
        ax.text(*pose.tag, str(k), fontsize=6.5, ha="center", va="center", zorder=8,
                color="white", fontweight="bold",
                bbox=dict(boxstyle="circle,pad=0.15", fc=colour[k], ec="none"))
    for lab in sk.labels:
        wp, vertex = lab.body == "workpiece", lab.kind == "vertex"
        ax.text(*lab.xy, lab.text, ha="center", va="center", zorder=7,
                fontsize=7 if vertex else 6.5, fontstyle="normal" if vertex else "italic",
                fontweight="bold" if vertex else "normal",
                color=("#1d3f6e" if wp else "#222222") if vertex
                else ("#2f5f9e" if wp else "#8a5a2b"),
                bbox=dict(boxstyle="square,pad=0.05", fc="white", ec="none", alpha=0.6))
    ax.set_xlim(xlo - pad, xhi + pad)
    ax.set_ylim(ylo - pad, yhi + pad)
    ax.set_aspect("equal")
    if sk.y_axis_down:
        ax.invert_yaxis()
    ax.set_xlabel(f"x [{sk.unit}]")
    ax.set_ylabel(f"y [{sk.unit}]" + (" (down)" if sk.y_axis_down else ""))
    ax.grid(alpha=0.2, lw=0.5)
    ax.legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              frameon=False, title="labels: vertex bold, surface italic", title_fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.savefig(path, dpi=150, bbox_inches="tight", pad_inches=0.1)
    plt.close(fig)
