"""Reference solvers through cvxpy + Clarabel: the max-min SOCP (ClarabelMaxMin) and the
posture step (ClarabelPosture), each with its data as DPP Parameters so that a re-solve
skips canonicalisation. They are the reference of the differential tests and the
cvxpy+Clarabel online baseline.

cvxpy is imported inside the constructors only: the table path and the table executor
import this module's neighbours, never cvxpy.
"""
from __future__ import annotations

import functools
import time
import warnings

import numpy as np

# Clarabel's settings for the reference: far tighter than the defaults (1e-8), so that the
# differential tests can ask for |t_exact - t_clarabel| <= 1e-8.
TIGHT = dict(tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-10,
             max_iter=200)


class ClarabelMaxMin:
    """max t s.t. G u >= t, ||u|| <= 1 through cvxpy and Clarabel; G is a DPP Parameter (one
    instance per row count m).

    The first solve canonicalises; every later solve only substitutes G. Settings are
    passed to Clarabel unchanged (e.g. tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12).
    """

    def __init__(self, m: int, **clarabel_settings):
        import cvxpy as cp  # imported here: the table executor must not need cvxpy

        self.m = m
        self.settings = dict(clarabel_settings)
        self._G = cp.Parameter((m, 3), name="G")
        self._u = cp.Variable(3, name="u")
        self._t = cp.Variable(name="t")
        cons = [self._G @ self._u >= self._t, cp.norm(self._u, 2) <= 1]
        self.problem = cp.Problem(cp.Maximize(self._t), cons)
        assert self.problem.is_dcp(dpp=True)
        self._cp = cp

    def solve(self, G):
        """(t, u, seconds) for one instance G (m, 3); t is clipped at 0 (never negative)."""
        G = np.asarray(G, float).reshape(self.m, 3)
        self._G.value = G
        t0 = time.perf_counter()
        with warnings.catch_warnings():   # "may be inaccurate": the status says so
            warnings.simplefilter("ignore")
            self.problem.solve(solver=self._cp.CLARABEL, **self.settings)
        seconds = time.perf_counter() - t0
        status = self.status = self.problem.status
        if status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(f"Clarabel returned status {status!r}")
        u = np.asarray(self._u.value, float)
        t = float(self._t.value)
        return max(t, 0.0), u, seconds


@functools.lru_cache(maxsize=None)
def clarabel_maxmin(m: int, settings: tuple = ()) -> ClarabelMaxMin:
    """The cached ClarabelMaxMin for m rows and the settings (a sorted items tuple)."""
    return ClarabelMaxMin(m, **dict(settings))


class ClarabelPosture:
    """maximise c . u s.t. G u >= d, ||u|| <= 1 through cvxpy + Clarabel, c, G, d DPP
    Parameters (one instance per row count m): canonicalised once, like ClarabelMaxMin."""

    def __init__(self, m: int):
        import cvxpy as cp  # imported here: the table executor must not need cvxpy

        self._c = cp.Parameter(3, name="c")
        self._u = cp.Variable(3, name="u")
        cons = [cp.norm(self._u, 2) <= 1]
        if m:
            self._G = cp.Parameter((m, 3), name="G")
            self._d = cp.Parameter(nonneg=True, name="d")
            cons.append(self._G @ self._u >= self._d)
        self.m = m
        self.problem = cp.Problem(cp.Maximize(self._c @ self._u), cons)
        self._cp = cp

    def solve(self, c, G, d):
        """The optimal u (3,) scaled to unit length (zeros if Clarabel returns none)."""
        self._c.value = np.asarray(c, float)
        if self.m:
            self._G.value = np.asarray(G, float).reshape(self.m, 3)
            self._d.value = float(max(d, 0.0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.problem.solve(solver=self._cp.CLARABEL)
        v = self._u.value
        v = np.zeros(3) if v is None else np.asarray(v, float).ravel()
        n = np.linalg.norm(v)
        return v / n if n > 0 else v


@functools.lru_cache(maxsize=None)
def clarabel_posture(m: int) -> ClarabelPosture:
    """The cached ClarabelPosture for m rows."""
    return ClarabelPosture(m)


def warm_up_clarabel(max_rows: int, settings: dict | None = None) -> None:
    """Canonicalise every cvxpy problem an online decision may build (max-min, its
    relaxation's smaller ones, the posture step) for up to max_rows rows, once, before a
    run: the first solve of each is 10-100x slower than the rest, and a real controller
    would not pay that inside its loop."""
    key = tuple(sorted((settings or TIGHT).items()))
    rng = np.random.default_rng(0)
    for m in range(1, max_rows + 1):
        G = rng.normal(size=(m, 3))
        G /= np.linalg.norm(G, axis=1, keepdims=True)
        clarabel_maxmin(m, key).solve(G)
    for m in range(0, max_rows + 1):
        clarabel_posture(m).solve(np.array([1.0, 0.0, 0.0]), np.tile([1.0, 0.0, 0.0], (m, 1)),
                                  0.1)
