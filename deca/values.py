"""Command-line values with units, checked before any work (one line naming the option on
a bad one: compiler.errors.DecaError, exit status 2)."""
from __future__ import annotations

import math

from compiler.errors import DecaError
from compiler.task.units import parse_angle, parse_length, parse_speed, parse_time


def speed_arg(text, option="--speed") -> float:
    try:
        v = parse_speed(text)
    except ValueError as exc:
        raise DecaError(f"{option}: {exc}") from None
    if not math.isfinite(v) or v <= 0:
        raise DecaError(f"{option} {text}: must be positive")
    return v


def angle_arg(text, option="--angle") -> float:
    try:
        v = parse_angle(text)
    except ValueError as exc:
        raise DecaError(f"{option}: {exc}") from None
    if not math.isfinite(v) or abs(v) >= math.pi:
        raise DecaError(f"{option} {text}: must be between -180deg and 180deg")
    return v


def offset_arg(text, task, option="--offset") -> tuple:
    """'DX,DY' in the task's length unit (or each with its own unit) -> (mm, mm)."""
    parts = [s.strip() for s in text.split(",")]
    if len(parts) != 2 or not all(parts):
        raise DecaError(f"{option} {text}: give two values DX,DY (in {task.units.length})")
    out = tuple(_length(s, task, f"{option} {text}: '{s}' is") for s in parts)
    if not all(math.isfinite(v) for v in out):
        raise DecaError(f"{option} {text}: values must be finite")
    return out


def pose_arg(text, task, option, non_negative=False) -> tuple:
    """'DX,DY,DA' in the task's length and angle units (or each with its own unit) ->
    (mm, mm, rad)."""
    parts = [s.strip() for s in text.split(",")]
    if len(parts) != 3 or not all(parts):
        raise DecaError(f"{option} {text}: give three values DX,DY,DA (in "
                        f"{task.units.length}, {task.units.length}, {task.units.angle})")
    out = [_length(s, task, f"{option} {text}: '{s}' is") for s in parts[:2]]
    try:
        out.append(float(parts[2]) * task.units.rad)
    except ValueError:
        out.append(angle_arg(parts[2], f"{option} {text}: '{parts[2]}'"))
    if not all(math.isfinite(v) for v in out):
        raise DecaError(f"{option} {text}: values must be finite")
    if non_negative and any(v < 0 for v in out):
        raise DecaError(f"{option} {text}: half-widths must be >= 0")
    return tuple(out)


def calibration_args(args, task):
    """--calibration-error, or its x, y form --position-error (not both) -> (mm, mm, rad)."""
    if args.calibration_error is not None and args.position_error is not None:
        raise DecaError("--calibration-error and --position-error: give one of them")
    if args.position_error is not None:
        return (*offset_arg(args.position_error, task, "--position-error"), 0.0)
    if args.calibration_error is not None:
        return pose_arg(args.calibration_error, task, "--calibration-error")
    return None


def _length(text, task, what) -> float:
    """A length in the task's length unit, or with its own unit -> mm (may be inf)."""
    try:
        return float(text) * task.units.mm
    except ValueError:
        try:
            return parse_length(text)
        except ValueError:
            raise DecaError(f"{what} neither a number (in {task.units.length}) nor a "
                            f"length with a unit") from None


def probability_arg(text, option) -> float:
    try:
        v = float(text)
    except ValueError:
        raise DecaError(f"{option} {text}: give a probability between 0 and 1") from None
    if not math.isfinite(v) or not 0.0 <= v <= 1.0:
        raise DecaError(f"{option} {text}: must be between 0 and 1")
    return v


def time_arg(text, option) -> float:
    """'0.005', '0.005s', '5ms', '20us' -> s (a bare number is in s, as for --latency); >= 0."""
    try:
        v = parse_time(text)
    except ValueError:
        raise DecaError(f"{option} {text}: give a time in s, or with a unit (s, ms, us)") from None
    if not math.isfinite(v) or v < 0:
        raise DecaError(f"{option} {text}: must be >= 0")
    return v


def length_arg(text, task, option) -> float:
    """A length >= 0 in the task's length unit (or with a unit) -> mm."""
    v = _length(text, task, f"{option} {text}:")
    if not math.isfinite(v) or v < 0:
        raise DecaError(f"{option} {text}: must be >= 0")
    return v


def check_positive(value, option, allow_zero=False):
    if value is None:
        return
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise DecaError(f"{option} must be {'>= 0' if allow_zero else 'positive'}, got {value}")
