"""The search space: which controller parameters a study tunes, over which ranges.

A parameter is named as in msg_configs/controller.yaml and resolved by `tunable` alone: a
ControllerParams field, from the ranges it keeps in its field metadata (params/schema.py spec), or
law's own parameter by its dotted name (`hybrid.alpha`, `mylaw.band`), from the range the law
declares (`LawParam`, control/interface.py) for any law the registry finds: built-in, entry
point or `module:Class`."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from mr_halfcar_ros.control import registry
from mr_halfcar_ros.params import ControllerParams, ParameterError


@dataclass(frozen=True)
class Tunable:
    """What a parameter allows: its type (float or int) and its range; lo_open: lo excluded."""
    type: type
    lo: float
    hi: float
    lo_open: bool = False


def tunable(cp: ControllerParams, name: str) -> Tunable:
    """The type and allowed range of controller parameter `name` of `cp`'s controller, or a
    ParameterError naming what is known. Only numbers with a finite range can be tuned."""
    if "." in name:
        return _law_tunable(name)
    known = {f.name: f for f in fields(cp)}
    numeric = sorted(n for n, f in known.items() if f.type in ("float", "int", float, int)
                     and f.metadata.get("lo") is not None and f.metadata.get("hi") is not None)
    f = known.get(name)
    if f is None:
        raise ParameterError(f"space: unknown parameter {name!r}; tunable: {', '.join(numeric)}")
    if name not in numeric:
        raise ParameterError(f"space: {name!r} cannot be tuned (not a number with a finite "
                             f"range); tunable: {', '.join(numeric)}")
    kind = int if f.type in ("int", int) else float
    return Tunable(kind, float(f.metadata["lo"]), float(f.metadata["hi"]),
                   bool(f.metadata.get("lo_open")))


def _law_tunable(name: str) -> Tunable:
    """A law parameter `law.param`: its declared type and range (registry.resolve finds the
    law by name, so plug-ins are tunable like the built-ins)."""
    law, _, pname = name.partition(".")
    try:
        cls = registry.resolve(law)[0]
    except ParameterError as exc:
        raise ParameterError(f"space: {name!r}: {exc}") from None
    numeric = sorted(p.name for p in cls.parameters if p.type in (int, float)
                     and p.lo is not None and p.hi is not None)
    spec = next((p for p in cls.parameters if p.name == pname), None)
    if spec is None or spec.name not in numeric:
        what = "unknown parameter" if spec is None else "cannot be tuned:"
        raise ParameterError(f"space: {what} {name!r}; tunable of {law}: "
                             f"{', '.join(f'{law}.{n}' for n in numeric) or 'none'}")
    assert spec.lo is not None and spec.hi is not None
    return Tunable(spec.type, float(spec.lo), float(spec.hi))


@dataclass(frozen=True)
class Dimension:
    """One tuned parameter: its range [low, high] and whether it is sampled on a log scale."""
    name: str
    type: type
    low: float
    high: float
    log: bool = False

    def as_dict(self) -> dict[str, Any]:
        return {"type": self.type.__name__, "low": self.low, "high": self.high, "log": self.log}


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{where} = {value!r}: must be a finite number")
    return float(value)


def dimension(cp: ControllerParams, name: str, entry: Any) -> Dimension:
    """A Dimension from a YAML entry `{low: .., high: .., log: false}`, inside what `tunable`
    allows for `name`."""
    t = tunable(cp, name)
    where = f"space.{name}"
    if not isinstance(entry, Mapping):
        raise ParameterError(f"{where}: expected a mapping {{low: .., high: .., log: ..}}")
    unknown = sorted(set(entry) - {"low", "high", "log"})
    if unknown:
        raise ParameterError(f"{where}: unknown key(s) {', '.join(unknown)}; known: low, high, "
                             "log")
    if "low" not in entry or "high" not in entry:
        raise ParameterError(f"{where}: needs low and high")
    low, high = _number(f"{where}.low", entry["low"]), _number(f"{where}.high", entry["high"])
    log = entry.get("log", False)
    if not isinstance(log, bool):
        raise ParameterError(f"{where}.log = {log!r}: must be true or false")
    if not low < high:
        raise ParameterError(f"{where}: low {low:g} must be < high {high:g}")
    if low < t.lo or (t.lo_open and low == t.lo) or high > t.hi:
        bracket = "(" if t.lo_open else "["
        raise ParameterError(f"{where}: range {low:g}..{high:g} is outside what {name} allows, "
                             f"{bracket}{t.lo:g}, {t.hi:g}]")
    if log and low <= 0.0:
        raise ParameterError(f"{where}: a log range needs low > 0, not {low:g}")
    if t.type is int and not (low.is_integer() and high.is_integer()):
        raise ParameterError(f"{where}: {name} is an integer: low and high must be integers")
    return Dimension(name, t.type, low, high, log)


def parse_space(cp: ControllerParams, entries: Any) -> tuple[Dimension, ...]:
    """The `space:` section of a tuning file: {parameter name: {low, high, log}}, at least one."""
    if not isinstance(entries, Mapping) or not entries:
        raise ParameterError("space: expected a mapping of at least one parameter name to "
                             "{low: .., high: ..}")
    return tuple(dimension(cp, str(name), entry) for name, entry in entries.items())
