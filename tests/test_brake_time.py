"""The default brake time follows the loop (compiler/synthesis/approach.py
default_brake_time) and a robot slower than the tables were compiled for is told so
(runtime/robot.py slower_than_compiled).

  formula   the dual peg's default is (reaction_time + the wrist's lag) / (pi / 4), with
            the lag computed here from the task's own numbers, 2 zeta sqrt(m / k) (the
            slower of the two axes): 21.65 ms for 3 ms, and a given brake_time is kept;
  law       for every reaction time, stiffness, damping and mass the default is at least
            BRAKE_FLOOR, grows with the reaction time, and equals the formula above the
            floor;
  warning   the default robot (2 ms interface, 1 kHz servo) is what the bundled tasks are
            compiled for; an 8 ms interface is not, and the message names the value to
            recompile with; deca run's JSON carries it.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from compiler.synthesis.approach import BRAKE_FLOOR, default_brake_time
from compiler.task.load import load_task, parse_task
from compiler.task.records import Wrist
from deca.cli import main
from runtime.robot import RobotConfig, reaction_time, slower_than_compiled

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def _lag(task) -> float:
    """s: 2 zeta / omega_n of the slower wrist axis, from the task's numbers directly."""
    w = task.wrist
    k = w.stiffness * 1e3                                      # N/mm -> N/m = kg/s^2
    kr = (w.angular_stiffness if w.angular_stiffness is not None
          else w.stiffness * task.lever ** 2) * 1e3             # kg mm^2 / s^2
    return max(2.0 * w.damping_ratio * math.sqrt(task.mass / k),
               2.0 * w.damping_ratio * math.sqrt(task.inertia / kr))


def test_the_dual_pegs_default_is_its_loop_delay_over_a_45_degree_margin():
    task = load_task(TASKS / "dual_peg.yaml")
    assert _lag(task) == pytest.approx(0.0140, abs=1e-4)     # 0.5 kg on 5 N/mm, zeta 0.7
    assert task.brake_time == pytest.approx((0.003 + _lag(task)) / (math.pi / 4), rel=1e-12)
    assert task.brake_time == pytest.approx(0.02165, abs=1e-5)


def test_a_given_brake_time_is_kept():
    path = TASKS / "dual_peg.yaml"
    text = path.read_text().replace("  damage_force: 100 ", "  brake_time: 0.04\n  damage_force: 100 ", 1)
    assert parse_task(text, str(path)).brake_time == pytest.approx(0.04, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(reaction=st.floats(1e-4, 0.05), stiffness=st.floats(0.5, 500.0),
       zeta=st.floats(0.1, 2.0), mass=st.floats(0.01, 5.0))
def test_the_default_grows_with_the_reaction_and_keeps_the_floor(reaction, stiffness, zeta,
                                                                mass):
    base = load_task(TASKS / "single_peg.yaml")
    task = dataclasses.replace(base, mass=mass, inertia=base.inertia * mass / base.mass,
                               wrist=Wrist(stiffness=stiffness, damping_ratio=zeta),
                               reaction_time=reaction)
    t = default_brake_time(task)
    assert t >= BRAKE_FLOOR
    assert t == pytest.approx(max(BRAKE_FLOOR, (reaction + _lag(task)) / (math.pi / 4)),
                              rel=1e-9)
    slower = dataclasses.replace(task, reaction_time=reaction * 1.5)
    assert default_brake_time(slower) >= t


def test_the_default_robot_is_what_the_tasks_are_compiled_for():
    for path in sorted(TASKS.glob("*.yaml")):
        assert slower_than_compiled(RobotConfig(), load_task(path)) is None, path.name
    assert reaction_time(RobotConfig()) == pytest.approx(0.003, rel=1e-12)


def test_a_slower_robot_is_told_what_to_recompile_with():
    task = load_task(TASKS / "dual_peg.yaml")
    slow = RobotConfig(latency=0.008)
    msg = slower_than_compiled(slow, task)
    assert msg is not None and "contact.reaction_time: 0.009" in msg and "21.6 ms" in msg
    assert slower_than_compiled(RobotConfig(latency=0.008, servo_rate=1000.0),
                                dataclasses.replace(task, reaction_time=0.009)) is None


def test_deca_run_reports_it(dual_table_8, capsys):
    main(["run", dual_table_8, "--speed", "37cm/s", "--angle", "30deg", "--latency", "0",
          "--t-max", "0.02", "--robot-latency", "8ms", "--json"])
    captured = capsys.readouterr()
    assert "contact.reaction_time: 0.009" in captured.err
    assert "contact.reaction_time: 0.009" in json.loads(captured.out)["reaction_warning"]
    main(["run", dual_table_8, "--speed", "37cm/s", "--angle", "30deg", "--latency", "0",
          "--t-max", "0.02", "--json"])
    assert json.loads(capsys.readouterr().out)["reaction_warning"] is None
