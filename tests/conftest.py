"""Fixtures shared by several test modules (built lazily, inside fixtures)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def compiled_table(tmp_path_factory):
    """compiled_table(name, n) -> path (str) of tasks/NAME.yaml compiled at an n^3 grid,
    compiled once per session for each (name, n)."""
    from compiler.compile import compile_task, write_result
    from compiler.task.load import load_task
    cache: dict = {}

    def build(name: str, n: int) -> str:
        if (name, n) not in cache:
            path = tmp_path_factory.mktemp("tables") / f"{name}_{n}.h5"
            write_result(path, compile_task(load_task(ROOT / "tasks" / f"{name}.yaml"),
                                            grid=(n, n, n)))
            cache[name, n] = str(path)
        return cache[name, n]

    return build


@pytest.fixture(scope="session")
def compiled_with_brake_time(tmp_path_factory):
    """compiled_with_brake_time(name, n, seconds) -> path (str) of tasks/NAME.yaml with
    contact.brake_time given, compiled at an n^3 grid: a scenario measured at a brake time
    other than the task's default (compiler/synthesis/approach.py default_brake_time)."""
    from compiler.compile import compile_task, write_result
    from compiler.task.load import load_task
    cache: dict = {}

    def build(name: str, n: int, seconds: float) -> str:
        key = (name, n, seconds)
        if key not in cache:
            text = (ROOT / "tasks" / f"{name}.yaml").read_text()
            text, count = re.subn(r"(?m)^contact:.*\n", lambda m: m.group(0)
                                  + f"  brake_time: {seconds!r}\n", text, count=1)
            assert count == 1 and "brake_time" not in text.split("contact:")[0]
            d = tmp_path_factory.mktemp(f"{name}_brake")
            (d / f"{name}.yaml").write_text(text)
            path = d / f"{name}_{n}.h5"
            task = load_task(d / f"{name}.yaml")
            assert task.brake_time == seconds
            write_result(path, compile_task(task, grid=(n, n, n)))
            cache[key] = str(path)
        return cache[key]

    return build


@pytest.fixture(scope="session")
def dual_table_8(compiled_table):
    """The dual peg compiled at an 8^3 grid (a few seconds)."""
    return compiled_table("dual_peg", 8)


@pytest.fixture(scope="session")
def dual_table_32(compiled_table):
    """The dual peg compiled at the task file's 32^3 grid (about 25 s on one core)."""
    return compiled_table("dual_peg", 32)


@pytest.fixture
def no_regain_brake(monkeypatch):
    """The executor without the regain brake (runtime/regain.py): each decision sees the
    part at rest. For a counterfactual measured before the brake, which also catches it:
    the rule under test alone, on and off."""
    from runtime.executor import NetController
    decide = NetController.decide

    def at_rest(self, obs):
        self._prev_pose = None
        return decide(self, obs)

    monkeypatch.setattr(NetController, "decide", at_rest)
