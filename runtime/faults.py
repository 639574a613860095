"""Sensor faults: noise, dropped and late samples, a monitor that misreads a state.

Pure (numpy only). A FaultySensor sits between the plant's sensors and the controller:

    s  = world.sense()                       the true sample (the Judge keeps using it)
    sf = faulty.filter_sample(s)             what the monitor and the controller see
    m  = faulty.filter_marking(monitor.update(sf))

Faults (SensorFaults), each counted in FaultySensor.counts when it actually happens:
  q_noise   mm std of Gaussian noise added to the sensed x and y, q_noise / lever rad to the
            angle; drawn once per sample when it is measured, so a late or repeated sample
            carries the noise it was measured with. Counted per noisy sample.
  delay     s, a constant extra age of every sample: the delivered sample is the newest one at
            least `delay` older than the current, from a FIFO that keeps only the samples
            still needed; until `delay` has passed since the first sample, the first one.
            Counted per tick on which an older sample than the current was delivered.
  dropout   probability that a tick's sample is lost: the previous delivered sample is
            delivered again (on the very first tick there is none, so nothing is lost).
  misread   probability that the recognised marking is replaced, for that tick only, by
            another marking drawn uniformly from the known markings (the monitor's own
            state is untouched).
Each fault draws from its own stream of one seeded SeedSequence, so switching one fault on
or off does not change when the others happen.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from collections import deque
from dataclasses import dataclass

import numpy as np

FAULTS = ("dropout", "delay", "misread", "q_noise")
_EPS = 1e-9              # s: sample times are sums of simulation substeps


@dataclass(frozen=True)
class SensorFaults:
    dropout: float = 0.0     # probability that a tick's sample is lost (previous one again)
    delay: float = 0.0       # s, constant extra age of every sample
    misread: float = 0.0     # probability that the recognised marking is another one
    q_noise: float = 0.0     # mm std on x, y (the angle: q_noise / lever rad)

    def __post_init__(self):
        for name in ("dropout", "misread"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Real) or isinstance(v, bool) or not math.isfinite(v) or not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v!r}")
        for name, unit in (("delay", "s"), ("q_noise", "mm")):
            v = getattr(self, name)
            if not isinstance(v, numbers.Real) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be >= 0 ({unit}), got {v!r}")

    @property
    def active(self) -> bool:
        return any(getattr(self, f) > 0 for f in FAULTS)

    def as_dict(self) -> dict:
        return {f: float(getattr(self, f)) for f in FAULTS}


class FaultySensor:
    """Applies SensorFaults to a stream of samples (anything with .t and .q, a dataclass:
    runtime.world.Sensed) and of recognised markings; seeded, so a run is reproducible."""

    def __init__(self, faults: SensorFaults, seed: int = 0, markings=(), lever: float = 1.0):
        if not isinstance(faults, SensorFaults):
            raise TypeError(f"faults must be a SensorFaults, got {type(faults).__name__}")
        if not math.isfinite(lever) or lever <= 0:
            raise ValueError(f"lever must be positive, got {lever!r}")
        self.faults, self.seed, self.lever = faults, int(seed), float(lever)
        known = []
        for m in markings:                      # unique, in a fixed order (reproducible)
            m = frozenset(m)
            if m not in known:
                known.append(m)
        self.markings = sorted(known, key=lambda m: (len(m), sorted(m)))
        if faults.misread > 0 and len(self.markings) < 2:
            raise ValueError("misread needs at least two known markings to misread between")
        self.reset()

    def reset(self):
        streams = np.random.SeedSequence([0xFA17, self.seed]).spawn(len(FAULTS))
        self._rng = {f: np.random.default_rng(s) for f, s in zip(FAULTS, streams)}
        self.counts = {f: 0 for f in FAULTS}
        self.ticks = 0                          # samples filtered
        self._fifo: deque = deque()
        self._last = None                       # the last delivered sample

    def filter_sample(self, s):
        """The sample the controller gets this tick, for the true sample s."""
        f = self.faults
        self.ticks += 1
        fresh = s
        if f.q_noise > 0:
            d = self._rng["q_noise"].normal(0.0, f.q_noise, 3) * np.array([1.0, 1.0,
                                                                           1.0 / self.lever])
            q = s.q
            fresh = dataclasses.replace(s, q=(float(q[0] + d[0]), float(q[1] + d[1]),
                                              float(q[2] + d[2])))
            self.counts["q_noise"] += 1
        out = fresh
        if f.delay > 0:
            fifo = self._fifo
            fifo.append(fresh)
            due = s.t - f.delay + _EPS
            while len(fifo) > 1 and fifo[1].t <= due:
                fifo.popleft()
            out = fifo[0]
            if out is not fresh:
                self.counts["delay"] += 1
        if f.dropout > 0:
            lost = self._rng["dropout"].random() < f.dropout
            if lost and self._last is not None:
                out = self._last
                self.counts["dropout"] += 1
        self._last = out
        return out

    def filter_marking(self, marking) -> frozenset:
        """The marking the controller acts on this tick, for the monitor's marking."""
        marking = frozenset(marking)
        p = self.faults.misread
        if p <= 0:
            return marking
        rng = self._rng["misread"]
        if rng.random() >= p:
            return marking
        others = [m for m in self.markings if m != marking]
        self.counts["misread"] += 1
        return others[int(rng.integers(len(others)))]

    def events(self) -> dict:
        """The counters of the faults that are switched on, as run events (fault_<name>)."""
        return {f"fault_{k}": int(v) for k, v in self.counts.items()
                if getattr(self.faults, k) > 0}
