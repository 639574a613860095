"""deca velocity, in-process: JSON shape, agreement of the two solvers, user errors."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from deca.cli import main

TASK = str(Path(__file__).resolve().parents[1] / "tasks" / "single_peg.yaml")


def _json(capsys, *argv):
    assert main(["velocity", TASK, *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_velocity_json_and_solvers_agree(capsys):
    args = ("--from", "b-5", "--to", "b-5,1-e", "--q", "2.0,2.0,10", "--contacts", "rows")
    ex = _json(capsys, *args)
    cl = _json(capsys, *args, "--solver", "clarabel")
    for key in ("rows", "u", "qdot", "t", "feasible", "dropped", "solver", "seconds",
                "transition", "holds_at_q", "lever"):
        assert key in ex
    assert main(["inspect", TASK, "--json"]) == 0                 # the net's name for it
    net = json.loads(capsys.readouterr().out)["transitions"]
    name = next(t["name"] for t in net if t["from"] == ["b-5"] and t["to"] == ["b-5", "1-e"])
    assert ex["transition"] == name and ex["holds_at_q"] and ex["feasible"]
    assert [r["kind"] for r in ex["rows"]] == ["enabling"] + ["disabling"] * 3
    assert ex["rows"][0]["pair"] == "1-e"
    assert abs(ex["t"] - cl["t"]) <= 1e-8                       # differential tolerance
    np.testing.assert_allclose(ex["u"], cl["u"], atol=1e-5)
    # anyone can re-solve from the printed rows: g.u >= t for every row
    G, u = np.array([r["g"] for r in ex["rows"]]), np.array(ex["u"])
    assert (G @ u >= ex["t"] - 1e-12).all()
    # g is the normalised s a W^-1, a in (1, 1, cm/rad), l in cm
    a = np.array([r["a"] for r in ex["rows"]])
    s = np.array([-r["delta"] if r["kind"] == "enabling" else r["delta"] for r in ex["rows"]])
    gu = a * [1, 1, 1 / ex["lever"]] * s[:, None]
    np.testing.assert_allclose(G, gu / np.linalg.norm(gu, axis=1, keepdims=True), atol=1e-12)
    # qdot (cm/s, cm/s, deg/s) at 1 cm/s: (x', y', l alpha'[rad/s]) = u
    qd = np.array(ex["qdot"])
    np.testing.assert_allclose([qd[0], qd[1], ex["lever"] * np.radians(qd[2])], u, atol=1e-12)


def test_velocity_text(capsys):
    assert main(["velocity", TASK, "--from", "1-e", "--to", "1-e,b-6",
                 "--q", "1.0428,3.157,1.25"]) == 0
    out = capsys.readouterr().out
    assert "t18" in out and "enabling" in out and "t = " in out


@pytest.mark.parametrize("argv, message", [
    (("--from", "b-5,z-1", "--to", "b-5", "--q", "2,2,10"), "unknown contact pair 'z-1'"),
    (("--from", "b-5", "--to", "1-e", "--q", "2,2,10"),
     r"not one transition away from \{b-5\}; place-enabled: t\d+ -> null; t\d+ -> \{b-5, 1-e\}"),   # place order
    (("--from", "b-5", "--to", "b-5,1-e", "--q", "2,2"), "must be three numbers"),
    (("--from", "b-5", "--to", "b-5,1-e", "--q", "2,x,10"), "must be three numbers"),
    (("--from", "b-5,b-6", "--to", "b-5", "--q", "2,2,10"), "not a contact state"),
])
def test_velocity_errors(capsys, argv, message):
    assert main(["velocity", TASK, *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(message, err), err


def test_velocity_keep_mode_holds_the_kept_contact(capsys):
    """--contacts keep (default): b-5 is held by eq. (12): its loss row is gone, every other
    row lies in the tangent space of b-5, and the command's normal part is the preload."""
    ex = _json(capsys, "--from", "b-5", "--to", "b-5,1-e", "--q", "2.0,2.0,10")
    assert ex["contacts"] == "keep" and ex["kept"] == ["b-5"]
    assert "b-5" not in [r["pair"] for r in ex["rows"]]
    rows = _json(capsys, "--from", "b-5", "--to", "b-5,1-e", "--q", "2.0,2.0,10",
                 "--contacts", "rows")
    a = np.array([r["a"] for r in rows["rows"] if r["pair"] == "b-5"][0])
    n = a * [1, 1, 1 / ex["lever"]]
    n /= np.linalg.norm(n)
    G = np.array([r["g"] for r in ex["rows"]])
    np.testing.assert_allclose(G @ n, 0.0, atol=1e-12)         # rows in the tangent space
    u = np.array(ex["u"])
    # the preload presses into b-5 (a.u < 0) by press / sqrt(1 + press^2) of the speed
    assert u @ n == pytest.approx(-ex["press"] / np.sqrt(1 + ex["press"] ** 2), rel=1e-9)


DUAL = str(Path(__file__).resolve().parents[1] / "tasks" / "dual_peg.yaml")


@pytest.mark.parametrize("contacts", ["keep", "rows"])
def test_velocity_rows_and_t_agree_dual_peg(capsys, contacts):
    """The issue's case: negative --q accepted; t is the maximised margin t*: every used row
    has g.u* >= t*, with equality on the active ones; the text prints the same numbers."""
    argv = ["velocity", DUAL, "--from", "2-e", "--to", "2-e,a-11", "--q", "-3.5,-6.2,27.5",
            "--contacts", contacts]
    assert main([*argv, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["q"] == [-3.5, -6.2, 27.5] and r["in_region"] and r["transition"] == "t16"
    used = [row for row in r["rows"] if row["status"] == "used"]
    assert used and used[0]["kind"] == "enabling"
    G = np.array([row["g"] for row in used])
    gs = G @ np.array(r["u_star"])
    np.testing.assert_allclose(gs, [row["g_dot_u_star"] for row in used], atol=1e-12)
    assert gs.min() == pytest.approx(r["t"], abs=1e-7) and (gs >= r["t"] - 1e-9).all()
    gu = G @ np.array(r["u"])
    assert gu.min() == pytest.approx(r["command_margin"], abs=1e-12)
    if contacts == "rows":                    # (17)-(20) as written: the command is u*
        np.testing.assert_allclose(r["u"], r["u_star"], atol=1e-12)
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "maximised: t* = max over ||u|| <= 1 of min g.u over the rows used" in out
    assert f"t*    = {r['t']:.6f}" in out and "requirement g.u >= t" not in out
    for row in r["rows"]:
        assert f"{row['g_dot_u_star']:>+10.6f}{row['g_dot_u']:>+10.6f}" in out


def test_velocity_warns_outside_region(capsys):
    assert main(["velocity", TASK, "--from", "b-5", "--to", "b-5,1-e", "--q=100,100,30"]) == 0
    out = capsys.readouterr().out
    assert "warning: q is outside the task's compile region" in out
    assert main(["velocity", TASK, "--from", "b-5", "--to", "b-5,1-e", "--q", "100,100,30",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["in_region"] is False


def test_velocity_unknown_pair_names_the_nearest(capsys):
    assert main(["velocity", DUAL, "--from", "2-x", "--to", "2-e", "--q", "-3,-6,30"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "nearest: 2-" in err and len(err) < 200, err


def test_table_file_given_as_task(dual_table_8, capsys):
    assert main(["velocity", dual_table_8, "--from", "null", "--to", "a-10", "--q",
                 "0,0,0"]) == 2
    err = capsys.readouterr().err
    assert "is a deca table file" in err and "deca run" in err and "codec" not in err
