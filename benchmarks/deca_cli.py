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


def compile_for_reaction(table, reaction_s: float, out_dir) -> str:
    """The task inside TABLE compiled again for a robot that reacts in `reaction_s` s
    (contact.reaction_time; the default brake time follows it): the new table's path."""
    import re

    from runtime.tableset import TableSet
    task = TableSet.load(table).task
    text = re.sub(r"(?m)^  reaction_time:.*\n", "", task.text)
    text, n = re.subn(r"(?m)^contact:.*\n", lambda m: m.group(0)
                      + f"  reaction_time: {reaction_s:.6g}\n", text, count=1)
    if n != 1:
        raise SystemExit(f"{table}: no contact section in its task file")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = f"{task.name}_reaction_{reaction_s * 1e3:g}ms"
    src, out = out_dir / f"{name}.yaml", out_dir / f"{name}.h5"
    src.write_text(text)
    cmd = [sys.executable, "-m", "deca", "compile", str(src), "-o", str(out)]
    print("$", " ".join(cmd[2:]), file=sys.stderr, flush=True)
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        raise SystemExit(f"deca compile failed ({done.returncode}): {done.stderr.strip()}")
    return str(out)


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
