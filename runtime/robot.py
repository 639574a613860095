"""The robot as a control engineer would model it: a velocity servo behind an interface.

An industrial arm's velocity servo runs at its own rate (1 kHz here by default) and, in
every servo cycle, tracks the latest command that has *arrived*, ramping the velocity
toward it within its acceleration limit in continuous time (runtime/world.py ramps in every
physics substep). How often and how late a controller decides changes when a command takes
effect, never how hard the robot can brake.

Between the controller and the servo sits the interface: a command sent at t reaches the
servo at t + latency. Real streaming interfaces add 1-8 ms (1 kHz torque interfaces about
1 ms, 500 Hz position/velocity streaming 2-4 ms, 250 Hz streaming 4-8 ms); the default,
2 ms, is one cycle of a 500 Hz interface.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

DEFAULT_ROBOT_LATENCY = 0.002   # s: one cycle of a 500 Hz streaming interface


@dataclass(frozen=True)
class RobotConfig:
    servo_rate: float = 1000.0      # Hz: the servo reads the latest arrived command this often
    accel: float = 2.0e5            # mm/s^2: acceleration limit of the commanded velocity,
    #                                 in ||(x'', y'', l alpha'')||
    latency: float = DEFAULT_ROBOT_LATENCY   # s: interface delay, command sent -> servo

    def check(self):
        if not self.servo_rate > 0:
            raise ValueError(f"servo rate must be positive, got {self.servo_rate} Hz")
        if not self.accel > 0:
            raise ValueError(f"robot acceleration must be positive, got {self.accel} mm/s^2")
        if not self.latency >= 0:
            raise ValueError(f"robot latency must be >= 0, got {self.latency} s")


def reaction_time(robot: RobotConfig) -> float:
    """s: how long the robot keeps its last command after a contact -- its interface delay
    and one servo cycle (a task's contact.reaction_time, for which its tables are compiled)."""
    return robot.latency + 1.0 / robot.servo_rate


def slower_than_compiled(robot: RobotConfig, task) -> str | None:
    """A warning when `robot` reacts more slowly than the task's tables were compiled for
    (their default brake time follows contact.reaction_time: approach.default_brake_time),
    else None. 2 % of slack for rounding in the task file."""
    have = reaction_time(robot)
    if have <= task.reaction_time * 1.02:
        return None
    return (f"this robot reacts in {have * 1e3:.1f} ms ({robot.latency * 1e3:g} ms interface + "
            f"{1e3 / robot.servo_rate:g} ms servo cycle), the tables were compiled for "
            f"contact.reaction_time {task.reaction_time * 1e3:g} ms (brake time "
            f"{task.brake_time * 1e3:.1f} ms): landings may overshoot the touch speed; "
            f"recompile with contact.reaction_time: {have:.4g}")


class Interface:
    """Commands in flight between the controller and the servo (FIFO: they arrive in the
    order sent, since every command has the same interface delay)."""

    def __init__(self, latency: float):
        self.latency = float(latency)
        self._flight: deque = deque()

    def send(self, t_sent: float, qdot) -> None:
        self._flight.append((t_sent + self.latency, tuple(qdot)))

    def latest_arrived(self, t: float):
        """The newest command that has arrived by t (None if none arrived since last asked)."""
        latest = None
        while self._flight and self._flight[0][0] <= t + 1e-12:
            latest = self._flight.popleft()[1]
        return latest
