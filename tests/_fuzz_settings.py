"""Hypothesis settings shared by the fuzz tests of tests/test_fuzz_task.py (task files) and
tests/test_fuzz_table.py (table files)."""
from __future__ import annotations

from hypothesis import HealthCheck

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                      HealthCheck.function_scoped_fixture])
