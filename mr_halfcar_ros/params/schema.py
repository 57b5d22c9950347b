"""The machinery of the typed parameters: YAML 1.2 numbers, field specs (range, choices, a
description: what the ROS parameter descriptors and the tuner's search space read), and building a
frozen dataclass from a mapping with one-line errors."""
from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import yaml

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    _D = TypeVar("_D", bound=DataclassInstance)


class NumberLoader(yaml.SafeLoader):
    r"""PyYAML's safe loader, reading numbers as YAML 1.2 does: PyYAML follows YAML 1.1, where
    a float needs a dot, so `1e9` or `1E-3` would be strings (YAML 1.2 core schema, 10.3.2:
    ``[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?``)."""


NumberLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)$"),
    list("-+0123456789."))


def load_yaml(text: str | bytes) -> Any:
    """A YAML document with YAML 1.2 numbers (:class:`NumberLoader`)."""
    return yaml.load(text, Loader=NumberLoader)     # noqa: S506 - a SafeLoader subclass


class ParameterError(ValueError):
    """A parameter value is missing, unknown, of the wrong type or out of range."""


def read_yaml_file(path: str | Path, kind: str = "parameter file") -> Any:
    """The YAML document in file `path` (:func:`load_yaml`), or a one-line ParameterError that
    names the file: `kind` not found, cannot read, not valid YAML."""
    path = Path(path)
    try:
        return load_yaml(path.read_bytes())
    except FileNotFoundError:
        raise ParameterError(f"{kind} not found: {path}") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        first = " ".join(str(exc).split())
        raise ParameterError(f"{path}: not valid YAML (text, UTF-8): {first}") from None


def spec(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
         doc: str = "", choices: tuple[str, ...] | None = None) -> Any:
    """A required field: its range [lo, hi] (lo excluded with `lo_open`), choices and
    description, which `check` enforces and `describe` reports."""
    return field(metadata={"lo": lo, "hi": hi, "lo_open": lo_open, "doc": doc, "choices": choices})


def check(section: str, f: dataclasses.Field[Any], value: Any) -> Any:
    """`value` for field `f` of `section`, converted to the field's type, or ParameterError."""
    name = f"{section}.{f.name}" if section else f.name
    meta = f.metadata
    if f.type in ("float", float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{name} = {value!r}: must be a number")
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"{name} = {value!r}: must be finite")
    elif f.type in ("int", int):
        if isinstance(value, bool) or not (isinstance(value, int) or
                                           (isinstance(value, float) and value.is_integer())):
            raise ParameterError(f"{name} = {value!r}: must be an integer")
        value = int(value)
    elif f.type in ("bool", bool):
        if not isinstance(value, bool):
            raise ParameterError(f"{name} = {value!r}: must be true or false")
    elif f.type in ("str", str):
        if not isinstance(value, str):
            raise ParameterError(f"{name} = {value!r}: must be a string")
    elif f.type in ("tuple[float, ...]",):
        if not isinstance(value, (list, tuple)) or len(value) != 4 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in value):
            raise ParameterError(f"{name} = {value!r}: must be a list of 4 finite numbers")
        value = tuple(float(v) for v in value)
    if meta.get("choices") and value not in meta["choices"]:
        raise ParameterError(f"{name} = {value!r}: must be one of {', '.join(meta['choices'])}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        op = ">" if meta.get("lo_open") else ">="
        raise ParameterError(f"{name} = {value!r}: must be {op} {lo}")
    if hi is not None and value > hi:
        raise ParameterError(f"{name} = {value!r}: must be <= {hi}")
    return value


def build(cls: type[_D], values: Mapping[str, Any], section: str = "") -> _D:
    """Construct dataclass `cls` from a mapping, rejecting unknown, missing and bad entries."""
    if not isinstance(values, Mapping):
        raise ParameterError(f"{section or cls.__name__}: expected a mapping, got {values!r}")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - names)
    where = section or cls.__name__
    if unknown:
        raise ParameterError(f"{where}: unknown parameter(s) {', '.join(unknown)}; "
                             f"known: {', '.join(sorted(names))}")
    optional = {f.name for f in fields(cls) if f.default is not dataclasses.MISSING}
    missing = sorted(names - set(values) - optional)
    if missing:
        raise ParameterError(f"{where}: missing parameter(s) {', '.join(missing)}")
    return cls(**{f.name: check(section, f, values[f.name]) for f in fields(cls)
                  if f.name in values})


def describe(cls: type[DataclassInstance]) -> dict[str, dict[str, Any]]:
    """Ranges and descriptions of every field, e.g. for ROS parameter descriptors (not the
    `law_params` mapping: its entries are the laws' own, described by their specs)."""
    return {f.name: dict(f.metadata) | {"type": f.type} for f in fields(cls)
            if not f.metadata.get("internal")}


def opt(default: float, lo: float | None = None, hi: float | None = None, *,
        doc: str = "") -> Any:
    """An optional field with its `default`, range and description (see `spec`)."""
    return field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": False, "doc": doc,
                                            "choices": None})


POS: dict[str, Any] = dict(lo=0.0, lo_open=True)   # spec(**POS): > 0
