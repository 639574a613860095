"""deca compile: plan, policy, tables, the table file's integrity checks, interpolation."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from compiler.compile import compile_task, control_for, recoverable_set, table_of, write_result
from compiler.errors import TableError
from compiler.synthesis.pipeline import synthesize_batch
from compiler.tables.grid import manifold_of
from compiler.tables.tablefile import read_table_file, write_table_file
from compiler.task.load import load_task
from deca.cli import main

ROOT = Path(__file__).resolve().parents[1]
SINGLE = ROOT / "tasks" / "single_peg.yaml"
DUAL = ROOT / "tasks" / "dual_peg.yaml"


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    task = load_task(SINGLE)
    result = compile_task(task, grid=(8, 8, 8))
    path = tmp_path_factory.mktemp("tables") / "single_peg.h5"
    write_result(path, result)
    return task, result, path


@pytest.fixture(scope="module")
def dual(tmp_path_factory):
    task = load_task(DUAL)
    return task, compile_task(task, grid=(6, 6, 6))


def test_single_peg_trajectory_is_the_papers(single):
    _, result, _ = single
    # §4.2: t11, t19, t15 = {b-5} -> {b-5, 1-e} -> {1-e} -> {1-e, b-6}
    assert [sorted(m) for m in result.plan.trajectory] == [
        ["b-5"], ["1-e", "b-5"], ["1-e"], ["1-e", "b-6"]]


def test_dual_peg_trajectory_starts_as_the_papers(dual):
    _, result = dual
    traj = [sorted(m) for m in result.plan.trajectory]
    # Table 3: no contact -> (a-10) -> (a-10)(e-2) -> (e-2) -> ...; e-2 is our 2-e
    assert traj[:4] == [[], ["a-10"], ["2-e", "a-10"], ["2-e"]]
    assert traj[-1] == ["a-11", "b-11"]


@pytest.mark.parametrize("which", ["single", "dual"])
def test_policy_reaches_the_goal_from_every_marking_it_covers(which, single, dual):
    task, result = (single[0], single[1]) if which == "single" else dual
    net, policy, goal = result.analysis.net, result.plan.policy, task.goal_marking
    assert policy, "empty policy"
    for start in policy:
        m, steps = start, 0
        while m != goal:
            m = net.by_name[policy[m]].target
            steps += 1
            assert steps <= len(policy), f"policy loops from {sorted(start)}"
    # a table for every marking of the policy, none for markings outside it
    assert {r.marking for r in result.tables} == set(policy)
    assert not result.plan.dead_ends


def test_interpolation_equals_the_exact_command_at_grid_nodes(single):
    """A node stores the exact command at its image on the state's manifold (grid.Manifold:
    the contact manifold, a flush state's line, a point)."""
    task, result, _ = single
    an, plan = result.analysis, result.plan
    rng = np.random.default_rng(0)
    checked = 0
    for rec in result.tables:
        table = table_of(rec)
        shape = rec.arrays["u"].shape[:3]
        axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(rec.lo, rec.hi, shape)]
        idx = rng.integers(0, shape, size=(6, 3))
        Q = np.array([[axes[k][i[k]] for k in range(3)] for i in idx])
        where = manifold_of(an.model, rec.marking, plan.support[rec.marking], task.lever)
        exact = synthesize_batch(an.model, control_for(an, plan, rec.marking, rec.transition),
                                 where.project(an.model, rec.marking, Q), task.lever,
                                 recoverable=recoverable_set(an, plan))
        for q, u, t, ok in zip(Q, exact.u, exact.t, exact.feasible):
            look = table.lookup(q)
            assert not look.clamped
            if ok:
                # float32 storage: 1e-6 in the unit vector
                np.testing.assert_allclose(look.u, u, atol=2e-6)
                checked += 1
    assert checked > 100


def test_compile_report_accuracy_meets_targets_on_the_dual_peg(dual):
    _, result = dual
    acc = result.accuracy["overall"]
    # at a 6^3 grid the median is still well below the 1 deg target of the 32^3 default
    assert acc["n"] > 500 and acc["median"] < 1.0


def test_table_file_round_trip_and_inspect(single, capsys):
    task, result, path = single
    tf = read_table_file(path, task_file=SINGLE)
    assert tf.meta["task_sha256"] == task.sha256
    assert len(tf.tables) == len(result.tables)
    for a, b in zip(tf.tables, result.tables):
        np.testing.assert_array_equal(a.arrays["u"], b.arrays["u"])
    assert main(["inspect", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["verified"] and report["task"] == "single_peg"


def _copy(path, tmp_path):
    dst = tmp_path / "copy.h5"
    shutil.copy(path, dst)
    return dst


def test_tampered_table_is_refused(single, tmp_path):
    dst = _copy(single[2], tmp_path)
    with h5py.File(dst, "r+") as f:
        u = f["tables/000/u"]
        u[0, 0, 0, 0] = u[0, 0, 0, 0] + 0.5
    with pytest.raises(TableError, match="changed since it was written"):
        read_table_file(dst)


def test_truncated_table_is_refused(single, tmp_path):
    dst = _copy(single[2], tmp_path)
    data = dst.read_bytes()
    dst.write_bytes(data[: len(data) // 2])
    with pytest.raises(TableError, match="not a deca table file|damaged|corrupt|changed"):
        read_table_file(dst)


def test_corrupted_bytes_are_refused(single, tmp_path):
    dst = _copy(single[2], tmp_path)
    data = bytearray(dst.read_bytes())
    for k in range(len(data) // 3, len(data) // 3 + 4096):   # inside the datasets
        data[k] ^= 0xA5
    dst.write_bytes(bytes(data))
    with pytest.raises(TableError):
        read_table_file(dst)


def test_foreign_file_is_refused(tmp_path):
    bad = tmp_path / "notes.h5"
    bad.write_text("not a table\n")
    with pytest.raises(TableError, match="not a deca table file"):
        read_table_file(bad)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(TableError, match="not a deca table file"):
        read_table_file(other)


def test_table_from_an_edited_task_file_is_refused(single, tmp_path):
    edited = tmp_path / "single_peg.yaml"
    edited.write_text(SINGLE.read_text() + "# an edit\n")
    with pytest.raises(TableError, match="different task file"):
        read_table_file(single[2], task_file=edited)
    assert main(["inspect", str(single[2]), "--task", str(edited)]) == 2


def test_interrupted_write_leaves_nothing(single, tmp_path):
    task, result, _ = single
    target = tmp_path / "out.h5"
    broken = [result.tables[0].__class__(frozenset(), "t1", [], (0, 0, 0), (1, 1, 1), {})]
    with pytest.raises(KeyError):
        write_table_file(target, task=task, net={}, plan={}, tables=broken, solver={}, stats={})
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_compile_cli_json(tmp_path, capsys):
    out = tmp_path / "t.h5"
    assert main(["compile", str(SINGLE), "--grid", "6", "-o", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("tables", "trajectory", "policy", "accuracy_deg", "seconds", "bytes"):
        assert key in r
    assert r["bytes"] == out.stat().st_size
    t = r["tables"][0]
    for key in ("from", "to", "grid", "feasible_fraction", "dropped"):
        assert key in t
    assert t["grid"] == [6, 6, 6]
    assert r["policy"]["b-5"] == "b-5,1-e"


def test_compile_cli_rejects_bad_options(tmp_path, capsys):
    assert main(["compile", str(SINGLE), "--grid", "1"]) == 2
    assert "--grid" in capsys.readouterr().err
