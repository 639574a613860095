"""What velocity synthesis returns: one configuration (VelocityResult) or a batch
(BatchVelocity). Units: q in (mm, mm, rad), u-space in mm/s per mm/s of speed (the
commanded speed V scales every command), the lever l in mm."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from compiler.synthesis.controls import DiscreteControl


@dataclass(frozen=True)
class VelocityResult:
    """The optimal command for one (marking, next transition) at one configuration."""

    u: np.ndarray        # (3,) unit direction in u-space (dimensionless: mm/s per mm/s of
                         # speed, the third entry l alpha'); 0 if none
    qdot: np.ndarray     # (3,) W^-1 u: (mm/s, mm/s, rad/s) at unit speed ||(x', y', l a')|| = 1 mm/s
    t: float             # margin: smallest distance of u to a kept hyperplane (dimensionless,
                         # the cosine-like g_k . u of unit rows); after the preload's rescaling
    feasible: bool       # t* > tol after relaxation (before the preload)
    dropped: tuple       # names of the disabling transitions given up (not guaranteed)
    solver: str          # "exact", "daqp" or "clarabel"
    seconds: float       # s: wall time of the last max-min solve, relaxation included
    control: DiscreteControl  # the discrete control actually used (B and its labelled rows)
    A: np.ndarray        # (m, 3) raw a_k(q): dimensionless in x and y, mm/rad in alpha
    G: np.ndarray        # (m, 3) unit rows in u-space (dimensionless), same order; rows the
                         # guard set aside are zero


@dataclass(frozen=True)
class BatchVelocity:
    """synthesize over many configurations at once (rows in `rows` order)."""

    u: np.ndarray        # (N, 3) unit directions in u-space (dimensionless); 0 where infeasible
    qdot: np.ndarray     # (N, 3) W^-1 u: (mm/s, mm/s, rad/s) at unit speed
    t: np.ndarray        # (N,) margins (dimensionless), as VelocityResult.t
    feasible: np.ndarray  # (N,) bool: t* > tol after relaxation
    dropped: np.ndarray  # (N, m) bool: row k given up at configuration n
    rows: tuple          # the ControlRows, rows[0] enabling
