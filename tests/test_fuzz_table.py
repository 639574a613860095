"""Property-based fuzzing of the table-file reader (issue 7).

Table files: a small compiled table with bytes flipped, truncated, garbage appended, its
HDF5 structure edited, or replaced by a foreign file. read_table_file either returns the
original contents or raises TableError with one line naming the path.

The task-file loader's fuzzing is in tests/test_fuzz_task.py.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from compiler.errors import DecaError, TableError

from _fuzz_settings import SETTINGS


@pytest.fixture(scope="module")
def table(compiled_table):
    """(path, bytes, TableFile) of the single peg compiled at an 8^3 grid."""
    from compiler.tables.tablefile import read_table_file
    path = Path(compiled_table("single_peg", 8))
    return path, path.read_bytes(), read_table_file(path)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz_tables")


def _same_contents(a, b) -> bool:
    if (a.meta != b.meta or a.task_text != b.task_text or a.net != b.net or a.plan != b.plan
            or len(a.tables) != len(b.tables)):
        return False
    for x, y in zip(a.tables, b.tables):
        if (x.marking, x.transition, x.rows, x.lo, x.hi) != (y.marking, y.transition, y.rows,
                                                             y.lo, y.hi):
            return False
        for name in x.arrays:
            if not np.array_equal(x.arrays[name], y.arrays[name], equal_nan=True):
                return False
    return True


def check_read(path: Path, original) -> None:
    """read_table_file(path) returns the original contents or raises a one-line TableError
    naming the path."""
    from compiler.tables.tablefile import read_table_file
    try:
        tf = read_table_file(path)
    except TableError as exc:
        msg = str(exc)
        assert isinstance(exc, DecaError) and exc.exit_code == 2
        assert str(path) in msg, msg
        assert len(msg.splitlines()) == 1, repr(msg)
        return
    assert original is not None, "a foreign file was accepted"
    assert _same_contents(tf, original), "a modified table file was accepted with changed contents"


offsets = st.one_of(st.integers(0, 4095), st.integers(0, 2 ** 31), st.floats(0, 1))


def _offset(raw, size):
    if isinstance(raw, float):
        return min(int(raw * size), size - 1)
    return raw % size


@settings(max_examples=200, **SETTINGS)
@given(st.lists(st.tuples(offsets, st.integers(1, 255)), min_size=1, max_size=8))
def test_flipped_bytes(table, workdir, flips):
    path, data, original = table
    data = bytearray(data)
    for raw, mask in flips:
        data[_offset(raw, len(data))] ^= mask
    dst = workdir / "flipped.h5"
    dst.write_bytes(bytes(data))
    check_read(dst, original)


@settings(max_examples=100, **SETTINGS)
@given(st.one_of(st.integers(0, 4096), st.floats(0, 1)))
def test_truncated(table, workdir, cut):
    path, data, original = table
    n = cut if isinstance(cut, int) else int(cut * len(data))
    n = min(n, len(data) - 1)
    dst = workdir / "truncated.h5"
    dst.write_bytes(data[:n])
    check_read(dst, original)


@settings(max_examples=30, **SETTINGS)
@given(st.binary(min_size=1, max_size=4096))
def test_garbage_appended(table, workdir, junk):
    path, data, original = table
    dst = workdir / "appended.h5"
    dst.write_bytes(data + junk)
    check_read(dst, original)


@settings(max_examples=40, **SETTINGS)
@given(st.binary(max_size=2048))
@example(b"")
@example(b"\x89HDF\r\n\x1a\n")
@example(b"\x89HDF\r\n\x1a\n" + b"\x00" * 2000)
def test_non_hdf5_file(workdir, junk):
    dst = workdir / "foreign.h5"
    dst.write_bytes(junk)
    check_read(dst, None)


# structural edits with h5py: each removes or retypes one part of a valid table file
EDITS = [
    ("del_attr", "format"), ("del_attr", "format_version"), ("del_attr", "content_sha256"),
    ("del_attr", "task_sha256"), ("del_attr", "lever_mm"), ("del_attr", "task_name"),
    ("del_attr", "attrs_sha256"), ("set_attr", "attrs_sha256", "0" * 64),
    ("set_attr", "attrs_sha256", np.arange(2)), ("set_attr", "extra", "added"),
    ("set_attr", "stats", "{}"), ("set_attr", "format_version", 2),
    ("set_attr", "format_version", "two"), ("set_attr", "format_version", 1.5),
    ("set_attr", "format_version", np.arange(3)), ("set_attr", "content_sha256", 5),
    ("set_attr", "content_sha256", np.arange(2)), ("set_attr", "lever_mm", "long"),
    ("set_attr", "lever_mm", 1e9), ("set_attr", "task_name", 7), ("set_attr", "format", 1),
    ("del", "task/yaml"), ("del", "net/json"), ("del", "plan"), ("del", "tables"),
    ("del", "tables/000"), ("del", "tables/000/u"), ("del", "tables/000/feasible"),
    ("replace", "task/yaml", np.arange(4)), ("replace", "net/json", "not json"),
    ("replace", "plan/json", np.float64(1.0)), ("replace", "tables", "a dataset"),
    ("replace", "tables/000/u", np.zeros(3)), ("replace", "tables/000/feasible", "x"),
    ("table_attr", "marking", "not json"), ("table_attr", "rows", 3),
    ("table_attr", "lo", np.arange(3)), ("del_table_attr", "hi"),
]


@pytest.mark.parametrize("edit", EDITS, ids=[f"{e[0]}-{e[1]}" for e in EDITS])
def test_structurally_edited_table_file(table, tmp_path, edit):
    import h5py
    path, data, original = table
    dst = tmp_path / "edited.h5"
    shutil.copy(path, dst)
    with h5py.File(dst, "r+") as f:
        op, name, *value = edit
        if op == "del_attr":
            del f.attrs[name]
        elif op == "set_attr":
            f.attrs[name] = value[0]
        elif op == "del":
            del f[name]
        elif op == "replace":
            del f[name]
            f[name] = value[0]
        elif op == "table_attr":
            f["tables/000"].attrs[name] = value[0]
        else:
            del f["tables/000"].attrs[name]
    check_read(dst, original)


def test_hdf5_without_deca_attributes(tmp_path):
    import h5py
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w"):
        pass
    check_read(empty, None)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["task/yaml"] = "deca_task: 1\n"
        f["tables/000/u"] = np.zeros((2, 2, 2, 2))
        f.attrs["format_version"] = 2
    check_read(other, None)
    folder = tmp_path / "folder.h5"
    folder.mkdir()
    check_read(folder, None)
