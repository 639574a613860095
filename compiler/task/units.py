"""Units: task files declare theirs; inside deca lengths are mm, angles rad, forces N.

Millimetres because the simulation (pymunk) is tuned at that scale and because the paper's
clearances are tenths of a millimetre.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

LENGTH_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
ANGLE_RAD = {"rad": 1.0, "deg": math.pi / 180.0}
FORCE_N = {"N": 1.0, "kN": 1000.0, "lbf": 4.4482216152605}
MASS_KG = {"kg": 1.0, "g": 1e-3, "lb": 0.45359237}
TIME_S = {"s": 1.0, "ms": 1e-3}
# a duration may also be in microseconds (decision times are reported in us)
MICRO = ("us", "\u00b5s")


@dataclass(frozen=True)
class Units:
    """The task file's units and their factors to deca's internal units."""

    length: str = "mm"   # task length unit; internal mm
    angle: str = "rad"   # task angle unit; internal rad
    force: str = "N"     # task force unit; internal N
    mass: str = "kg"     # task mass unit; internal kg

    @property
    def mm(self) -> float:
        return LENGTH_MM[self.length]

    @property
    def rad(self) -> float:
        return ANGLE_RAD[self.angle]

    @property
    def newton(self) -> float:
        return FORCE_N[self.force]

    @property
    def kg(self) -> float:
        return MASS_KG[self.mass]

    def q_to_internal(self, q):
        return (q[0] * self.mm, q[1] * self.mm, q[2] * self.rad)

    def q_from_internal(self, q):
        return (q[0] / self.mm, q[1] / self.mm, q[2] / self.rad)


_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z/]+)\s*$")


def parse_speed(text: str) -> float:
    """'150cm/s', '1.5 m/s', '800mm/s' -> mm/s. A bare number is refused: units are explicit."""
    m = _QUANTITY.match(text)
    if not m or "/" not in m.group(2):
        raise ValueError(f"speed '{text}' needs a unit, e.g. 150cm/s or 1.5m/s")
    length, _, time = m.group(2).partition("/")
    if length not in LENGTH_MM or time not in TIME_S:
        raise ValueError(f"unknown speed unit '{m.group(2)}' (use mm/s, cm/s or m/s)")
    return float(m.group(1)) * LENGTH_MM[length] / TIME_S[time]


def parse_angle(text: str) -> float:
    """'30deg', '0.5rad' -> rad."""
    m = _QUANTITY.match(text)
    if not m or m.group(2) not in ANGLE_RAD:
        raise ValueError(f"angle '{text}' needs a unit, e.g. 30deg or 0.5rad")
    return float(m.group(1)) * ANGLE_RAD[m.group(2)]


def parse_length(text: str) -> float:
    """'0.5mm', '0.1cm' -> mm."""
    m = _QUANTITY.match(text)
    if not m or m.group(2) not in LENGTH_MM:
        raise ValueError(f"length '{text}' needs a unit, e.g. 0.5mm")
    return float(m.group(1)) * LENGTH_MM[m.group(2)]


_NUMBER_OR_QUANTITY = re.compile(
    r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z\u00b5]*)\s*$")


def parse_time(text: str) -> float:
    """'0.004', '0.004s', '4ms', '20us' -> s. A bare number is in seconds (the command
    line's latencies have always been given so)."""
    m = _NUMBER_OR_QUANTITY.match(text)
    unit = m.group(2) if m else ""
    if not m or (unit and unit not in TIME_S and unit not in MICRO):
        raise ValueError(f"time '{text}' is not a number of seconds nor a time with a unit "
                         f"(s, ms, us)")
    if unit in MICRO:
        return float(m.group(1)) / 1e6              # 20us is 2e-05 exactly as written
    return float(m.group(1)) * TIME_S.get(unit or "s")
