"""What cannot work is refused (issue 13, deliverable 3): a goal unreachable from the initial
state is an error of `deca inspect TASK` and `deca compile` (one line, exit status 2, nothing
written); `deca run` refuses a table whose plan is empty; a table with no feasible node is a
warning of `deca compile`."""
from __future__ import annotations

import re
from pathlib import Path


from deca.cli import main

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
REFUSED = Path(__file__).parent / "refused_tasks"


def _restricted_single_peg(tmp_path) -> Path:
    """The single peg with its net restricted to two places: the goal {1-e, b-6} is out of
    reach (the net block's restrict mode, docs/task-format.md)."""
    text = (TASKS / "single_peg.yaml").read_text()
    text = text.split("\nnet:")[0] + "\nnet:\n  mode: restrict\n  places: [b-5, c-5]\n"
    text = text.replace("name: single_peg", "name: restricted_peg")
    path = tmp_path / "restricted_peg.yaml"
    path.write_text(text)
    return path


def _cut_single_peg(tmp_path) -> Path:
    """The single peg with a restricted net in two pieces, null <-> {b-5} and {1-e} <->
    {1-e, b-6}: the goal's pairs are places of the net, but out of reach."""
    text = (TASKS / "single_peg.yaml").read_text()
    text = text.split("\nnet:")[0] + (
        "\nnet:\n  mode: restrict\n  transitions:\n"
        "    - {name: t1, from: [], to: [b-5]}\n    - {name: t2, from: [b-5], to: []}\n"
        "    - {name: t3, from: [1-e], to: [1-e, b-6]}\n"
        "    - {name: t4, from: [1-e, b-6], to: [1-e]}\n")
    path = tmp_path / "cut_peg.yaml"
    path.write_text(text.replace("name: single_peg", "name: cut_peg"))
    return path


def _one_line_refusal(capsys, rc, command, task_path):
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"deca {command}: error: {task_path}:")
    assert "goal.marking: goal {" in lines[0] and "is not reachable" in lines[0]
    assert "nearest the goal pose:" in lines[0]
    return lines[0]


def test_inspect_refuses_an_unreachable_goal(tmp_path, capsys):
    task = _restricted_single_peg(tmp_path)
    graph = tmp_path / "net.png"
    rc = main(["inspect", str(task), "--graph", str(graph)])
    line = _one_line_refusal(capsys, rc, "inspect", task)
    assert "{1-e, b-6}" in line or "{b-6, 1-e}" in line
    # the nearest reachable states are named with their distance
    assert re.search(r"\{b-5\} \([0-9.]+ cm away\)", line), line
    assert not graph.exists()
    rc = main(["inspect", str(task), "--json"])
    _one_line_refusal(capsys, rc, "inspect", task)


def test_compile_refuses_an_unreachable_goal_and_writes_nothing(tmp_path, capsys):
    task = _restricted_single_peg(tmp_path)
    out = tmp_path / "t.h5"
    rc = main(["compile", str(task), "-o", str(out), "--grid", "4"])
    _one_line_refusal(capsys, rc, "compile", task)
    assert not out.exists()
    assert not (tmp_path / "t.h5.partial").exists()


def test_run_refuses_a_table_with_an_empty_plan(tmp_path, capsys):
    """A table written before compile refused such tasks: its policy is empty."""
    from compiler.compile import CompileResult, _accuracy, write_result
    from compiler.model.analysis import analyse
    from compiler.plan.planner import plan as make_plan
    from compiler.task.load import load_task

    an = analyse(load_task(_cut_single_peg(tmp_path)))
    plan = make_plan(an)
    assert not plan.policy and not plan.trajectory
    path = tmp_path / "empty.h5"
    write_result(path, CompileResult(an.task, an, plan, [], _accuracy(an, plan, []), {},
                                     (4, 4, 4)))
    rc = main(["run", str(path), "--speed", "10cm/s", "--latency", "0"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    assert err.strip().splitlines() == [err.strip()]
    assert "its plan is empty" in err


def test_every_node_infeasible_is_a_warning():
    from deca.cmd_compile import table_warnings
    tables = [{"from": ["b-5"], "to": ["b-5", "1-e"], "transition": "t3",
               "feasible_fraction": 0.0},
              {"from": ["1-e"], "to": ["1-e", "b-6"], "transition": "t7",
               "feasible_fraction": 0.25}]
    w = table_warnings(tables)
    assert len(w) == 1 and "{b-5} -> {b-5, 1-e} (t3)" in w[0] and "no grid node is feasible" in w[0]


def test_inspect_and_compile_refuse_the_barred_peg(tmp_path, capsys):
    """A bar across the hole's mouth that the peg cannot pass under: "no contact" is two
    regions of free space, and the net only joins states within the initial one."""
    task = REFUSED / "barred_peg.yaml"
    rc = main(["inspect", str(task)])
    line = _one_line_refusal(capsys, rc, "inspect", task)
    assert "goal {b-6, 1-e} is not reachable from the initial state {b-5}" in line
    out = tmp_path / "barred.h5"
    rc = main(["compile", str(task), "-o", str(out), "--grid", "4"])
    _one_line_refusal(capsys, rc, "compile", task)
    assert not out.exists()
