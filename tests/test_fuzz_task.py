"""Property-based fuzzing of the task-file loader (issue 7).

Task files: mutations of the two real task files (lines deleted, duplicated, swapped,
re-indented; scalars and keys replaced by arbitrary text, numbers, lists, mappings, YAML
tags, anchors and aliases, deep nesting; unicode and control characters inserted; the text
truncated) and arbitrary text. parse_task either returns a Task with finite numbers or raises
TaskError with one line "FILE[:LINE]: ..."; any other exception is a bug. The bugs fuzzing
found stay fixed, and `deca inspect` reports a mutated file in one line.

The table-file reader's fuzzing is in tests/test_fuzz_table.py.
"""
from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compiler.errors import TaskError
from compiler.task.records import Task
from compiler.task.schema import TaskSpec
from compiler.task.load import parse_task

from _fuzz_settings import SETTINGS

ROOT = Path(__file__).resolve().parents[1]
TEXTS = {name: (ROOT / "tasks" / f"{name}.yaml").read_text(encoding="utf-8")
         for name in ("single_peg", "dual_peg")}
FILE = "fuzz.yaml"
ONE_LINE = re.compile(r"^fuzz\.yaml(:\d+)?: ")


# --- task files: the property -------------------------------------------------------------

def _finite_numbers(obj):
    """Every number in a Task (recursively through tuples, dicts and dataclasses)."""
    if isinstance(obj, bool):
        return
    if isinstance(obj, (int, float)):
        yield float(obj)
    elif isinstance(obj, dict):
        yield from _finite_numbers(list(obj.values()))
    elif isinstance(obj, (tuple, list, frozenset, set)):
        for x in obj:
            yield from _finite_numbers(x)
    elif hasattr(obj, "__dataclass_fields__"):
        for name in obj.__dataclass_fields__:
            if name not in ("lines", "text"):
                yield from _finite_numbers(getattr(obj, name))


def check_parse(text: str) -> None:
    try:
        task = parse_task(text, FILE)
    except TaskError as exc:
        msg = str(exc)
        assert ONE_LINE.match(msg), repr(msg)
        assert len(msg.splitlines()) == 1 and "\n" not in msg and "\r" not in msg, repr(msg)
        return
    assert isinstance(task, Task)
    bad = [x for x in _finite_numbers(task) if not math.isfinite(x)]
    assert not bad, f"a Task with non-finite numbers {bad[:5]}"


# --- task files: mutations ----------------------------------------------------------------

def _schema_keys() -> list:
    """Keys the schema knows (field names and aliases), for renaming one key into another."""
    from pydantic import BaseModel
    import typing
    out, todo, done = set(), [TaskSpec], set()
    while todo:
        cls = todo.pop()
        if cls in done:
            continue
        done.add(cls)
        for name, f in cls.model_fields.items():
            out.add(name)
            if f.alias:
                out.add(f.alias)
            stack = [f.annotation]
            while stack:
                ann = stack.pop()
                if isinstance(ann, type) and issubclass(ann, BaseModel):
                    todo.append(ann)
                stack.extend(typing.get_args(ann))
    return sorted(out)


KNOWN_KEYS = _schema_keys()

SPECIAL = [
    "", "~", "null", "[]", "{}", "nan", "NaN", ".nan", ".NaN", ".inf", "-.inf", "inf", "-inf",
    "1e999", "1.0e+999", "-1.0e+999", "1.0e+308", "-1.0e+308", "1.0e+200", "1.0e-320",
    "1.0e-300", str(10 ** 400), str(-10 ** 400), "0", "-0", "-1", "0.0", "1", "512", "513",
    "yes", "no", "on", "off", "true", "False", "0x1f", "010", "1_000", "1:30", "0o17",
    "2020-01-01", "'quoted'", '"a\\nb"', '"a\\u2028b"', '"\\x85"', '"b-5\\n"', '"\\t"',
    "!!int abc", "!!int ''", "!!float abc", "!!bool maybe", "!!timestamp abc",
    "!!binary '!!'", "!!python/object:os.system x", "!foo x", "!!str 3", "!!set {a}",
    "!!omap [a]", "&a 1", "*a", "&a [*a]", "&a {k: *a}", "*nowhere", "<<: {a: 1}",
    "[" * 200 + "]" * 200, "{a: " * 150 + "1" + "}" * 150, "- - - - - - - - x",
    "|\n  block", ">", "? [a]\n: b", "[1, [2, [3]]]", "{x: 1, y: [2, 3]}", "a: b: c",
    "[1, 2", "{a", "'unclosed", '"unclosed', "#", "%YAML 1.2", "---", "...", "@", "`",
    "\t", "\x00", "\x01", "\x7f", "\ufeff", "\u2028", "\ud800", "é", "😀",
]

scalar_text = st.one_of(
    st.sampled_from(SPECIAL), st.sampled_from(SPECIAL), st.sampled_from(SPECIAL),
    st.text(max_size=12),
    st.integers().map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(allow_nan=False, allow_infinity=False).map(lambda x: f"{x:.6e}"),
    st.lists(st.integers(-1000, 1000), max_size=4).map(str),
    st.dictionaries(st.sampled_from(KNOWN_KEYS + ["zz"]), st.integers(-5, 5),
                    max_size=3).map(lambda d: "{" + ", ".join(f"{k}: {v}" for k, v in
                                                              d.items()) + "}"),
)

TOKEN = re.compile(r"[^\s,\[\]{}:#]+")


def _lines(text):
    return text.split("\n")


@st.composite
def mutation(draw, text):
    """One random edit of `text`."""
    lines = _lines(text)
    kind = draw(st.sampled_from(["delete", "duplicate", "swap", "indent", "scalar", "scalar",
                                 "scalar", "key", "insert", "insert", "truncate", "line"]))
    i = draw(st.integers(0, len(lines) - 1))
    if kind == "delete":
        del lines[i]
    elif kind == "duplicate":
        lines.insert(draw(st.integers(0, len(lines))), lines[i])
    elif kind == "swap":
        j = draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "indent":
        stripped = lines[i].lstrip(" ")
        lines[i] = " " * draw(st.integers(0, 12)) + stripped
    elif kind in ("scalar", "key"):
        tokens = [(k, m) for k, line in enumerate(lines)
                  for m in TOKEN.finditer(line.split("#", 1)[0])]
        if not tokens:
            return text
        k, m = draw(st.sampled_from(tokens))
        new = draw(scalar_text if kind == "scalar" else st.sampled_from(KNOWN_KEYS))
        lines[k] = lines[k][:m.start()] + new + lines[k][m.end():]
    elif kind == "insert":
        joined = "\n".join(lines)
        at = draw(st.integers(0, len(joined)))
        junk = draw(st.one_of(st.text(min_size=1, max_size=4),
                              st.sampled_from(["\x00", "\x07", "\x1b", "\r", "\t", "\x85",
                                               "\u2028", "\ufeff", "\ud800", "😀", "ß", ":",
                                               "-", "[", "{", "'", '"', "&a ", "*a", "!!"])))
        return joined[:at] + junk + joined[at:]
    elif kind == "truncate":
        joined = "\n".join(lines)
        return joined[:draw(st.integers(0, len(joined)))]
    else:  # replace a whole line by arbitrary text
        lines[i] = draw(st.text(max_size=30))
    return "\n".join(lines)


@st.composite
def mutated_task(draw):
    text = TEXTS[draw(st.sampled_from(sorted(TEXTS)))]
    for _ in range(draw(st.integers(1, 3))):
        text = draw(mutation(text))
    return text


# --- task files: tests --------------------------------------------------------------------

def test_real_task_files_pass_the_property():
    for text in TEXTS.values():
        check_parse(text)


@settings(max_examples=1200, **SETTINGS)
@given(mutated_task())
def test_mutated_task_files_give_a_task_or_one_line_task_error(text):
    check_parse(text)


@settings(max_examples=300, **SETTINGS)
@given(st.text(max_size=200))
def test_arbitrary_text_gives_one_line_task_error(text):
    check_parse(text)


@settings(max_examples=300, **SETTINGS)
@given(st.sampled_from(sorted(TEXTS)), st.data())
def test_every_scalar_replaced_by_special_values(name, data):
    """Every scalar position of the real files, with values known to be troublesome."""
    lines = _lines(TEXTS[name])
    tokens = [(k, m) for k, line in enumerate(lines)
              for m in TOKEN.finditer(line.split("#", 1)[0])]
    k, m = data.draw(st.sampled_from(tokens))
    new = data.draw(st.sampled_from(SPECIAL))
    lines[k] = lines[k][:m.start()] + new + lines[k][m.end():]
    check_parse("\n".join(lines))


NUMBER = re.compile(r"^[-+]?[0-9.]+$")
EXTREME = ["0", "0.0", "-0.0", "1.0e-320", "-1.0e-320", "1.0e-300", "1.0e-30", "1.0e+30",
           "1.0e+154", "1.0e+200", "-1.0e+200", "1.0e+307", "-1.0e+307", "1.7e+308",
           str(10 ** 20), str(10 ** 308), str(-10 ** 308), str(10 ** 309), ".inf", ".nan"]


@settings(max_examples=300, **SETTINGS)
@given(st.sampled_from(sorted(TEXTS)), st.data())
def test_numbers_replaced_by_extreme_values(name, data):
    """A number of the real files, or two, replaced by a tiny, huge or overflowing one: a
    Task comes back with finite numbers only, or a TaskError."""
    lines = _lines(TEXTS[name])
    tokens = [(k, m) for k, line in enumerate(lines)
              for m in TOKEN.finditer(line.split("#", 1)[0]) if NUMBER.match(m.group())]
    for k, m in sorted(data.draw(st.lists(st.sampled_from(tokens), min_size=1, max_size=2,
                                          unique=True)), key=lambda t: -t[1].start()):
        new = data.draw(st.one_of(st.sampled_from(EXTREME),
                                  st.floats(allow_nan=False).map(lambda x: f"{x:.6e}")))
        lines[k] = lines[k][:m.start()] + new + lines[k][m.end():]
    check_parse("\n".join(lines))


BOMB = "a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
    f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]\n" for i in range(1, 9))

FOUND = [  # (id, text replaced in single_peg.yaml (None: the whole file), new text, message)
    ("tag_int", "mass: 0.1", "mass: !!int abc",                          # was ValueError
     r"^fuzz\.yaml:36: workpiece\.mass: cannot read 'abc' with the tag !!int; remove the tag$"),
    ("tag_int_empty", "mass: 0.1", "mass: !!int ''", r":36: workpiece\.mass: cannot read"),
    ("tag_bool", "mass: 0.1", "mass: !!bool maybe", r":36: workpiece\.mass: cannot read"),
    ("tag_timestamp", "mass: 0.1", "mass: !!timestamp abc", r":36: workpiece\.mass: cannot"),
    ("tag_python", "mass: 0.1", "mass: !!python/object:os.system x",   # ConstructorError
     r":36: workpiece\.mass: .*tag !!python/object:os\.system"),
    ("recursive_alias", "mass: 0.1", "mass: &a [*a]",                    # RecursionError
     r":36: workpiece\.mass\[0\]: recursive alias"),
    ("deep_nesting", "mass: 0.1", "mass: " + "[" * 2000 + "]" * 2000,    # RecursionError
     r"^fuzz\.yaml:36: nested more than 100 levels deep$"),
    ("alias_bomb", None, BOMB, r"more than 100000 values after expanding aliases"),  # 10^9
    ("key_newline", "friction: 0.2", '"fric\\ntion": 0.2',              # three lines
     r"^fuzz\.yaml:57: contact\.fric\\ntion: unknown key 'fric\\ntion'"),
    ("label_newline", "{vertex: a,", '{vertex: "a\\n",',                  # accepted as 'a\n'
     r":39: workpiece\.polygons\[0\]\.outline\[0\]\.vertex: .*got 'a\\n'$"),
    ("pair_newline", "marking: [1-e, b-6]", 'marking: ["1-e\\n", b-6]',   # 'reflex corner'
     r":72: goal\.marking\[0\]: '1-e\\n' is not a contact pair"),
    ("huge_coordinate", "at: [-1.0, 0.0]", "at: [-1.0e+200, 0.0]",      # area inf: accepted
     r":39: workpiece\.polygons\[0\]\.outline\[0\]\.at\[0\]: Input should be greater than "
     r"or equal to -1000000000"),
    ("huge_region", "x: [-1.5, 4.5]", "x: [-1.0e+308, 4.5]",           # -inf mm: accepted
     r":77: compile\.region\.x\[0\]: Input should be greater than or equal to -1000000000"),
    ("tiny_mass", "mass: 0.1", "mass: 1.0e-320",                         # touch_speed inf
     r":56: contact: the default touch_speed, .* overflows: give contact\.touch_speed$"),
]


@pytest.mark.parametrize("old, new, message", [c[1:] for c in FOUND], ids=[c[0] for c in FOUND])
def test_bugs_found_by_fuzzing_stay_fixed(old, new, message):
    text = TEXTS["single_peg"]
    assert old is None or old in text
    text = new if old is None else text.replace(old, new, 1)
    with pytest.raises(TaskError, match=message) as info:
        parse_task(text, FILE)
    assert len(str(info.value).splitlines()) == 1


def test_transition_written_with_the_field_name_source():
    """The schema takes `source` (the field name) as well as `from`: was a KeyError."""
    text = (TEXTS["single_peg"]
            + "  transitions:\n    - {name: t11, source: [b-5], to: [b-5, 1-e]}\n")
    assert len(parse_task(text, FILE).net_transitions) == 1


def test_aliases_still_expand():
    text = TEXTS["single_peg"].replace("pose: [2.0, 2.0, 10.0]", "pose: &p [2.0, 2.0, 10.0]")
    text = text.replace("damage_force: 50 ", "damage_force: &f 50\n  touch_speed: *f ")
    assert parse_task(text, FILE).touch_speed == 500.0     # 50 cm/s


# --- task files: the command line ---------------------------------------------------------

CLI_CASES = [
    ("mass: 0.1", "mass: !!int abc"),
    ("mass: 0.1", "mass: &a [*a]"),
    ("friction: 0.2", '"fric\\ntion": 0.2'),
    ("marking: [1-e, b-6]", "marking: [1-e, b-6"),
    ("units: {length: cm", "units: {length: km"),
    ("grid: [32, 32, 32]", "grid: [32, 32]"),
    ("pose: [2.0, 2.0, 10.0]", "pose: [2.0, 2.0, .nan]"),
    ("deca_task: 1", "deca_task: 1\n\x07"),
]


def test_cli_inspect_mutated_files(tmp_path):
    for k, (old, new) in enumerate(CLI_CASES):
        text = TEXTS["single_peg"]
        assert old in text
        path = tmp_path / f"mutant_{k}.yaml"
        path.write_text(text.replace(old, new, 1), encoding="utf-8")
        proc = subprocess.run([sys.executable, "-m", "deca", "inspect", str(path)],
                              capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert proc.returncode == 2, (new, proc.stderr)
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.splitlines()
        assert len(lines) == 1, (new, proc.stderr)
        assert lines[0].startswith(f"deca inspect: error: {path}"), lines[0]
        assert proc.stdout == ""
