"""Figures of the compiler's objects. matplotlib is imported here only, on demand."""
from __future__ import annotations

from pathlib import Path

from compiler.task.records import marking_label


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def write_graph(an, path) -> None:
    """The reachability graph as .dot, .png or .svg (markings layered by contact count)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    order = an.order()
    graph = an.graph
    goal = an.task.goal_marking
    if path.suffix == ".dot":
        lines = ["digraph reachability {", "  rankdir=LR;", "  node [shape=box, fontsize=10];"]
        ids = {m: f"m{i}" for i, m in enumerate(graph.nodes)}
        for m, i in ids.items():
            style = ', style=filled, fillcolor="#cde8cd"' if m == goal else (
                ', style=filled, fillcolor="#dde6f5"' if m == an.initial else "")
            lines.append(f'  {i} [label="{marking_label(m, order)}"{style}];')
        for a, b, data in graph.edges(data=True):
            lines.append(f'  {ids[a]} -> {ids[b]} [label="{data["transition"]}", fontsize=8];')
        lines.append("}")
        path.write_text("\n".join(lines) + "\n")
        return
    if path.suffix not in (".png", ".svg", ".pdf"):
        raise ValueError(f"--graph {path}: use a .png, .svg, .pdf or .dot file name")
    import networkx as nx
    plt = _plt()
    for m in graph.nodes:
        graph.nodes[m]["layer"] = len(m)
    pos = nx.multipartite_layout(graph, subset_key="layer")
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * graph.number_of_nodes() ** 0.8), 7))
    colors = ["#7fbf7f" if m == goal else "#8fb3e6" if m == an.initial else "#e8e8e8"
              for m in graph.nodes]
    nx.draw_networkx_edges(graph, pos, ax=ax, arrows=True, arrowsize=8, width=0.6,
                           edge_color="#999999", connectionstyle="arc3,rad=0.08")
    nx.draw_networkx_nodes(graph, pos, ax=ax, node_color=colors, node_size=900,
                           edgecolors="#555555", linewidths=0.5)
    nx.draw_networkx_labels(graph, pos, ax=ax, font_size=6,
                            labels={m: marking_label(m, order).strip("{}").replace(", ", "\n")
                                    or "null" for m in graph.nodes})
    ax.set_title(f"{an.task.name}: reachable contact states (columns: number of contacts; "
                 f"blue initial, green goal)", fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def write_scene(task, model, path, poses=(), title=None) -> None:
    """The fixture and the workpiece at some poses (internal units), in the task's units."""
    import numpy as np

    from compiler.model.geometry import transform
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    s = 1.0 / task.units.mm
    fig, ax = plt.subplots(figsize=(8, 5))
    for poly in task.fixture.polygons:
        pts = np.array(poly.vertices) * s
        ax.fill(pts[:, 0], pts[:, 1], color="#c9c9c9", ec="#444444", lw=0.8)
        for (x, y), lab in zip(pts, poly.vertex_labels):
            ax.annotate(lab, (x, y), fontsize=7, color="#333333")
    for k, q in enumerate(poses):
        for poly in task.workpiece.polygons:
            pts = transform(np.array(poly.vertices), np.asarray(q, float)) * s
            ax.fill(pts[:, 0], pts[:, 1], alpha=0.35 if k else 0.6, color="#3b78c4",
                    ec="#1d3f6e", lw=0.8)
            if k == 0:
                for (x, y), lab in zip(pts, poly.vertex_labels):
                    ax.annotate(lab, (x, y), fontsize=7, color="#1d3f6e")
    ax.set_aspect("equal")
    if task.y_axis_down:
        ax.invert_yaxis()
    ax.set_xlabel(f"x [{task.units.length}]")
    ax.set_ylabel(f"y [{task.units.length}]" + (" (down)" if task.y_axis_down else ""))
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
