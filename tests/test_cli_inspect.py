"""`deca inspect`: the --json document's shape and --graph output files."""
from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from deca.cli import main

TASKS = Path(__file__).parent.parent / "tasks"


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module", params=["single_peg", "dual_peg"])
def report(request, tmp_path_factory):
    """(task name, parsed --json report, the .dot file written alongside)."""
    dot = tmp_path_factory.mktemp("graph") / f"{request.param}.dot"
    code, out, err = _run(["inspect", str(TASKS / f"{request.param}.yaml"), "--json",
                           "--graph", str(dot)])
    assert code == 0, err
    return request.param, json.loads(out), dot


def _is_pairs(x, places):
    return isinstance(x, list) and all(isinstance(p, str) and p in places for p in x)


def test_json_shape(report):
    name, r, _ = report
    assert r["task"] == name
    assert r["null_place"] == "null"
    assert r["units"] == {"length": "cm", "angle": "deg"}
    places = r["places"]
    assert isinstance(places, list) and places and all(isinstance(p, str) for p in places)
    assert len(set(places)) == len(places) and "null" not in places
    names = set()
    for t in r["transitions"]:
        assert {"name", "from", "to", "pair", "kind"} <= set(t)
        assert _is_pairs(t["from"], places) and _is_pairs(t["to"], places)
        assert set(t["from"]) ^ set(t["to"]) == {t["pair"]}
        assert t["kind"] == ("gain" if t["pair"] in t["to"] else "loss")
        names.add(t["name"])
    assert len(names) == len(r["transitions"])
    assert r["markings"]
    for m in r["markings"]:
        assert {"pairs", "q", "samples", "reachable", "isolated"} <= set(m)
        assert _is_pairs(m["pairs"], places)
        assert isinstance(m["q"], list) and len(m["q"]) == 3
        assert all(isinstance(v, float) for v in m["q"])
    assert [] in [m["pairs"] for m in r["markings"]]          # no contact is realizable
    assert _is_pairs(r["initial"], places) and _is_pairs(r["goal"], places)
    assert r["goal_reachable"] is True
    assert r["reachable"] == sum(m["reachable"] for m in r["markings"])
    assert r["listed"]["mode"] == "check"
    assert {"alphas", "candidates", "seconds"} <= set(r["search"])


def test_json_in_task_units_and_paper_states(report):
    name, r, _ = report
    by_pairs = {tuple(sorted(m["pairs"])): m for m in r["markings"]}
    if name == "single_peg":
        assert r["initial"] == ["b-5"]
        assert sorted(r["goal"]) == ["1-e", "b-6"]
        for p in ("b-5", "1-e", "b-6", "c-5", "2-f", "c-7"):
            assert p in r["places"]
        # q in cm and deg: the flush state {1-e, b-6} is upright, x = 1 cm
        q = by_pairs[("1-e", "b-6")]["q"]
        assert q[0] == pytest.approx(1.0, abs=1e-6) and q[2] == pytest.approx(0.0, abs=1e-6)
        listed = {p["label"]: p["realizable"] for p in r["listed"]["places"]}
        assert listed["2-e"] is False and listed["b-5"] is True
    else:
        assert r["initial"] == []
        assert sorted(r["goal"]) == ["a-11", "b-11"]
        listed = {t["name"]: t for t in r["listed"]["transitions"]}
        assert len(listed) == 17
        for n in ("t1", "t2", "t5", "t6", "t7"):
            assert listed[n]["realizable"] is True and listed[n]["ours"] is not None
        assert listed["t5"]["to"] == ["2-e", "a-10"] or set(listed["t5"]["to"]) == {"a-10", "2-e"}


def test_graph_dot_written(report):
    _, r, dot = report
    text = dot.read_text()
    assert text.startswith("digraph reachability {")
    assert text.count(" -> ") >= 1
    assert text.count("[label=") >= r["reachable"]


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".svg", b"<?xml")])
def test_graph_image_written(tmp_path, suffix, magic):
    out = tmp_path / f"net{suffix}"
    code, stdout, err = _run(["inspect", str(TASKS / "single_peg.yaml"), "--graph", str(out)])
    assert code == 0, err
    assert out.read_bytes().startswith(magic)
    assert f"reachability graph written to {out}" in stdout
    assert "transitions (" in stdout and "goal {b-6, 1-e}: reachable" in stdout


def test_table_graph_draws_the_plan(dual_table_8, tmp_path):
    """--graph on a table file is not ignored: the embedded task's net, its plan in bold."""
    dot = tmp_path / "net.dot"
    code, stdout, err = _run(["inspect", dual_table_8, "--graph", str(dot)])
    assert code == 0, err
    text = dot.read_text()
    assert text.count("penwidth=2") >= 2 and 'label="0: null"' in text
    assert f"reachability graph written to {dot}" in stdout


def test_one_spelling_of_states(dual_table_8):
    """Text output spells a state as marking_label does: {a-10, 2-e}, pairs in place order."""
    code, stdout, _ = _run(["inspect", dual_table_8])
    assert code == 0 and "{a-10, 2-e}" in stdout and "2-e, a-10" not in stdout
    code, stdout, _ = _run(["inspect", str(TASKS / "dual_peg.yaml")])
    assert code == 0 and "{a-10, 2-e}" in stdout and "(a-10) (2-e)" not in stdout


@pytest.mark.parametrize("graph", ["/proc/net.png", "DIR", "DIR/net.txt"])
def test_graph_refused_before_work(tmp_path, graph):
    code, stdout, err = _run(["inspect", str(TASKS / "dual_peg.yaml"), "--graph",
                              graph.replace("DIR", str(tmp_path))])
    assert code == 2 and stdout == "" and err.count("\n") == 1
    assert err.startswith("deca inspect: error: --graph") and list(tmp_path.iterdir()) == []


def test_graph_into_a_new_folder(tmp_path):
    """A missing folder under a writable place is created, as deca compile -o does."""
    out = tmp_path / "new" / "net.png"
    code, _, err = _run(["inspect", str(TASKS / "dual_peg.yaml"), "--graph", str(out)])
    assert code == 0, err
    assert out.stat().st_size > 10_000
