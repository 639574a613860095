"""Work units anywhere, nothing lost: the journal, Ctrl-C, a killed worker, a Dask cluster,
and a `deca compare` / `deca compile` killed part-way and run again."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from compiler.engine import Interrupted, Journal, UnitFailed, run_units, unit_key

ROOT = Path(__file__).resolve().parents[1]
# SIGINT back to Python's handler: a suite started from a background job (`cmd &` in a
# script) inherits SIGINT ignored, and the Ctrl-C test's interrupt would then do nothing
DECA = [sys.executable, "-c", "import signal, sys; signal.signal(signal.SIGINT, "
        "signal.default_int_handler); from deca.cli import main; sys.exit(main())"]


def square(unit):
    """A unit that records each call (one line per call in unit['log'])."""
    with open(unit["log"], "a") as fh:
        fh.write(f"{unit['x']}\n")
    return {"x": unit["x"], "y": unit["x"] ** 2}


def dies_once(unit):
    """Kills its own worker process the first time it runs for x == 3."""
    marker = Path(unit["marker"])
    if unit["x"] == 3 and not marker.exists():
        marker.write_text("died")
        os._exit(1)
    return unit["x"] * 10


def always_dies(unit):
    os._exit(1)


def _calls(log):
    return Path(log).read_text().split() if Path(log).exists() else []


def test_unit_keys_are_stable_and_content_addressed():
    a = {"x": 1, "table": "t.h5", "config": {"speed": 370.0}}
    assert unit_key(a) == unit_key(dict(reversed(list(a.items()))))
    assert unit_key(a) != unit_key({**a, "x": 2})
    # a set (also of sets) is keyed as its elements sorted by their canonical JSON, not in
    # its iteration order (which changes with PYTHONHASHSEED)
    sets = {"m": {frozenset({"b-5", "c-5"}), frozenset({"a-1"}), frozenset()}}
    assert unit_key(sets) == unit_key({"m": [["a-1"], ["b-5", "c-5"], []]})
    with pytest.raises(TypeError):
        unit_key({"x": object()})


@pytest.mark.parametrize("workers", [1, 2])
def test_results_in_order_and_a_second_run_reuses_the_journal(tmp_path, workers):
    log = tmp_path / "log"
    units = [{"x": x, "log": str(log)} for x in range(7)]
    j = Journal(tmp_path / "j")
    first = run_units(square, units, workers=workers, journal=j)
    assert [r["y"] for r in first] == [x * x for x in range(7)]
    assert len(j) == 7 and len(_calls(log)) == 7
    again = run_units(square, units, workers=workers, journal=j)
    assert again == first and len(_calls(log)) == 7         # nothing ran twice


def test_ctrl_c_keeps_finished_units_and_the_rerun_does_the_rest(tmp_path):
    log = tmp_path / "log"
    units = [{"x": x, "log": str(log)} for x in range(6)]
    j = Journal(tmp_path / "j")

    def stop_after_three(done, total, resumed):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted) as info:
        run_units(square, units, journal=j, progress=stop_after_three)
    assert (info.value.done, info.value.total) == (3, 6) and len(j) == 3
    seen = []
    out = run_units(square, units, journal=j, progress=lambda d, t, r: seen.append((d, r)))
    assert [r["y"] for r in out] == [x * x for x in range(6)]
    assert seen[0] == (3, 3)                                 # resumed with 3 done
    assert sorted(map(int, _calls(log))) == [0, 1, 2, 3, 4, 5]   # each unit ran once


def test_a_corrupt_journal_entry_is_recomputed(tmp_path):
    log = tmp_path / "log"
    units = [{"x": x, "log": str(log)} for x in range(3)]
    j = Journal(tmp_path / "j")
    run_units(square, units, journal=j)
    (j.path / f"{unit_key(units[1])}.pkl").write_bytes(b"\x80garbage")
    out = run_units(square, units, journal=j)
    assert [r["y"] for r in out] == [0, 1, 4] and len(_calls(log)) == 4


def test_a_killed_worker_is_retried_on_a_fresh_pool(tmp_path):
    units = [{"x": x, "marker": str(tmp_path / "m")} for x in range(6)]
    assert run_units(dies_once, units, workers=2) == [x * 10 for x in range(6)]
    assert (tmp_path / "m").exists()


def test_a_unit_that_always_kills_its_worker_fails_after_the_retries(tmp_path):
    with pytest.raises(UnitFailed):
        run_units(always_dies, [{"x": 1}], workers=2, retries=1)


# --- a Dask LocalCluster: the same results as the local run --------------------------------

@pytest.fixture(scope="module")
def local_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40)
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_compile_on_a_dask_cluster_equals_the_local_compile(local_cluster):
    from compiler.compile import compile_task
    from compiler.task.load import load_task
    task = load_task(ROOT / "tasks" / "single_peg.yaml")
    local = compile_task(task, grid=(8, 8, 8), workers=1)
    remote = compile_task(task, grid=(8, 8, 8), cluster=local_cluster)
    assert len(local.tables) == len(remote.tables)
    for a, b in zip(local.tables, remote.tables):
        assert (a.marking, a.transition, a.lo, a.hi) == (b.marking, b.transition, b.lo, b.hi)
        for name in a.arrays:
            np.testing.assert_array_equal(a.arrays[name], b.arrays[name], err_msg=name)


def test_a_sweep_on_a_dask_cluster_equals_the_local_sweep(local_cluster, dual_table_8):
    from runtime.sweep import SweepGrid, sweep
    args = (dual_table_8, SweepGrid(("table", "online-exact"), (370.0,), (np.radians(30.0),), 2, 0))
    from runtime.run import LatencyConfig, RunConfig
    base = RunConfig(latency=LatencyConfig(fixed=2e-5), t_max=0.3)   # reproducible outcomes
    local = sweep(*args, base, workers=1)
    remote = sweep(*args, base, cluster=local_cluster)
    keys = ("controller", "seed", "success", "cause", "time_s", "peak_force_n", "trace")
    assert [{k: t[k] for k in keys} for t in local] == [{k: t[k] for k in keys} for t in remote]


# --- the command line, killed part-way and run again ------------------------------------

def _deca(*args, cwd):
    return subprocess.Popen([*DECA, *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _kill_when(proc, ready, timeout=120.0):
    t0 = time.time()
    while not ready():
        if proc.poll() is not None:
            pytest.fail(f"finished before it could be killed: {proc.communicate()}")
        if time.time() - t0 > timeout:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)              # the command and its workers
    proc.wait()


def test_compare_killed_part_way_resumes_and_matches_an_uninterrupted_run(tmp_path,
                                                                          dual_table_8):
    opts = ["compare", dual_table_8, "--speeds", "37cm/s", "--angles", "30deg",
            "--controllers", "table", "--trials", "6", "--workers", "1",
            "--latency", "2e-5", "--t-max", "0.3", "--json"]
    journal_dirs = lambda: list((tmp_path / ".deca").glob("compare-*/*.pkl"))
    proc = _deca(*opts, cwd=tmp_path)
    _kill_when(proc, lambda: len(journal_dirs()) >= 2)
    kept = len(journal_dirs())
    assert 2 <= kept < 6
    again = subprocess.run([*DECA, *opts], cwd=tmp_path,
                           capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"resuming: {kept} of 6 trials" in again.stderr
    assert not (tmp_path / ".deca").exists()        # journal removed once reported
    fresh = subprocess.run([*DECA, *opts], cwd=tmp_path,
                           capture_output=True, text=True)
    a, b = json.loads(again.stdout)["results"], json.loads(fresh.stdout)["results"]
    for key in ("success_rate", "trials", "median_time_s", "median_peak_force_n", "causes"):
        assert a[0][key] == b[0][key], key


_COMPILE_WITH_JOURNAL = """
import json, sys
from compiler.compile import compile_task
from compiler.engine import Journal
from compiler.task.load import load_task
seen = []
compile_task(load_task(sys.argv[1]), grid=(8, 8, 8), journal=Journal(sys.argv[2]),
             progress=lambda stage, done, total: seen.append((stage, done, total)))
first = next(s for s in seen if s[0] == "tables")
print(json.dumps({"resumed": first[1], "total": first[2]}))
"""


def test_unit_keys_do_not_depend_on_the_hash_seed(tmp_path):
    """A compile's journal is reused by a process with another PYTHONHASHSEED: every table
    unit (markings, the recoverable set, the pairs) is canonical, so its key is too."""
    task, journal = str(ROOT / "tasks" / "dual_peg.yaml"), tmp_path / "journal"
    runs = []
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run([sys.executable, "-c", _COMPILE_WITH_JOURNAL, task, str(journal)],
                             env=env, capture_output=True, text=True, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        runs.append((json.loads(out.stdout), sorted(p.name for p in journal.glob("*.pkl"))))
    (first, keys_1), (second, keys_2) = runs
    assert first["resumed"] == 0 and len(keys_1) == first["total"] > 1
    assert second == {"resumed": first["total"], "total": first["total"]}   # K = N
    assert keys_2 == keys_1                     # nothing recomputed under another key


def test_table_unit_keys_follow_every_input():
    """A changed task text, grid box or block gives a new key (the journal never answers
    for other inputs); building the same unit from differently ordered sets does not."""
    from compiler.compile import TableUnit
    from compiler.model.petri import Transition
    from compiler.tables.grid import GridSpec

    class T:
        text, path = "task: x", "x.yaml"

    outgoing = [Transition("t1", frozenset({"b-5"}), frozenset({"b-5", "c-5"}), "c-5", 1)]
    grid = GridSpec((0.0, 0.0, -0.1), (1.0, 2.0, 0.1), (4, 4, 4))
    reach = [frozenset({"b-5", "c-5"}), frozenset({"b-5"}), frozenset()]

    def unit(task=T, grid=grid, x_range=(0, 2), reach=reach, pairs=("c-5", "b-5")):
        return TableUnit.make(task, {"b-5"}, "t1", outgoing, grid, x_range, reach, pairs)

    base = unit_key(unit())
    assert unit_key(unit(reach=list(reversed(reach)), pairs=("b-5", "c-5"))) == base
    assert unit().recoverable == ((), ("b-5",), ("b-5", "c-5"))

    class Edited(T):
        text = "task: y"

    assert unit_key(unit(task=Edited)) != base
    assert unit_key(unit(grid=GridSpec((0.0, 0.0, -0.1), (1.0, 2.5, 0.1), (4, 4, 4)))) != base
    assert unit_key(unit(x_range=(2, 4))) != base


def test_compile_killed_part_way_resumes_to_the_same_table(tmp_path):
    from compiler.tables.tablefile import read_table_file
    task = str(ROOT / "tasks" / "dual_peg.yaml")
    out = tmp_path / "dual.h5"
    opts = ["compile", task, "--grid", "10", "-o", str(out), "--workers", "1"]
    partial = tmp_path / "dual.h5.partial"
    proc = _deca(*opts, cwd=tmp_path)
    _kill_when(proc, lambda: len(list(partial.glob("*.pkl"))) >= 3)
    kept = len(list(partial.glob("*.pkl")))
    assert kept >= 3 and not out.exists()
    again = subprocess.run([*DECA, *opts], cwd=tmp_path,
                           capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"resuming: {kept} of" in again.stderr and not partial.exists()
    ref = tmp_path / "ref.h5"
    subprocess.run([*DECA, *opts[:-4], "-o", str(ref)],
                   cwd=tmp_path, check=True, capture_output=True)
    a, b = read_table_file(out), read_table_file(ref)
    assert len(a.tables) == len(b.tables)
    for ra, rb in zip(a.tables, b.tables):
        for name in ra.arrays:
            np.testing.assert_array_equal(ra.arrays[name], rb.arrays[name], err_msg=name)


def test_ctrl_c_on_a_local_pool_reports_what_was_kept_and_exits_130(tmp_path, dual_table_8):
    opts = ["compare", dual_table_8, "--speeds", "37cm/s", "--angles", "30deg",
            "--controllers", "table", "--trials", "12", "--workers", "2",
            "--latency", "2e-5", "--t-max", "0.3"]
    kept = lambda: list((tmp_path / ".deca").glob("compare-*/*.pkl"))
    proc = _deca(*opts, cwd=tmp_path)
    t0 = time.time()
    while len(kept()) < 2 and proc.poll() is None and time.time() - t0 < 120:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)               # Ctrl-C reaches the whole group
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted:" in err and "run the same command again" in err
    assert "Traceback" not in err                     # workers ignore SIGINT, parent reports
    n = len(kept())
    assert f"{n} of 12 trials done" in err
    again = subprocess.run([*DECA, *opts], cwd=tmp_path, capture_output=True, text=True)
    assert again.returncode == 0 and f"resuming: {n} of 12 trials" in again.stderr
