"""Decision-time profiles: measured once, replayed by seed, so a run is reproducible.

A controller's decision time depends on the machine and its load. Instead of letting the
wall clock of each decision delay its command (so that the same command line gives other
outcomes on a busy machine), deca measures each controller's decision time as a
distribution -- timing its `decide` on the observations of a recorded reference insertion
-- and every trial then draws its decisions' compute times from that distribution with a
generator seeded by (trial seed, controller). The profile goes into the `--json` report;
`--latency-profile FILE` replays an earlier report's profile exactly, and `--cpu-scale`
multiplies it (slower controller hardware).
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class LatencyProfile:
    """Measured decision times of one controller."""

    samples_us: tuple          # per-decision compute times, microseconds

    def stats(self) -> dict:
        v = np.asarray(self.samples_us, float)
        return {"n": int(v.size), "median": float(np.median(v)),
                "p99": float(np.percentile(v, 99)), "max": float(v.max())}

    def to_json(self) -> dict:
        return {**self.stats(), "samples_us": [float(x) for x in self.samples_us]}

    @classmethod
    def from_json(cls, d) -> "LatencyProfile":
        samples = d["samples_us"] if isinstance(d, dict) else d
        if not len(samples) or not all(float(x) >= 0 for x in samples):
            raise ValueError("a latency profile needs at least one non-negative sample")
        return cls(tuple(float(x) for x in samples))


def _stable_key(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


class DecisionClock:
    """Gives each decision its compute time (s): fixed, replayed from a profile, or the
    measured wall time -- always times cpu_scale."""

    def __init__(self, fixed: float | None = None, profile: LatencyProfile | None = None,
                 cpu_scale: float = 1.0, seed: int = 0, controller: str = ""):
        self.fixed, self.profile, self.cpu_scale = fixed, profile, float(cpu_scale)
        self._samples = None if profile is None else np.asarray(profile.samples_us) * 1e-6
        self._rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, _stable_key(controller)])
        self.mode = "fixed" if fixed is not None else ("replayed" if profile else "measured")

    def expected(self) -> float:
        """s: the typical compute time (the controller plans its lead with it)."""
        if self.fixed is not None:
            return float(self.fixed)
        if self._samples is not None:
            return float(np.median(self._samples)) * self.cpu_scale
        return 0.0

    def next(self, wall: float) -> float:
        if self.fixed is not None:
            return float(self.fixed)
        if self._samples is not None:
            return float(self._samples[self._rng.integers(len(self._samples))]) * self.cpu_scale
        return wall * self.cpu_scale


def time_decisions(controller, observations, repeats: int = 3) -> LatencyProfile:
    """Time controller.decide on each observation (repeats passes; every call a sample),
    after one untimed pass: first calls fill caches (cvxpy canonicalisation, lazily built
    discrete controls) that a real controller would fill before its loop starts."""
    for obs in observations:
        controller.decide(obs)
    out = []
    for _ in range(repeats):
        for obs in observations:
            t0 = time.perf_counter()
            controller.decide(obs)
            out.append(round((time.perf_counter() - t0) * 1e6, 3))   # to the ns: as saved
    return LatencyProfile(tuple(out))


def load_profiles(path) -> dict:
    """{controller: LatencyProfile} from an earlier `deca run/compare --json` report."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        profiles = data["latency_profile"]
        return {name: LatencyProfile.from_json(p) for name, p in profiles.items()}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a report with a latency_profile "
                         f"({type(exc).__name__}: {exc})") from None
