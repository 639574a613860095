"""Malformed task files: each gets one line on stderr naming file, line and key path, exit 2.

Every file in tests/bad_tasks/ is tasks/single_peg.yaml with one defect. The table gives,
for each, the line and key path the message must name and a regex for the rest.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from compiler.errors import TaskError
from compiler.task.load import load_task, parse_task
from deca.cli import main

BAD = Path(__file__).parent / "bad_tasks"

# (file stem, line, key path or None, message regex)
CASES = [
    ("unknown_top_key", 60, "levers", r"unknown key 'levers' \(allowed: deca_task, .*lever"),
    ("unknown_nested_key", 57, "contact.frictoin",
     r"unknown key 'frictoin' \(allowed: friction, damage_force, touch_speed, brake_time, reaction_time, force_bound\)"),
    ("wrong_type", 36, "workpiece.mass", r"valid number \(got 'light'\)"),
    ("wrong_units", 32, "units.length", r"'mm', 'cm', 'm' or 'in' \(got 'km'\)"),
    ("missing_key", 56, "contact", r"missing required key 'damage_force'"),
    ("missing_top_key", 28, "<top>", r"missing required key 'contact'"),
    ("duplicate_key", 58, "contact.friction", r"duplicate key 'friction' \(first given on line 57\)"),
    ("yaml11_no", 33, "view.y_axis", r"'no' is read as the boolean False by YAML 1.1"),
    ("yaml11_on", 60, "lever", r"'on' is read as the boolean True by YAML 1.1"),
    ("yaml11_yes", 30, "description", r"'yes' is read as the boolean True by YAML 1.1"),
    ("base60", 36, "workpiece.mass", r"'1:30' is read as a base-60 number"),
    ("base60_float", 36, "workpiece.mass", r"'1:30.5' is read as a base-60 number"),
    ("octal_label", 47, "fixture.polygons[0].outline[0].vertex",
     r"'012' is read as the number 10 by YAML 1.1"),
    ("nan_coordinate", 40, "workpiece.polygons[0].outline[1].at[0]", r"finite number \(got nan\)"),
    ("bad_name", 29, "name", r"should match pattern .*\(got 'single peg'\)"),
    ("missing_label", 40, "workpiece.polygons[0].outline[1]", r"missing required key 'vertex'"),
    ("duplicate_label", 40, "workpiece.polygons[0].outline[1].vertex",
     r"duplicate label 'a' \(already used at line 39\)"),
    ("workpiece_label_number", 40, "workpiece.polygons[0].outline[1].vertex",
     r"workpiece labels are letters .*; got '3'"),
    ("fixture_label_letter", 50, "fixture.polygons[0].outline[3].vertex",
     r"fixture labels are numbers .*; got 'q'"),
    ("self_intersecting", 38, "workpiece.polygons[0].outline",
     r"outline intersects itself: surface 'e' meets surface 'h'"),
    ("clockwise", 38, "workpiece.polygons[0].outline",
     r"outline is listed clockwise \(negative signed area -6 cm\^2\)"),
    ("zero_length_edge", 40, "workpiece.polygons[0].outline[1]",
     r"surface 'e' has zero length"),
    ("initial_overlap", 63, "initial.pose",
     r"the workpiece overlaps the fixture at the initial pose \(by 0\.6305 cm\)"),
    ("goal_overlap", 68, "goal.pose", r"overlaps the fixture at the goal pose \(by 0\.3 cm\)"),
    ("goal_not_realizable", 67, "goal.marking",
     r"not realizable at goal\.pose: the contacts there are no contact"),
    ("goal_pair_unknown", 67, "goal.marking[1]",
     r"'z-6' is not a candidate contact pair of this geometry \(no vertex 'z' on the workpiece\)"),
    ("goal_pair_listed_twice", 67, "goal.marking", r"a contact pair is listed twice"),
    ("pair_label_null", 67, "goal.marking[0]", r"valid string \(got None\)"),
    ("listed_place_unknown", 77, "net.places[7]",
     r"'2-x' is not a candidate contact pair .*no surface 'x' on the workpiece"),
    ("transition_two_pairs", 79, "net.transitions[0]",
     r"transition t11 changes 2 contact pairs; a transition gains or loses exactly one"),
    ("empty_region", 72, "compile.region.alpha", r"range \[30\.0, 30\.0\] is empty"),
    ("initial_outside_region", 63, "initial.pose",
     r"alpha = 40\.0 lies outside compile\.region\.alpha"),
    ("grid_of_one", 73, "compile.grid[1]", r"greater than or equal to 2 \(got 1\)"),
    ("invalid_yaml", 33, None, r"not valid YAML: expected ',' or '}', but got ':'"),
    ("empty", 1, None, r"the file is empty"),
    ("top_level_list", 1, "<top>", r"a task file is a mapping of keys"),
]


def _expected(file: str, line: int, key, message: str) -> str:
    where = re.escape(f"{file}:{line}:") + (" " + re.escape(key) + ":" if key else "")
    return f"^{where} (.*)?{message}"


def test_every_bad_file_is_in_the_table():
    stems = {p.stem for p in BAD.glob("*.yaml")}
    assert stems == {case[0] for case in CASES}
    assert len(stems) >= 20


@pytest.mark.parametrize("stem, line, key, message", CASES, ids=[c[0] for c in CASES])
def test_cli_reports_one_line_and_exit_2(stem, line, key, message, capsys):
    path = str(BAD / f"{stem}.yaml")
    code = main(["inspect", path])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("deca inspect: error: ")
    assert re.search(_expected(path, line, key, message), lines[0][len("deca inspect: error: "):]), lines[0]


@pytest.mark.parametrize("stem, line, key, message", CASES, ids=[c[0] for c in CASES])
def test_parse_task_raises_task_error(stem, line, key, message):
    text = (BAD / f"{stem}.yaml").read_text(encoding="utf-8")
    with pytest.raises(TaskError, match=_expected("bad.yaml", line, key, message)) as info:
        parse_task(text, "bad.yaml")
    assert info.value.line == line
    assert info.value.key == key
    assert "\n" not in str(info.value)


def test_missing_file_cli(tmp_path, capsys):
    path = str(tmp_path / "nowhere.yaml")
    code = main(["inspect", path])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.splitlines() == [f"deca inspect: error: {path}: no such file"]


def test_missing_file_load_task(tmp_path):
    path = tmp_path / "nowhere.yaml"
    with pytest.raises(TaskError, match=f"^{re.escape(str(path))}: no such file$"):
        load_task(path)


def test_not_utf8_is_refused(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(TaskError, match=r"cannot read"):
        load_task(path)


def test_good_tasks_load():
    root = Path(__file__).parent.parent / "tasks"
    for name in ("single_peg", "dual_peg"):
        task = load_task(root / f"{name}.yaml")
        assert task.name == name


def test_transition_pairs_may_mix_spellings():
    """Table 3 writes e-2 for 2-e; one transition may use both spellings of one pair."""
    text = (Path(__file__).parent.parent / "tasks" / "single_peg.yaml").read_text()
    text += ("  transitions:\n    - {name: t11, from: [b-5], to: [b-5, e-1]}\n"
             "    - {name: t19, from: [b-5, 1-e], to: [e-1]}\n")
    task = parse_task(text, "mixed.yaml")
    assert [(t.source, t.target) for t in task.net_transitions] == [
        (frozenset({"b-5"}), frozenset({"b-5", "1-e"})),
        (frozenset({"b-5", "1-e"}), frozenset({"1-e"}))]
