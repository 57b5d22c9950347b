"""The controller's parameters (msg_configs/controller.yaml, Section 3 of the paper): selection,
gains, constants and safety limits, each a ROS parameter, and the laws' own parameters."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from mr_halfcar_ros.params.schema import ParameterError, build, spec

LawValue = bool | int | float | str
LawParams = tuple[tuple[str, LawValue], ...]


def law_param_pairs(value: Any) -> LawParams:
    """law_params as sorted ("<law>.<name>", scalar) pairs, from a mapping or pairs. Only the
    shape is checked here; names, types and ranges against the law's declared specs in
    control.registry (params knows no law)."""
    items = value.items() if isinstance(value, Mapping) else value
    try:
        pairs = dict((str(k), v) for k, v in items)
    except (TypeError, ValueError):
        raise ParameterError(f"law_params = {value!r}: expected a mapping "
                             f"'<law>.<parameter>' -> value") from None
    for k, v in pairs.items():
        law, dot, name = k.partition(".")
        if not (law and dot and name) or not isinstance(v, (bool, int, float, str)):
            raise ParameterError(f"{k} = {v!r}: a law parameter is '<law>.<name>' with a "
                                 f"number, bool or string value")
    return tuple(sorted(pairs.items()))


def split_law_params(values: Mapping[str, Any], known: set[str]) -> tuple[dict, dict]:
    """(ControllerParams fields, law parameters) of a flat or nested mapping: a key that is not
    a field but contains a dot (`groundhook.g_f`, the ROS name) or maps to a mapping (a YAML
    section `groundhook: {g_f: ...}`) is a law parameter; anything else stays (and is refused
    as unknown by `build`)."""
    own, law = {}, {}
    for k, v in values.items():
        if k in known:
            own[k] = v
        elif isinstance(v, Mapping):
            law.update({f"{k}.{n}": x for n, x in v.items()})
        elif "." in k:
            law[k] = v
        else:
            own[k] = v
    return own, law


ALGORITHMS = ("passive", "skyhook", "skyhook2d_heave", "skyhook2d_pitch", "mixed_fxlms")


@dataclass(frozen=True)
class ControllerParams:
    """Controller selection, gains and constants (Section 3); each is a ROS parameter."""
    algorithm: str = spec(doc="control law: a registered name (control/registry.py: the "
                          "built-ins, entry points of group mr_halfcar_ros.controllers, "
                          "passive_<current>A) or module:Class")
    passive_current: float = spec(0.0, 1.33, doc="current of the passive controller, A")
    ideal_sensing: bool = spec(doc="read true states instead of estimating them from sensors")
    g_f: float = spec(0.0, 1e5, doc="front Skyhook gain g_vs,f (eq. 8), N s/m")
    g_r: float = spec(0.0, 1e5, doc="rear Skyhook gain g_vs,r (eq. 8), N s/m")
    s_vs: float = spec(1e-6, 1e3, doc="Bryson limit on v_s for 2-D Skyhook heave (eq. 10), m/s")
    s_ws: float = spec(1e-6, 1e3, doc="Bryson limit on w_s for 2-D Skyhook pitch (eq. 10), rad/s")
    s_F: float = spec(1e-3, 1e6, doc="Bryson limit on the damper forces (eq. 10), N")
    fxlms_taps: int = spec(1, 4096, doc="FIR length M (eq. 19)")
    fxlms_mu: float = spec(0.0, 2.0, doc="FxLMS step mu (eq. 19)")
    fxlms_leakage: float = spec(0.0, 1.0, doc="FxLMS leakage gamma (eq. 19)")
    fxlms_zeta: float = spec(0.0, 1.0, lo_open=True,
                             doc="FxLMS regulariser zeta (eq. 19), > 0: from rest r'r = 0")
    c_avg: float = spec(-1.0, 1e5, doc="fictitious rear damper, N s/m; < 0: from the tanh model")
    c_avg_v_ref: float = spec(1e-3, 10.0, doc="velocity range of the c_avg average, m/s")
    estimator_f_hp: float = spec(1e-3, 50.0, doc="leaky-integrator corner of the estimator, Hz")
    estimator_f_obs: float = spec(0.1, 200.0, doc="stroke observer bandwidth, Hz")
    # safety (control/safety.py; defaults and reasons in msg_configs/controller.yaml)
    max_acceleration: float = spec(1.0, 1e4, doc="plausibility limit |a| of each accelerometer "
                                   "reading, m/s^2 (a larger reading is rejected)")
    max_pitch_rate: float = spec(1e-2, 1e3, doc="plausibility limit |w| of the gyro reading, "
                                 "rad/s")
    damper_travel: float = spec(1e-3, 1.0, doc="damper travel from its static position, m "
                                "(|stroke| beyond it is rejected as implausible)")
    sensor_timeout: float = spec(1e-3, 60.0, doc="no sensor sample for this long (s; wall "
                                 "clock, sim time with use_sim_time): the controller commands "
                                 "failsafe_current and reports ERROR")
    max_stamp_jump: float = spec(1e-3, 3600.0, lo_open=False, doc="a sensor sample stamped "
                                 "more than this after its topic's last one (s) is a jump: "
                                 "rejected and counted (control/stamps.py)")
    failsafe_current: float = spec(0.0, 1.33, doc="current commanded when the controller is "
                                   "blind (sensor timeout), its output is not finite, it is "
                                   "inactive, or idle after the plant's program, A")
    fxlms_weight_limit: float = spec(1.0, 1e9, doc="FxLMS filter taps beyond "
                                     "|h| > this (or non-finite) are reset to zero, N s/m")

    law_params: LawParams = field(default=(), metadata={
        "internal": True, "doc": "the laws' own parameters, '<law>.<name>' -> value"})

    def __post_init__(self) -> None:
        object.__setattr__(self, "law_params", law_param_pairs(self.law_params))

    def replace(self, **changes: Any) -> ControllerParams:
        """A copy with `changes`, validated like a file; a dotted name (`groundhook.g_f`) sets
        a law parameter."""
        own, law = split_law_params(changes, set(self.__dataclass_fields__))
        values = dataclasses.asdict(self) | own
        if law:
            values["law_params"] = dict(values["law_params"]) | law
        return build(ControllerParams, values)

    def flat(self) -> dict[str, Any]:
        """Every field by name, the law parameters as their dotted names (the ROS parameters
        and the flat --params-file form; `load_controller_params(overrides=...)` reads it)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "law_params"}
        return out | dict(self.law_params)

    def law_values(self, law: str) -> dict[str, LawValue]:
        """The parameters set for `law` (without its prefix); its specs supply the rest."""
        prefix = law + "."
        return {k[len(prefix):]: v for k, v in self.law_params if k.startswith(prefix)}


