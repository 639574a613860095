"""Fixtures shared by several test modules (built lazily, inside fixtures)."""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def dual_table_8(tmp_path_factory):
    """The dual peg compiled at an 8^3 grid (a few seconds): path as str."""
    from compiler.compile import compile_task, write_result
    from compiler.task import load_task
    task = load_task(ROOT / "tasks" / "dual_peg.yaml")
    path = tmp_path_factory.mktemp("tables") / "dual_peg.h5"
    write_result(path, compile_task(task, grid=(8, 8, 8)))
    return str(path)
