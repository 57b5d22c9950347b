"""A batched pattern search for a noisy objective, standalone (numpy only): the optimiser that
tunes the non-adaptive controllers' gains, and the flatness of what it evaluated.

Nothing here knows about the half car: an objective is any function of a point (a tuple of
floats) and `minimise` drives the search with a function that evaluates a whole batch of points
at once, so a batch engine can run every proposal of one round together."""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

DEFAULT_FLAT_REL = 0.01                         # "flat": within 1 % of the best value

Point = tuple[float, ...]


class PatternSearch:
    """Derivative-free minimiser of a noisy objective, asked for points in batches.

    Start: evaluate `initial` (a coarse grid, any list of points); the incumbent is the best.
    Then, repeatedly, evaluate the full stencil incumbent + step * k, k in {-1, 0, 1}^d (in log
    coordinates for `log` dimensions), clipped to `bounds`: if a stencil point beats the centre,
    move there with the same step; if the centre stays best, halve the step, or stop once every
    step is <= `xtol` (so the last stencil evaluated had steps <= xtol). With noise, the step
    never needs to go below what the objective can resolve: set xtol to a few percent.

    Usage: `while (pts := s.ask()): s.tell({p: f(p) for p in pts})`; then `s.best`. Points are
    rounded (integers/`resolution` for linear dimensions, 4 significant digits for log ones) so
    that stencils on the same lattice reuse evaluations."""

    def __init__(self, initial: Sequence[Sequence[float]], step: Sequence[float],
                 xtol: Sequence[float], bounds: Sequence[tuple[float, float]],
                 log: Sequence[bool] | None = None, resolution: Sequence[float] | None = None,
                 max_iter: int = 30) -> None:
        self.d = len(step)
        self.log = tuple(log) if log is not None else (False,) * self.d
        self.res = tuple(resolution) if resolution is not None else (1.0,) * self.d
        if not (len(xtol) == len(bounds) == len(self.log) == len(self.res) == self.d):
            raise ValueError("step, xtol, bounds, log and resolution need one entry per dimension")
        if not initial:
            raise ValueError("need at least one initial point")
        for lo, hi in bounds:
            if not lo < hi:
                raise ValueError(f"bad bounds {lo}..{hi}")
        self.bounds = tuple((float(lo), float(hi)) for lo, hi in bounds)
        for b, lg in zip(self.bounds, self.log):
            if lg and b[0] <= 0.0:
                raise ValueError("a log dimension needs positive bounds")
        self.step = np.array(step, dtype=float)      # in transformed coordinates
        self.xtol = np.array(xtol, dtype=float)
        self.max_iter = max_iter
        self.history: dict[Point, float] = {}
        self.path: list[tuple[Point, tuple[float, ...]]] = []   # (centre, step) per stencil
        self._initial = [self._round(np.asarray(p, dtype=float)) for p in initial]
        self._pending: list[Point] = []
        self._centre: Point | None = None
        self._iter = 0
        self.done = False

    # coordinates ------------------------------------------------------------------------------
    def _to_u(self, x: Sequence[float]) -> np.ndarray:
        return np.array([math.log(v) if lg else v for v, lg in zip(x, self.log)], dtype=float)

    def _round(self, x: np.ndarray) -> Point:
        out = []
        for v, (lo, hi), lg, r in zip(x, self.bounds, self.log, self.res):
            v = min(max(float(v), lo), hi)
            if lg:
                v = float(f"{v:.4g}")
            else:
                v = round(v / r) * r
                v = float(round(v, 9))
            out.append(v)
        return tuple(out)

    def _stencil(self, centre: Point) -> list[Point]:
        u0 = self._to_u(centre)
        pts = []
        for k in itertools.product((-1, 0, 1), repeat=self.d):
            u = u0 + self.step * np.array(k, dtype=float)
            x = np.array([math.exp(v) if lg else v for v, lg in zip(u, self.log)])
            pts.append(self._round(x))
        return list(dict.fromkeys(pts))

    # ask / tell -------------------------------------------------------------------------------
    def ask(self) -> list[Point]:
        """Points to evaluate next (none already evaluated); [] when the search is done."""
        if self.done:
            return []
        if self._centre is None:
            self._pending = [p for p in dict.fromkeys(self._initial) if p not in self.history]
            if self._pending:
                return list(self._pending)
            self._centre = min(self._initial, key=lambda p: self.history[p])
        while True:
            stencil = self._stencil(self._centre)
            self._pending = [p for p in stencil if p not in self.history]
            if self._pending:
                return list(self._pending)
            self.path.append((self._centre, tuple(float(s) for s in self.step)))
            best = min(stencil, key=lambda p: (self.history[p], p != self._centre))
            if best == self._centre or self.history[best] >= self.history[self._centre]:
                if np.all(self.step <= self.xtol * (1 + 1e-9)):
                    self.done = True
                    return []
                self.step = np.maximum(self.step / 2.0, np.minimum(self.step, self.xtol))
            else:
                self._centre = best
            self._iter += 1
            if self._iter >= self.max_iter:
                self.done = True
                return []

    def tell(self, values: Mapping[Sequence[float], float]) -> None:
        for p, v in values.items():
            key = tuple(float(x) for x in p)
            if not math.isfinite(float(v)):
                v = math.inf
            self.history[key] = float(v)
        missing = [p for p in self._pending if p not in self.history]
        if missing:
            raise ValueError(f"tell() is missing values for {missing}")
        self._pending = []
        if self._centre is None:
            self._centre = min(dict.fromkeys(self._initial), key=lambda p: self.history[p])

    @property
    def best(self) -> tuple[Point, float]:
        """The incumbent (the lowest value evaluated) and its value."""
        p = min(self.history, key=lambda q: self.history[q])
        return p, self.history[p]

    def flat_region(self, rel: float = DEFAULT_FLAT_REL) -> tuple[list[tuple[float, float]], int]:
        """Per dimension (min, max) of the evaluated points within `rel` of the best value, and
        how many points that is."""
        _, f0 = self.best
        pts = [p for p, v in self.history.items() if v <= f0 * (1.0 + rel) + 1e-15]
        return [(min(p[i] for p in pts), max(p[i] for p in pts)) for i in range(self.d)], len(pts)


def minimise(f_batch: Callable[[list[Point]], Sequence[float]], search: PatternSearch
             ) -> tuple[Point, float]:
    """Drive `search` with an objective that takes a list of points and returns their values."""
    while True:
        pts = search.ask()
        if not pts:
            return search.best
        search.tell(dict(zip(pts, f_batch(pts))))


def flat_interval(x: Sequence[float], y: Sequence[float], rel: float = DEFAULT_FLAT_REL
                  ) -> tuple[float, float, float, float]:
    """Along a 1-D scan: (argmin, min, lo, hi), [lo, hi] the contiguous run of scan points
    around the minimum whose value is within `rel` of it."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    x, y = x[order], y[order]
    k = int(np.argmin(y))
    lim = y[k] * (1.0 + rel)
    lo = hi = k
    while lo > 0 and y[lo - 1] <= lim:
        lo -= 1
    while hi < len(y) - 1 and y[hi + 1] <= lim:
        hi += 1
    return float(x[k]), float(y[k]), float(x[lo]), float(x[hi])

