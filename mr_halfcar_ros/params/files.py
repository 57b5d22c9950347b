"""Loading the parameters: the packaged defaults (msg_configs/), a user file and a mapping on
top, every key checked (an unknown one is an error that lists the known ones)."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mr_halfcar_ros.config import config_path
from mr_halfcar_ros.params.controller import ControllerParams, law_param_pairs, split_law_params
from mr_halfcar_ros.params.model import SECTIONS, ModelParams
from mr_halfcar_ros.params.schema import ParameterError, build, read_yaml_file


def _read_yaml(path: Path) -> dict:
    data = read_yaml_file(path)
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
    return ModelParams(**{name: build(cls, data[name], name) for name, cls in SECTIONS.items()})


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
            law |= dict(law_param_pairs(own.pop("law_params", None) or ())) | more
            data = _merge(data, own, "")
    if law:
        data["law_params"] = dict(data.get("law_params") or {}) | law
    return build(ControllerParams, data)
