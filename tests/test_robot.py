"""The robot servo: it ramps toward the latest arrived command at its acceleration limit,
whatever the controller's decision period and the interface delay (runtime/robot.py)."""
from __future__ import annotations

import numpy as np
import pytest

from runtime.executor import Decision
from runtime.robot import Interface, RobotConfig
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet

ACCEL = 1.0e5                # mm/s^2
SPEED = 300.0                # mm/s: reached after SPEED / ACCEL = 3 ms


class Scripted:
    """Commands +SPEED in x until t_stop, then 0 (a velocity step up, then a stop)."""

    def __init__(self, t_stop):
        self.t_stop, self.events = t_stop, {}
        self.sent = []

    def expected(self, marking):
        return None

    def decide(self, obs):
        v = (SPEED, 0.0, 0.0) if obs.t < self.t_stop else (0.0, 0.0, 0.0)
        self.sent.append((obs.t, v[0]))
        return Decision(v, None, "scripted")


@pytest.fixture(scope="module")
def tables(dual_table_8):
    return TableSet.load(dual_table_8)


def _run(tables, compute, robot_latency, t_stop=0.02):
    ctl = Scripted(t_stop)
    cfg = RunConfig(speed=SPEED, angle=0.5, t_max=0.04, latency=LatencyConfig(fixed=compute),
                    robot=RobotConfig(accel=ACCEL, latency=robot_latency))
    r = run_insertion(tables, cfg, controller=ctl)
    t = np.array(r.samples["t"])
    vx = np.array([v[0] for v in r.samples["robot_qdot"]])
    return ctl, t, vx


def _first(t, mask):
    return float(t[np.argmax(mask)]) if mask.any() else np.inf


@pytest.mark.parametrize("compute", [3e-5, 3e-3], ids=["30us", "3ms"])
@pytest.mark.parametrize("robot_latency", [0.0, 0.004], ids=["0ms", "4ms"])
def test_a_velocity_step_takes_v_over_accel(tables, compute, robot_latency):
    """The first command lands at compute + interface delay (on the next 1 ms servo cycle)
    and the robot reaches it SPEED / ACCEL = 3 ms later, for any decision period."""
    _, t, vx = _run(tables, compute, robot_latency)
    lands = np.ceil((compute + robot_latency) / 1e-3 - 1e-9) * 1e-3     # servo cycle
    start = _first(t, vx > 0.0)
    reach = _first(t, vx >= SPEED - 1e-9)
    assert start == pytest.approx(lands, abs=1.1e-3)
    assert reach - lands == pytest.approx(SPEED / ACCEL, abs=1.1e-3)


def test_a_slow_controller_brakes_as_hard_only_later(tables):
    """Deciding every 3 ms instead of every 30 us delays the stop; it does not soften it:
    from the stop command's arrival the robot is at rest after SPEED / ACCEL either way."""
    stops = {}
    for compute in (3e-5, 3e-3):
        ctl, t, vx = _run(tables, compute, 0.002)
        t_sent = next(ts for ts, v in ctl.sent if v == 0.0) + compute
        moving = np.flatnonzero((t > t_sent) & (vx > 1e-9))
        t_rest = float(t[moving[-1]]) if len(moving) else t_sent
        stops[compute] = (t_sent, t_rest - (t_sent + 0.002))
    fast, slow = stops[3e-5], stops[3e-3]
    assert slow[0] > fast[0]                                  # the slow one stops later
    for _, braking in (fast, slow):                           # ... but brakes as hard
        assert braking == pytest.approx(SPEED / ACCEL, abs=1.1e-3)


def test_the_interface_delivers_in_order_after_its_delay():
    link = Interface(0.004)
    link.send(0.000, (1.0, 0.0, 0.0))
    link.send(0.001, (2.0, 0.0, 0.0))
    assert link.latest_arrived(0.0039) is None
    assert link.latest_arrived(0.0041) == (1.0, 0.0, 0.0)
    assert link.latest_arrived(0.0100) == (2.0, 0.0, 0.0)      # the newest arrived one
    assert link.latest_arrived(0.0200) is None
