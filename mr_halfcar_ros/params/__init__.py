"""Typed, validated parameters. The defaults live in `msg_configs/model.yaml` and
`msg_configs/controller.yaml` (the paper's values); a user file overrides any subset of them.

One module per concern: `schema` (field specs, YAML 1.2 numbers, building a dataclass from a
mapping), `model` (the model's sections), `streams` (the sensor streams' sections),
`controller` (the controller's parameters and the laws' own), `files` (loading the defaults, a
user file and overrides). The names below are the package's interface."""
from mr_halfcar_ros.params.controller import (
    ALGORITHMS,
    ControllerParams,
    LawParams,
    LawValue,
    split_law_params,
)
from mr_halfcar_ros.params.files import load_controller_params, load_model_params
from mr_halfcar_ros.params.model import (
    BoucWenParams,
    ModelParams,
    RoadParams,
    SensorParams,
    TanhParams,
    TimingParams,
    VehicleParams,
)
from mr_halfcar_ros.params.schema import (
    NumberLoader,
    ParameterError,
    build,
    describe,
    load_yaml,
    read_yaml_file,
)
from mr_halfcar_ros.params.streams import STREAM_NAMES, StreamParams

__all__ = ["ALGORITHMS", "STREAM_NAMES", "BoucWenParams", "ControllerParams", "LawParams",
           "LawValue", "ModelParams", "NumberLoader", "ParameterError", "RoadParams",
           "SensorParams", "StreamParams", "TanhParams", "TimingParams", "VehicleParams",
           "build", "describe", "load_controller_params", "load_model_params", "load_yaml",
           "read_yaml_file", "split_law_params"]
