"""`deca compare` / `deca run` as the benchmarks call them: one subprocess, its JSON report.

Imported by the benchmark scripts next to it (run as `python benchmarks/NAME.py`, which puts
this folder on the path)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def compare(table, *extra) -> dict:
    """`deca compare TABLE --json --fresh EXTRA...`'s report (SystemExit on failure)."""
    return _deca("compare", table, "--json", "--fresh", *extra)


def run(table, *extra) -> dict:
    """`deca run TABLE --json EXTRA...`'s report: exit status 0 (inserted) or 1 (failed)."""
    return _deca("run", table, "--json", *extra, ok=(0, 1))


def _deca(command, table, *args, ok=(0,)) -> dict:
    cmd = [sys.executable, "-m", "deca", command, str(table), *args]
    print("$", " ".join(cmd[2:]), file=sys.stderr, flush=True)
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if done.returncode not in ok:
        raise SystemExit(f"deca {command} failed ({done.returncode}): {done.stderr.strip()}")
    return json.loads(done.stdout)
