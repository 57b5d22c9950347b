"""Control laws by name (docs/controllers.md): the built-ins, the entry points of the group
`mr_halfcar_ros.controllers` (how an installed package adds one), `module:Class` (a law in a file
of one's own on the Python path), and `passive_<current>A` (the passive law at that current).

The name is the one every command and file uses: the controller node's `algorithm`, the sweep's
--controllers, the CSV labels (offline.results.controller_label). A law's own parameters are
`<prefix>.<name>`, the prefix being the registered name (a `module:Class` law: the class's
`name`). Everything that is refused raises ParameterError with one line saying why.
"""
from __future__ import annotations

import importlib
import importlib.metadata
import re
from types import ModuleType
from typing import Any

from mr_halfcar_ros.control.comparison import COMPARISON_LAWS
from mr_halfcar_ros.control.interface import OUTPUTS, Controller, LawParam
from mr_halfcar_ros.control.laws import (
    MixedFxLMS,
    Passive,
    Skyhook,
    Skyhook2DHeave,
    Skyhook2DPitch,
)
from mr_halfcar_ros.params import (
    ALGORITHMS,
    ControllerParams,
    LawValue,
    ModelParams,
    ParameterError,
)

ENTRY_POINT_GROUP = "mr_halfcar_ros.controllers"
PAPER_LAWS: dict[str, type[Controller]] = {
    c.name: c for c in (Passive, Skyhook, Skyhook2DHeave, Skyhook2DPitch, MixedFxLMS)}
COMPARISON: dict[str, type[Controller]] = {c.name: c for c in COMPARISON_LAWS}
BUILTINS = PAPER_LAWS | COMPARISON
assert tuple(PAPER_LAWS) == ALGORITHMS
_PASSIVE = re.compile(r"passive_([0-9]+(?:\.[0-9]*)?)A")
_loaded: dict[tuple[str, str], type[Controller]] = {}


def passive_label(current: float) -> str:
    """The one name of the passive law at `current` A: passive_0A, passive_0.5A, ..."""
    return f"passive_{float(current):g}A"


def entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    """The installed laws (read afresh: a package installed at run time is seen)."""
    out: dict[str, importlib.metadata.EntryPoint] = {}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        out.setdefault(ep.name, ep)              # the first on sys.path wins, as for imports
    return out


def known_names() -> list[str]:
    """Built-ins, then the installed entry points (not the passive_<i>A and module:Class
    forms, which are open-ended)."""
    return list(BUILTINS) + sorted(set(entry_points()) - set(BUILTINS))


def _checked(cls: Any, origin: str) -> type[Controller]:
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ParameterError(f"{origin}: {cls!r} is not a controller (a subclass of "
                             f"mr_halfcar_ros.control.interface.Controller)")
    if cls.output not in OUTPUTS:
        raise ParameterError(f"{origin}: output = {cls.output!r}, must be one of "
                             f"{', '.join(OUTPUTS)}")
    if not all(isinstance(q, LawParam) for q in cls.parameters):
        raise ParameterError(f"{origin}: `parameters` must be a tuple of LawParam")
    names = [q.name for q in cls.parameters]
    if len(set(names)) != len(names):
        raise ParameterError(f"{origin}: a parameter is declared twice in {names}")
    return cls


def _load(origin: str, target: str) -> type[Controller]:
    key = (origin, target)
    if key in _loaded:
        return _loaded[key]
    module_name, _, attr = target.partition(":")
    try:
        obj: Any = importlib.import_module(module_name.strip())
        for part in attr.strip().split("."):
            obj = getattr(obj, part)
    except Exception as exc:                  # ImportError, AttributeError, or the module raised
        raise ParameterError(f"{origin}: cannot load {target!r}: "
                             f"{type(exc).__name__}: {exc}") from None
    _loaded[key] = cls = _checked(obj, origin)
    return cls


def resolve(name: str) -> tuple[type[Controller], str, dict[str, Any]]:
    """(class, parameter prefix, ControllerParams changes the name implies) of a law name."""
    if not isinstance(name, str) or not name.strip():
        raise ParameterError(f"algorithm = {name!r}: must be a controller name")
    if name in BUILTINS:
        return BUILTINS[name], name, {}
    if m := _PASSIVE.fullmatch(name):
        return Passive, "passive", {"passive_current": float(m.group(1))}
    if ":" in name:
        cls = _load(f"algorithm {name!r}", name)
        if not cls.name.isidentifier():
            raise ParameterError(f"algorithm {name!r}: the class's `name` ({cls.name!r}) must "
                                 f"be an identifier (it prefixes the law's parameters)")
        return cls, cls.name, {}
    eps = entry_points()
    if name in eps:
        return _load(f"algorithm {name!r} (entry point {eps[name].value!r})",
                     eps[name].value), name, {}
    raise ParameterError(f"algorithm = {name!r}: unknown controller; known: "
                         f"{', '.join(known_names())}, passive_<current>A, or module:Class")


def law_values(cls: type[Controller], prefix: str, cp: ControllerParams
               ) -> dict[str, LawValue]:
    """The law's parameters: the values set in cp.law_params under `prefix`, checked against
    its specs (unknown name, wrong type, out of range: ParameterError), defaults for the rest."""
    given = cp.law_values(prefix)
    specs = {q.name: q for q in cls.parameters}
    unknown = sorted(set(given) - set(specs))
    if unknown:
        raise ParameterError(f"{prefix}: unknown parameter(s) {', '.join(unknown)}; known: "
                             f"{', '.join(specs) or 'none'}")
    return {n: q.check(given.get(n, q.default), f"{prefix}.{n}") for n, q in specs.items()}


def check(cp: ControllerParams) -> None:
    """cp.algorithm resolves, and every law parameter in cp belongs to a known law (the
    algorithm's own prefix or a registered name) and fits its spec; else ParameterError."""
    cls, prefix, fixed = resolve(cp.algorithm)
    if fixed:
        cp.replace(**fixed)                   # e.g. passive_2A: a current beyond the range
    prefixes = {k.partition(".")[0] for k, _ in cp.law_params}
    for p in sorted(prefixes - {prefix}):
        if p not in BUILTINS and p not in entry_points():
            raise ParameterError(f"{p}.*: no controller {p!r} to take these parameters; "
                                 f"known: {', '.join(known_names())}")
        law_values(resolve(p)[0], p, cp)
    law_values(cls, prefix, cp)


def make_controller(cp: ControllerParams, mp: ModelParams, n: int,
                    previous: Controller | None = None,
                    kernels: ModuleType | None = None) -> Controller:
    """The law `cp.algorithm` for n scenarios. With `previous` of the same class, the new
    object's `adopt(previous)` may carry learnt state over (MixedFxLMS: its FIR filter when taps
    and c_avg are unchanged); any other switch starts from zero."""
    cls, prefix, fixed = resolve(cp.algorithm)
    values = law_values(cls, prefix, cp)
    ctrl = cls(cp.replace(**fixed) if fixed else cp, mp, n, kernels, values)
    if previous is not None and type(previous) is cls:
        ctrl.adopt(previous)
    return ctrl


def law_specs() -> tuple[dict[str, tuple[LawParam, ...]], list[str]]:
    """(prefix -> declared parameters of every known law that loads, the one-line problems of
    installed entry points that do not): for the controller node's ROS parameters."""
    specs, problems = {}, []
    for n in known_names():
        try:
            cls = resolve(n)[0]
        except ParameterError as exc:
            problems.append(str(exc))
            continue
        if cls.parameters:
            specs[n] = cls.parameters
    return specs, problems
