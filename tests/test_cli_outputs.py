"""Output paths (--plot, --gif, --graph, -o) are refused before any work: one line, exit 2,
nothing written anywhere (deca/outputs.py)."""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from compiler.errors import DecaError
from deca.cli import main
from deca.outputs import FIGURE, check_output

ROOT = Path(__file__).resolve().parents[1]


def _refused(capsys, argv, message, limit_s=5.0):
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < limit_s          # refused before the work, not after
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert cap.out == "" and len(lines) == 1, cap.err
    assert lines[0].startswith(f"deca {argv[0]}: error:") and message in lines[0], lines[0]
    return lines[0]


def _listing(path: Path):
    return sorted(p.name for p in path.iterdir())


@pytest.mark.parametrize("name, message", [
    ("x.txt", "use a .png, .svg or .pdf file name"),
    ("", "is a directory"),
])
def test_check_output_unit(tmp_path, name, message):
    with pytest.raises(DecaError, match=message):
        check_output(str(tmp_path / name) if name else str(tmp_path), FIGURE, "--plot")
    assert _listing(tmp_path) == []


def test_check_output_leaves_nothing(tmp_path):
    assert check_output(str(tmp_path / "a.png"), FIGURE, "--plot") == tmp_path / "a.png"
    assert _listing(tmp_path) == []                     # its probe file is removed
    f = tmp_path / "old.png"
    f.write_bytes(b"kept")
    check_output(str(f), FIGURE, "--plot")
    assert f.read_bytes() == b"kept"                    # an existing file is not truncated
    check_output(str(tmp_path / "new" / "deep" / "t.h5"), (".h5",), "-o", make_parents=True)
    assert _listing(tmp_path) == ["old.png"]


def test_check_output_proc():
    with pytest.raises(DecaError, match="cannot write"):
        check_output("/proc/x.png", FIGURE, "--plot")


@pytest.fixture(scope="module")
def table(dual_table_8):
    return dual_table_8


@pytest.mark.parametrize("flag, value, message", [
    ("--plot", "/proc/x.png", "--plot /proc/x.png: cannot write in /proc"),
    ("--plot", "DIR", "is a directory"),
    ("--gif", "/proc/x.gif", "--gif /proc/x.gif: cannot write"),
    ("--gif", "DIR", "is a directory"),
])
def test_run_outputs_refused_first(table, tmp_path, capsys, flag, value, message):
    value = value.replace("DIR", str(tmp_path))
    _refused(capsys, ["run", table, "--speed", "37cm/s", flag, value], message)
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("value, message", [
    ("/proc/x.png", "cannot write in /proc"),
    ("DIR", "is a directory"),
])
def test_compare_plot_refused_first(table, tmp_path, capsys, monkeypatch, value, message):
    monkeypatch.chdir(tmp_path)                          # .deca/ would be made here
    _refused(capsys, ["compare", table, "--trials", "50", "--plot",
                      value.replace("DIR", str(tmp_path))], message)
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("value, message", [
    ("DIR", "is a directory; give a file name"),
    ("/proc/x.h5", "-o /proc/x.h5: cannot write in /proc"),
    ("DIR/x.txt", "use a .h5 or .hdf5 file name"),
])
def test_compile_output_refused_first(tmp_path, capsys, monkeypatch, value, message):
    """No compile work, no OUTPUT.partial/ beside a directory, nothing in the cwd either."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    value = value.replace("DIR", str(tmp_path / "out"))
    line = _refused(capsys, ["compile", str(ROOT / "tasks" / "single_peg.yaml"), "-o", value],
                    message)
    assert ".partial" not in line
    assert _listing(tmp_path) == ["out"] and _listing(tmp_path / "out") == []


def test_table_given_as_task(dual_table_8, capsys):
    _refused(capsys, ["compile", dual_table_8], "is a deca table file (written by deca compile)")
