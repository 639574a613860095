"""A task that starts in contact (the single peg, {b-5} at Table 1's pose) is recognised in
it from the first decision by both monitors, and the controller acts on that state's plan.

Before: pymunk makes no arbiter for a part put down exactly on a surface (gap 0), so the
contact monitor saw no contact at t = 0; the wrench monitor saw no force and chose null;
the executor then held still until the time ran out (issue 13)."""
from __future__ import annotations

import pytest

from runtime.run import MonitorConfig, RunConfig, run_insertion
from runtime.tableset import TableSet


@pytest.mark.parametrize("monitor", ["contact", "wrench"])
def test_a_start_in_contact_is_recognised(compiled_table, monitor):
    ts = TableSet.load(compiled_table("single_peg", 8))
    start = frozenset({"b-5"})
    assert ts.initial == start
    seen = []

    class Spy:
        def __init__(self, inner):
            self.inner, self.events = inner, inner.events

        def decide(self, obs):
            d = self.inner.decide(obs)
            seen.append((obs.t, obs.marking, d.transition))
            return d

        def expected(self, marking):
            return self.inner.expected(marking)

    from runtime.run import build_controller, setup_of
    cfg = RunConfig(speed=370.0, seed=0, t_max=0.05, monitor=MonitorConfig(kind=monitor))
    ctl = Spy(build_controller("table", setup_of(ts), cfg, 0.003))
    r = run_insertion(ts, cfg, controller=ctl)
    t0, m0, tr0 = seen[0]
    assert t0 == 0.0 and m0 == start
    assert tr0 == ts.policy[start], "the first command is the plan's first transition"
    # the recognised state is the start's over the first 2 ms (no null at t = 0)
    assert all(m == start for t, m, _ in seen if t <= 0.002)
    # and the part moved along the plan (sliding on surface 5 toward the hole), not a hold
    q = r.samples["q"]
    assert abs(q[-1][0] - q[0][0]) > 1.0, "moved more than 1 mm in 50 ms at 37 cm/s"
    # every decision made in the start state follows its plan
    assert all(tr == ts.policy[start] for _, m, tr in seen if m == start)
