"""N uncertain vehicles: seeded quasi-random unit samples (scipy.stats.qmc, Sobol or Latin
hypercube) mapped through each distribution's ppf, then applied to the base ModelParams.

Everything here runs once, on the client, before any simulation: every sample's ModelParams is
built (and so validated, e.g. Bouc-Wen's beta + gamma > 0) up front, and the workers receive
finished ModelParams. The draws depend on (method, seed, number of parameters, N) alone.
"""
from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mr_halfcar_ros.offline.montecarlo.spec import SCALED, Experiment
from mr_halfcar_ros.params import ModelParams, build


@dataclass(frozen=True)
class Sample:
    """One uncertain vehicle: its index (also its sensor-noise stream), the drawn values in the
    experiment's parameter order, and the ModelParams they make."""
    index: int
    values: tuple[float, ...]
    mp: ModelParams


def unit_samples(method: str, d: int, n: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1): scrambled Sobol (the first n points of the sequence: a run of
    N samples is the prefix of a run of more) or a Latin hypercube."""
    from scipy.stats import qmc  # here: scipy.stats costs `mr-halfcar-montecarlo --help` ~1 s
    if method == "sobol":
        engine: qmc.QMCEngine = qmc.Sobol(d, scramble=True, rng=seed)
        with warnings.catch_warnings():     # balance properties need n = 2^m: a note, not a fault
            warnings.simplefilter("ignore", UserWarning)
            return engine.random(n)
    if method == "lhs":
        return qmc.LatinHypercube(d, rng=seed).random(n)
    raise ValueError(f"unknown sampling method {method!r}")


def draw(exp: Experiment, n: int | None = None) -> np.ndarray:
    """(n, d) parameter values, column j for exp.parameters[j]."""
    n = exp.samples if n is None else n
    u = unit_samples(exp.method, len(exp.parameters), n, exp.seed)
    return np.column_stack([d.ppf(u[:, j]) for j, d in enumerate(exp.parameters)])


def apply(base: ModelParams, names: Sequence[str], values: Sequence[float]) -> ModelParams:
    """`base` with each `section.field` set to its value (a scale factor for SCALED), validated
    like a parameter file (params.build)."""
    data = {f.name: dataclasses.asdict(getattr(base, f.name)) for f in dataclasses.fields(base)}
    for name, value in zip(names, values):
        section, _, attr = name.partition(".")
        if name in SCALED:
            data[section][attr] = [c * float(value) for c in data[section][attr]]
        else:
            data[section][attr] = float(value)
    return ModelParams(**{s: build(type(getattr(base, s)), data[s], s) for s in data})


def make_samples(exp: Experiment, base: ModelParams) -> list[Sample]:
    """Every sample of the experiment, its ModelParams built (ParameterError if one is bad)."""
    values = draw(exp)
    return [Sample(i, tuple(float(v) for v in row), apply(base, exp.names, row))
            for i, row in enumerate(values)]
