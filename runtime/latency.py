"""Decision-time profiles: measured once, replayed by seed, so a run is reproducible.

A controller's decision time depends on the machine and its load. Instead of letting the
wall clock of each decision delay its command (so that the same command line gives other
outcomes on a busy machine), deca measures each controller's decision time as a
distribution -- timing its `decide` on the observations of a recorded reference insertion
-- and every trial then draws its decisions' compute times from that distribution with a
generator seeded by (trial seed, controller).

The draw is per contact state: a decision in state m takes a time drawn from the samples
measured in m (all samples when m was never seen). Decision time depends on the state --
an online solver's relaxation is exponential in the rows of a state, and one dual-peg
state costs ~100 ms where the median is ~2 ms -- so drawing from the pooled distribution
would put that tail into states where it never occurs (measured: 30 % of online trials
drew a 100 ms decision somewhere, mostly during the free approach). The profile goes into the `--json` report;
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
    states: tuple = ()         # the contact state of each sample (state_key), or ()

    def stats(self) -> dict:
        v = np.asarray(self.samples_us, float)
        return {"n": int(v.size), "median": float(np.median(v)),
                "p99": float(np.percentile(v, 99)), "max": float(v.max())}

    def to_json(self) -> dict:
        return {**self.stats(), "samples_us": [float(x) for x in self.samples_us],
                "states": list(self.states)}

    @classmethod
    def from_json(cls, d) -> "LatencyProfile":
        samples = d["samples_us"] if isinstance(d, dict) else d
        states = tuple(d.get("states", ())) if isinstance(d, dict) else ()
        if not len(samples) or not all(float(x) >= 0 for x in samples):
            raise ValueError("a latency profile needs at least one non-negative sample")
        if states and len(states) != len(samples):
            raise ValueError("a latency profile's states and samples differ in length")
        return cls(tuple(float(x) for x in samples), tuple(str(k) for k in states))


def state_key(marking) -> str:
    """The contact state as a profile key: its pairs sorted, comma-separated ('' = null)."""
    return ",".join(sorted(marking))


def _stable_key(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


class DecisionClock:
    """Gives each decision its compute time (s): fixed, replayed from a profile, or the
    measured wall time -- always times cpu_scale."""

    def __init__(self, fixed: float | None = None, profile: LatencyProfile | None = None,
                 cpu_scale: float = 1.0, seed: int = 0, controller: str = ""):
        self.fixed, self.profile, self.cpu_scale = fixed, profile, float(cpu_scale)
        self._samples = None if profile is None else np.asarray(profile.samples_us) * 1e-6
        self._by_state: dict = {}
        if profile is not None and profile.states:
            for k, key in enumerate(profile.states):
                self._by_state.setdefault(key, []).append(k)
            self._by_state = {key: np.array(ix) for key, ix in self._by_state.items()}
        self._rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, _stable_key(controller)])
        self.mode = "fixed" if fixed is not None else ("replayed" if profile else "measured")

    def expected(self) -> float:
        """s: the typical compute time (the controller plans its lead with it)."""
        if self.fixed is not None:
            return float(self.fixed)
        if self._samples is not None:
            return float(np.median(self._samples)) * self.cpu_scale
        return 0.0

    def next(self, wall: float, marking=frozenset()) -> float:
        """s of compute for a decision taken in `marking` that took `wall` s here."""
        if self.fixed is not None:
            return float(self.fixed)
        if self._samples is not None:
            ix = self._by_state.get(state_key(marking))
            k = (ix[self._rng.integers(len(ix))] if ix is not None
                 else self._rng.integers(len(self._samples)))
            return float(self._samples[k]) * self.cpu_scale
        return wall * self.cpu_scale


def time_decisions(controller, observations, repeats: int = 3) -> LatencyProfile:
    """Time controller.decide on each observation: one untimed pass first (first calls fill
    caches -- cvxpy canonicalisation, lazily built discrete controls -- that a real
    controller fills before its loop starts), then `repeats` timed passes; each
    observation's sample is its fastest pass.

    The minimum removes what the machine adds, not what the decision costs: on these shared
    virtual machines a process is descheduled now and then for ~100 ms (seen at random
    decisions, a different one in every pass, with garbage collection and BLAS threads
    off), which a real-time controller's dedicated core does not suffer. What the decision
    itself costs -- a hard relaxation in one state, a fallback -- recurs in every pass and
    stays in the profile.

    Each pass starts from a reset controller (its `reset()`, where it has one): a pass
    that began in the last one's contact state would take the approach for a loss of
    contact and time regain moves no insertion makes.

    A controller that times itself (the exported C rule, export/ffi.py: timed in C, where a
    call through ctypes would cost 30 times the decision) gives its own samples, measured
    the same way (a warm-up pass, the fastest of `repeats` per observation)."""
    own = getattr(controller, "time_decisions", None)
    if own is not None:
        controller.reset()
        own(observations, 1)                                    # the warm-up pass
        controller.reset()
        ns = own(observations, repeats)
        return LatencyProfile(tuple(round(float(v) * 1e-3, 3) for v in ns),
                              tuple(state_key(obs.marking) for obs in observations))
    reset = getattr(controller, "reset", lambda: None)
    reset()
    for obs in observations:
        controller.decide(obs)
    best = [float("inf")] * len(observations)
    for _ in range(repeats):
        reset()
        for k, obs in enumerate(observations):
            t0 = time.perf_counter()
            controller.decide(obs)
            best[k] = min(best[k], time.perf_counter() - t0)
    return LatencyProfile(tuple(round(b * 1e6, 3) for b in best),      # to the ns: as saved
                          tuple(state_key(obs.marking) for obs in observations))


def load_profiles(path) -> dict:
    """{controller: LatencyProfile} from an earlier `deca run/compare --json` report."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        profiles = data["latency_profile"]
        return {name: LatencyProfile.from_json(p) for name, p in profiles.items()}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a report with a latency_profile "
                         f"({type(exc).__name__}: {exc})") from None
