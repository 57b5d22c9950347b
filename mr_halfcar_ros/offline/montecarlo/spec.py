"""The uncertainty file of `mr-halfcar-montecarlo`: what is uncertain, how it is distributed,
and the fixed part of the experiment (controllers, phases, frequency grid, dwell, N, seed).

Every uncertain parameter is named `section.field` of ModelParams (msg_configs/model.yaml) and is
checked against that field's allowed range: the whole support a draw can reach must lie inside
it. The unit samples are clipped to [P_TAIL, 1 - P_TAIL] before the ppf, so a normal
distribution reaches mean +- 6.0 std (its ppf at P_TAIL = 1e-9) and that interval is checked;
a truncated normal or a uniform reaches [low, high]. The Bouc-Wen current polynomials
(bouc_wen.alpha_poly, c_poly) are uncertain as a scale factor on all four coefficients; such a
factor must stay > 0.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from mr_halfcar_ros.offline.cli import UsageError, parse_freqs
from mr_halfcar_ros.offline.evaluation import PHASES
from mr_halfcar_ros.params import ALGORITHMS, ModelParams, ParameterError, read_yaml_file

DISTRIBUTIONS = ("uniform", "normal", "truncnorm")
METHODS = ("sobol", "lhs")
P_TAIL = 1e-9                       # unit samples are clipped to [P_TAIL, 1 - P_TAIL]
SCALED = ("bouc_wen.alpha_poly", "bouc_wen.c_poly")     # uncertain as a scale factor
FIXED_SECTIONS = ("timing",)        # the sample counts and the control period stay fixed
MAX_SAMPLES = 1_000_000
_KEYS = {"samples", "seed", "method", "controllers", "phases", "excitation", "parameters"}
_EXCITATION_KEYS = {"freqs", "dwell", "eval_window"}


@dataclass(frozen=True)
class Distribution:
    """One uncertain parameter: `name` (section.field), its distribution and its arguments."""
    name: str
    dist: str
    low: float = -math.inf
    high: float = math.inf
    mean: float = 0.0
    std: float = 0.0

    @property
    def support(self) -> tuple[float, float]:
        """The closed interval every draw lies in."""
        if self.dist == "normal":
            lo, hi = self.ppf([0.0, 1.0])
            return float(lo), float(hi)
        return self.low, self.high

    def ppf(self, u: Any) -> Any:
        """Unit samples (numpy array in [0, 1]) -> parameter values."""
        import numpy as np
        from scipy import stats
        u = np.clip(np.asarray(u, dtype=float), P_TAIL, 1.0 - P_TAIL)
        if self.dist == "uniform":
            return self.low + u * (self.high - self.low)
        if self.dist == "normal":
            return stats.norm.ppf(u, loc=self.mean, scale=self.std)
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return stats.truncnorm.ppf(u, a, b, loc=self.mean, scale=self.std)


@dataclass(frozen=True)
class Experiment:
    """A whole uncertainty file, validated."""
    samples: int
    seed: int
    method: str
    controllers: tuple[str, ...]
    phases: tuple[str, ...]
    freqs: tuple[float, ...]
    dwell: float
    eval_window: float
    parameters: tuple[Distribution, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.parameters)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{where} = {value!r}: must be a finite number")
    return float(value)


def _field(mp: ModelParams, name: str) -> Any:
    """The dataclasses.Field of `section.field`, or ParameterError naming the known ones."""
    section, _, attr = name.partition(".")
    sections = [f.name for f in fields(mp)]
    if section not in sections or not attr:
        raise ParameterError(f"parameters: unknown parameter {name!r}: expected section.field "
                             f"with section one of {', '.join(sections)}")
    if section in FIXED_SECTIONS:
        raise ParameterError(f"parameters.{name}: {section} parameters cannot be uncertain")
    known = {f.name: f for f in fields(getattr(mp, section))}
    if attr not in known:
        raise ParameterError(f"parameters: unknown parameter {name!r}; {section} has "
                             f"{', '.join(sorted(known))}")
    return known[attr]


def _check_range(name: str, field: Any, d: Distribution) -> None:
    lo, hi = d.support
    if name in SCALED:
        if lo <= 0.0:
            raise ParameterError(f"parameters.{name}: the scale factor reaches {lo:g}; it must "
                                 f"stay > 0")
        return
    if field.type not in ("float", float):
        raise ParameterError(f"parameters.{name}: only real-valued parameters can be uncertain")
    meta = field.metadata
    p_lo, p_hi, lo_open = meta.get("lo"), meta.get("hi"), meta.get("lo_open")
    reach = f"{d.dist} reaches [{lo:g}, {hi:g}]"
    if p_lo is not None and (lo < p_lo or (lo_open and lo <= p_lo)):
        raise ParameterError(f"parameters.{name}: {reach}, outside the allowed range "
                             f"({'>' if lo_open else '>='} {p_lo:g})")
    if p_hi is not None and hi > p_hi:
        raise ParameterError(f"parameters.{name}: {reach}, outside the allowed range "
                             f"(<= {p_hi:g})")


def parse_distribution(name: str, raw: Any, mp: ModelParams) -> Distribution:
    """`{dist: uniform, low, high}`, `{dist: normal, mean, std}` or
    `{dist: truncnorm, mean, std, low, high}`, checked against ModelParams."""
    field = _field(mp, name)
    where = f"parameters.{name}"
    if not isinstance(raw, Mapping) or "dist" not in raw:
        raise ParameterError(f"{where}: expected a mapping with dist: one of "
                             f"{', '.join(DISTRIBUTIONS)}")
    dist = raw["dist"]
    if dist not in DISTRIBUTIONS:
        raise ParameterError(f"{where}: unknown distribution {dist!r}; choose from "
                             f"{', '.join(DISTRIBUTIONS)}")
    need = {"uniform": ("low", "high"), "normal": ("mean", "std"),
            "truncnorm": ("mean", "std", "low", "high")}[dist]
    extra = sorted(set(raw) - {"dist", *need})
    missing = [k for k in need if k not in raw]
    if extra or missing:
        raise ParameterError(f"{where}: {dist} takes {', '.join(need)}"
                             + (f"; unknown {', '.join(extra)}" if extra else "")
                             + (f"; missing {', '.join(missing)}" if missing else ""))
    args = {k: _number(raw[k], f"{where}.{k}") for k in need}
    if "std" in args and args["std"] <= 0.0:
        raise ParameterError(f"{where}.std = {args['std']:g}: must be > 0")
    if "low" in args and not args["low"] < args["high"]:
        raise ParameterError(f"{where}: low {args['low']:g} must be < high {args['high']:g}")
    d = Distribution(name, dist, **args)
    _check_range(name, field, d)
    return d


def _names(value: Any, allowed: tuple[str, ...], key: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ParameterError(f"{key}: expected a non-empty list from {', '.join(allowed)}")
    bad = [v for v in value if v not in allowed]
    if bad:
        raise ParameterError(f"{key}: unknown {', '.join(bad)}; choose from {', '.join(allowed)}")
    return tuple(dict.fromkeys(value))


def check_samples(n: Any, where: str = "samples") -> int:
    if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= MAX_SAMPLES:
        raise ParameterError(f"{where} = {n!r}: must be a whole number in 1..{MAX_SAMPLES}")
    return n


def parse_experiment(data: Any, mp: ModelParams) -> Experiment:
    """An uncertainty file's mapping -> Experiment (ParameterError on anything wrong)."""
    if not isinstance(data, Mapping):
        raise ParameterError("uncertainty file: expected a mapping at the top level")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise ParameterError(f"uncertainty file: unknown key(s) {', '.join(unknown)}; known: "
                             f"{', '.join(sorted(_KEYS))}")
    samples = check_samples(data.get("samples", 64))
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"seed = {seed!r}: must be a whole number >= 0")
    method = data.get("method", "sobol")
    if method not in METHODS:
        raise ParameterError(f"method = {method!r}: choose from {', '.join(METHODS)}")
    exc = data.get("excitation") or {}
    if not isinstance(exc, Mapping) or set(exc) - _EXCITATION_KEYS:
        raise ParameterError("excitation: expected a mapping of "
                             + ", ".join(sorted(_EXCITATION_KEYS)))
    text = exc.get("freqs", "1.0:10.0:0.5")
    if not isinstance(text, str):       # YAML 1.1 reads an unquoted 1:10:1 as the number 3661
        raise ParameterError(f"excitation.freqs = {text!r}: expected START:STOP:STEP as a "
                             f"string, e.g. '1.0:10.0:0.5' (quote it)")
    try:
        freqs = parse_freqs(text)
    except UsageError as e:
        raise ParameterError(f"excitation.{str(e).lstrip('-')}") from None
    if not any(1.0 - 1e-9 <= f <= 10.0 + 1e-9 for f in freqs):
        raise ParameterError("excitation.freqs: no point inside 1-10 Hz, the range of J")
    dwell = _number(exc.get("dwell", 8.0), "excitation.dwell")
    window = _number(exc.get("eval_window", dwell / 2), "excitation.eval_window")
    if not (mp.timing.dt <= window <= dwell):
        raise ParameterError(f"excitation: need {mp.timing.dt:g} s <= eval_window ({window:g}) "
                             f"<= dwell ({dwell:g})")
    raw = data.get("parameters")
    if not isinstance(raw, Mapping) or not raw:
        raise ParameterError("parameters: expected a mapping of section.field: distribution")
    params = tuple(parse_distribution(str(k), v, mp) for k, v in raw.items())
    return Experiment(samples, seed, method,
                      _names(data.get("controllers", ["skyhook"]), ALGORITHMS, "controllers"),
                      _names(data.get("phases", list(PHASES)), PHASES, "phases"),
                      tuple(freqs), dwell, window, params)


def load_experiment(path: str | Path, mp: ModelParams) -> Experiment:
    """Read and validate an uncertainty YAML."""
    return parse_experiment(read_yaml_file(path, "uncertainty file"), mp)
