"""Typed, validated parameters. The defaults live in `msg_configs/model.yaml` and
`msg_configs/controller.yaml` (the paper's values); a user file overrides any subset of them."""
from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import yaml

from mr_halfcar_ros.config import config_path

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


def _spec(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
          doc: str = "", choices: tuple[str, ...] | None = None) -> Any:
    return field(metadata={"lo": lo, "hi": hi, "lo_open": lo_open, "doc": doc, "choices": choices})


def _check(section: str, f: dataclasses.Field[Any], value: Any) -> Any:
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
    return cls(**{f.name: _check(section, f, values[f.name]) for f in fields(cls)
                  if f.name in values})


def describe(cls: type[DataclassInstance]) -> dict[str, dict[str, Any]]:
    """Ranges and descriptions of every field, e.g. for ROS parameter descriptors (not the
    `law_params` mapping: its entries are the laws' own, described by their specs)."""
    return {f.name: dict(f.metadata) | {"type": f.type} for f in fields(cls)
            if not f.metadata.get("internal")}


LawValue = bool | int | float | str
LawParams = tuple[tuple[str, LawValue], ...]


def _law_params(value: Any) -> LawParams:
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


POS: dict[str, Any] = dict(lo=0.0, lo_open=True)   # _spec(**POS): > 0


@dataclass(frozen=True)
class VehicleParams:
    """Half-car model, eq. 1-2."""
    L_f: float = _spec(**POS, doc="CG to front axle, m")
    L_r: float = _spec(**POS, doc="CG to rear axle, m")
    m_s: float = _spec(**POS, doc="sprung mass, kg")
    I_sL: float = _spec(**POS, doc="pitch inertia, kg m^2")
    k_sf: float = _spec(0.0, doc="front suspension stiffness, N/m")
    k_sr: float = _spec(0.0, doc="rear suspension stiffness, N/m")
    c_sf: float = _spec(0.0, doc="front suspension damping, N s/m")
    c_sr: float = _spec(0.0, doc="rear suspension damping, N s/m")
    m_uf: float = _spec(**POS, doc="front unsprung mass, kg")
    m_ur: float = _spec(**POS, doc="rear unsprung mass, kg")
    k_uf: float = _spec(**POS, doc="front tyre stiffness, N/m")
    k_ur: float = _spec(**POS, doc="rear tyre stiffness, N/m")
    c_uf: float = _spec(0.0, doc="front tyre damping, N s/m")
    c_ur: float = _spec(0.0, doc="rear tyre damping, N s/m")
    alpha_mr_f_deg: float = _spec(0.0, 90.0, lo_open=True, doc="front damper inclination, deg")
    alpha_mr_r_deg: float = _spec(0.0, 90.0, lo_open=True, doc="rear damper inclination, deg")
    g: float = _spec(0.0, doc="gravity for the accelerometers, m/s^2")

    @property
    def sin_f(self) -> float:
        return math.sin(math.radians(self.alpha_mr_f_deg))

    @property
    def sin_r(self) -> float:
        return math.sin(math.radians(self.alpha_mr_r_deg))


@dataclass(frozen=True)
class BoucWenParams:
    """Bouc-Wen MR damper, eq. 3-5, with the response lag t_mr."""
    i_max: float = _spec(**POS, doc="largest current, A")
    t_mr: float = _spec(**POS, doc="force lag time constant, s")
    n: float = _spec(1.0, doc="Bouc-Wen exponent")
    k_bw: float = _spec(0.0, doc="stiffness, N/m")
    x_bw: float = _spec(doc="stiffness offset, m")
    alpha_poly: tuple[float, ...] = _spec(doc="alpha_bw(i) cubic coefficients, j = 0..3")
    c_poly: tuple[float, ...] = _spec(doc="c_bw(i) cubic coefficients, j = 0..3")
    gamma: float = _spec(0.0)
    beta: float = _spec(0.0)
    A: float = _spec(**POS)

    def __post_init__(self) -> None:
        if self.beta + self.gamma <= 0.0:
            raise ParameterError("bouc_wen: beta + gamma must be > 0 for a bounded hysteresis")


@dataclass(frozen=True)
class TanhParams:
    """Controller-side tanh damper model, eq. 6."""
    alpha0: float = _spec()
    alpha1: float = _spec(**POS)
    beta: float = _spec(**POS)
    gamma: float = _spec(0.0)
    c: float = _spec(0.0)
    k: float = _spec(0.0)


@dataclass(frozen=True)
class TimingParams:
    """Plant rate, control rate (zero-order hold between commands) and RK4 substeps."""
    plant_rate_hz: float = _spec(**POS)
    control_rate_hz: float = _spec(**POS)
    substeps: int = _spec(1, 1000)

    def __post_init__(self) -> None:
        ratio = self.plant_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError("timing: plant_rate_hz must be a whole multiple of "
                                 "control_rate_hz")

    @property
    def dt(self) -> float:
        return 1.0 / self.plant_rate_hz

    @property
    def control_every(self) -> int:
        """Plant periods per control period."""
        return round(self.plant_rate_hz / self.control_rate_hz)


@dataclass(frozen=True)
class RoadParams:
    """The (1 - cos) bump train of Section 4."""
    amplitude: float = _spec(**POS, doc="velocity amplitude A of the bumps, m/s")


@dataclass(frozen=True)
class SensorParams:
    """Seeded white noise and constant bias added by the plant's sensors."""
    seed: int = _spec(0)
    accel_noise_std: float = _spec(0.0, doc="m/s^2")
    accel_bias: float = _spec(doc="m/s^2")
    gyro_noise_std: float = _spec(0.0, doc="rad/s")
    gyro_bias: float = _spec(doc="rad/s")
    stroke_noise_std: float = _spec(0.0, doc="m")
    stroke_bias: float = _spec(doc="m")


def _opt(default: float, lo: float | None = None, hi: float | None = None, *,
         doc: str = "") -> Any:
    return field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": False, "doc": doc,
                                            "choices": None})


# the sensor topics of the contract, in msg_configs/topics.yaml order (contract.SENSOR_TOPICS)
STREAM_NAMES = ("imu_body_front", "imu_body_rear", "accel_axle_front", "accel_axle_rear",
                "damper_stroke")


_STREAM_WIDTH = {"imu_body_front": ("acc_body_f", "gyro_pitch"), "imu_body_rear": ("acc_body_r",),
                 "accel_axle_front": ("acc_axle_f",), "accel_axle_rear": ("acc_axle_r",),
                 "damper_stroke": ("stroke_f", "stroke_r")}


@dataclass(frozen=True)
class StreamParams:
    """How one sensor topic's messages reach the controller (model/streams.py, docs/streams.md):
    section `stream_<topic>` of model.yaml. Every value 0 is today's ideal stream: every plant
    sample, stamped with its plant time, delivered at once, values as the sensor model reads
    them. Value options (lsb, drift, range) act on each channel of the topic in its own unit
    (m/s^2, m); the gyro of imu_body_front has its own (gyro_*, rad/s)."""
    rate_hz: float = _opt(0.0, 0.0, 1e6, doc="output rate, Hz (0 = the plant rate); a rate "
                          "that does not divide the plant rate takes the nearest plant sample, "
                          "stamped with that sample's time; at most the plant rate")
    jitter: float = _opt(0.0, 0.0, 0.01, doc="stamp jitter, s (standard deviation of white "
                         "Gaussian noise on each header stamp)")
    clock_offset: float = _opt(0.0, -10.0, 10.0, doc="constant offset of the sensor's clock, s "
                               "(added to every stamp)")
    delay: float = _opt(0.0, 0.0, 1.0, doc="transport delay, s (rounded to whole plant periods)")
    dropout: float = _opt(0.0, 0.0, 1.0, doc="probability that a message is lost, "
                          "independently, [0, 1)")
    burst_rate: float = _opt(0.0, 0.0, 100.0, doc="expected starts of a dropout burst per "
                             "second, 1/s")
    burst_length: float = _opt(0.0, 0.0, 60.0, doc="length of each dropout burst, s (every "
                               "message inside it lost)")
    lsb: float = _opt(0.0, 0.0, 1e3, doc="quantisation step of the readings (0 = none), the "
                      "channel's unit")
    drift: float = _opt(0.0, 0.0, 1e3, doc="bias random walk, the channel's unit per sqrt(s)")
    range: float = _opt(0.0, 0.0, 1e6, doc="saturation at +-range (0 = none), the channel's "
                        "unit")
    gyro_lsb: float = _opt(0.0, 0.0, 1e3, doc="imu_body_front: the gyro's quantisation, rad/s")
    gyro_drift: float = _opt(0.0, 0.0, 1e3, doc="imu_body_front: the gyro's bias random walk, "
                             "rad/s per sqrt(s)")
    gyro_range: float = _opt(0.0, 0.0, 1e6, doc="imu_body_front: the gyro's saturation, rad/s")
    fail_from: float = _opt(0.0, 0.0, 1e6, doc="fault injection: the sensor fails at this "
                            "segment time, s (0 = never)")
    fail_until: float = _opt(0.0, 0.0, 1e6, doc="... and returns at this segment time, s "
                             "(0 = never returns)")
    fail_channel: int = _opt(0, 0, 2, doc="0: the whole topic falls silent; 1 or 2: only that "
                             "channel of the topic (in its field order) reads NaN, the topic "
                             "still comes (a broken wire)")

    @property
    def ideal(self) -> bool:
        """Every option off (the stream as the plant samples it)."""
        return all(getattr(self, f.name) == 0.0 for f in fields(self))


@dataclass(frozen=True)
class ModelParams:
    """Everything the plant and the controller's model know: msg_configs/model.yaml."""
    vehicle: VehicleParams
    bouc_wen: BoucWenParams
    tanh: TanhParams
    timing: TimingParams
    road: RoadParams
    sensors: SensorParams
    stream_imu_body_front: StreamParams = field(default_factory=StreamParams)
    stream_imu_body_rear: StreamParams = field(default_factory=StreamParams)
    stream_accel_axle_front: StreamParams = field(default_factory=StreamParams)
    stream_accel_axle_rear: StreamParams = field(default_factory=StreamParams)
    stream_damper_stroke: StreamParams = field(default_factory=StreamParams)

    def __post_init__(self) -> None:
        for name, s in zip(STREAM_NAMES, self.streams):
            if s.rate_hz > self.timing.plant_rate_hz:
                raise ParameterError(f"stream_{name}.rate_hz = {s.rate_hz!r}: must be <= the "
                                     f"plant rate {self.timing.plant_rate_hz:g} Hz")
            if name != "imu_body_front" and (s.gyro_lsb or s.gyro_drift or s.gyro_range):
                raise ParameterError(f"stream_{name}: gyro_* options belong to imu_body_front "
                                     f"(the only topic with a gyro)")
            if s.dropout >= 1.0:
                raise ParameterError(f"stream_{name}.dropout = {s.dropout!r}: must be in [0, 1) "
                                     f"(1 would lose every message)")
            if s.fail_channel > len(_STREAM_WIDTH[name]):
                raise ParameterError(f"stream_{name}.fail_channel = {s.fail_channel}: the topic "
                                     f"has {len(_STREAM_WIDTH[name])} channel(s)")
            if s.fail_until and s.fail_until <= s.fail_from:
                raise ParameterError(f"stream_{name}: fail_until must be after fail_from "
                                     f"(or 0: never returns)")
            if (s.burst_rate > 0.0) != (s.burst_length > 0.0):
                raise ParameterError(f"stream_{name}: burst_rate and burst_length go together "
                                     f"(both > 0, or both 0)")

    @property
    def streams(self) -> tuple[StreamParams, ...]:
        """The five sensor streams, STREAM_NAMES order."""
        return tuple(getattr(self, f"stream_{n}") for n in STREAM_NAMES)

    @property
    def ideal_streams(self) -> bool:
        return all(s.ideal for s in self.streams)


_SECTIONS = {"vehicle": VehicleParams, "bouc_wen": BoucWenParams, "tanh": TanhParams,
             "timing": TimingParams, "road": RoadParams, "sensors": SensorParams,
             **{f"stream_{n}": StreamParams for n in STREAM_NAMES}}

ALGORITHMS = ("passive", "skyhook", "skyhook2d_heave", "skyhook2d_pitch", "mixed_fxlms")


@dataclass(frozen=True)
class ControllerParams:
    """Controller selection, gains and constants (Section 3); each is a ROS parameter."""
    algorithm: str = _spec(doc="control law: a registered name (control/registry.py: the "
                           "built-ins, entry points of group mr_halfcar_ros.controllers, "
                           "passive_<current>A) or module:Class")
    passive_current: float = _spec(0.0, 1.33, doc="current of the passive controller, A")
    ideal_sensing: bool = _spec(doc="read true states instead of estimating them from sensors")
    g_f: float = _spec(0.0, 1e5, doc="front Skyhook gain g_vs,f (eq. 8), N s/m")
    g_r: float = _spec(0.0, 1e5, doc="rear Skyhook gain g_vs,r (eq. 8), N s/m")
    s_vs: float = _spec(1e-6, 1e3, doc="Bryson limit on v_s for 2-D Skyhook heave (eq. 10), m/s")
    s_ws: float = _spec(1e-6, 1e3, doc="Bryson limit on w_s for 2-D Skyhook pitch (eq. 10), rad/s")
    s_F: float = _spec(1e-3, 1e6, doc="Bryson limit on the damper forces (eq. 10), N")
    fxlms_taps: int = _spec(1, 4096, doc="FIR length M (eq. 19)")
    fxlms_mu: float = _spec(0.0, 2.0, doc="FxLMS step mu (eq. 19)")
    fxlms_leakage: float = _spec(0.0, 1.0, doc="FxLMS leakage gamma (eq. 19)")
    fxlms_zeta: float = _spec(0.0, 1.0, doc="FxLMS regulariser zeta (eq. 19)")
    c_avg: float = _spec(-1.0, 1e5, doc="fictitious rear damper, N s/m; < 0: from the tanh model")
    c_avg_v_ref: float = _spec(1e-3, 10.0, doc="velocity range of the c_avg average, m/s")
    estimator_f_hp: float = _spec(1e-3, 50.0, doc="leaky-integrator corner of the estimator, Hz")
    estimator_f_obs: float = _spec(0.1, 200.0, doc="stroke observer bandwidth, Hz")
    # safety (control/safety.py; defaults and reasons in msg_configs/controller.yaml)
    max_acceleration: float = _spec(1.0, 1e4, doc="plausibility limit |a| of each accelerometer "
                                    "reading, m/s^2 (a larger reading is rejected)")
    max_pitch_rate: float = _spec(1e-2, 1e3, doc="plausibility limit |w| of the gyro reading, "
                                  "rad/s")
    damper_travel: float = _spec(1e-3, 1.0, doc="damper travel from its static position, m "
                                 "(|stroke| beyond it is rejected as implausible)")
    sensor_timeout: float = _spec(1e-3, 60.0, doc="no sensor sample for this long (wall, s): the "
                                  "controller commands failsafe_current and reports ERROR")
    max_stamp_jump: float = _spec(1e-3, 3600.0, lo_open=False, doc="a sensor sample stamped "
                                  "more than this after its topic's last one (s) is a jump: "
                                  "rejected and counted (control/stamps.py)")
    failsafe_current: float = _spec(0.0, 1.33, doc="current commanded when the controller is "
                                    "blind (sensor timeout) or its output is not finite, A")
    fxlms_weight_limit: float = _spec(1.0, 1e9, doc="FxLMS filter taps beyond "
                                      "|h| > this (or non-finite) are reset to zero, N s/m")

    law_params: LawParams = field(default=(), metadata={
        "internal": True, "doc": "the laws' own parameters, '<law>.<name>' -> value"})

    def __post_init__(self) -> None:
        object.__setattr__(self, "law_params", _law_params(self.law_params))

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


def _read_yaml(path: Path) -> dict:
    try:
        data = load_yaml(path.read_bytes())
    except FileNotFoundError:
        raise ParameterError(f"parameter file not found: {path}") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        first = " ".join(str(exc).split())
        raise ParameterError(f"{path}: not valid YAML (text, UTF-8): {first}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ParameterError(f"{path}: expected a mapping at the top level")
    return data


def _merge(base: dict, override: Mapping, where: str) -> dict:
    out = dict(base)
    for key, value in override.items():
        if key not in base:
            raise ParameterError(f"{where}: unknown parameter {key!r}; "
                                 f"known: {', '.join(sorted(base))}")
        if isinstance(base[key], dict):
            if not isinstance(value, Mapping):
                raise ParameterError(f"{where}.{key}: expected a mapping")
            out[key] = _merge(base[key], value, f"{where}.{key}" if where else key)
        else:
            out[key] = value
    return out


def load_model_params(path: str | Path | None = None,
                      overrides: Mapping[str, Any] | None = None) -> ModelParams:
    """The paper's model (msg_configs/model.yaml), with a user file and/or a mapping on top."""
    data = _read_yaml(config_path("model.yaml"))
    if path is not None:
        data = _merge(data, _read_yaml(Path(path)), "")
    if overrides:
        data = _merge(data, overrides, "")
    return ModelParams(**{name: build(cls, data[name], name) for name, cls in _SECTIONS.items()})


def load_controller_params(path: str | Path | None = None,
                           overrides: Mapping[str, Any] | None = None) -> ControllerParams:
    """Controller defaults (msg_configs/controller.yaml), with a user file and/or a mapping on
    top."""
    data = _read_yaml(config_path("controller.yaml"))
    known = set(ControllerParams.__dataclass_fields__)
    law: dict[str, Any] = {}
    for extra in (_read_yaml(Path(path)) if path is not None else None, overrides):
        if extra:
            own, more = split_law_params(extra, known)
            law |= dict(_law_params(own.pop("law_params", None) or ())) | more
            data = _merge(data, own, "")
    if law:
        data["law_params"] = dict(data.get("law_params") or {}) | law
    return build(ControllerParams, data)
