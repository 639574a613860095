"""Durations on the command line (compiler/task/units.py parse_time, deca/values.py
time_arg): seconds bare or with s, ms or us (decision times are reported in us)."""
from __future__ import annotations

import pytest
from hypothesis import given, strategies as st

from compiler.errors import DecaError
from compiler.task.units import parse_time
from deca.values import time_arg


def test_each_unit():
    assert parse_time("0.004") == 0.004
    assert parse_time("4ms") == 0.004
    assert parse_time("1 s") == 1.0
    assert parse_time("20us") == 2e-05          # exactly what --latency 2e-5 gives
    assert parse_time("20 \u00b5s") == 2e-05


@given(st.integers(0, 10**6))
def test_microseconds_are_the_decimal_seconds(n):
    assert parse_time(f"{n}us") == float(f"{n}e-6")


def test_an_unknown_unit_names_the_option():
    with pytest.raises(DecaError, match=r"--latency 3min: .*\(s, ms, us\)"):
        time_arg("3min", "--latency")
    with pytest.raises(DecaError, match="must be >= 0"):
        time_arg("-1ms", "--robot-latency")
