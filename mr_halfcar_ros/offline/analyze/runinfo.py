"""What a bag says about its run: the nodes' parameters, the model, and the controller in force
at each moment, hence the controller label of each segment (``results.controller_label``).

The parameters come from the run_params topic (each message a ROS ``--params-file`` mapping
``{node: {ros__parameters: {...}}}``, stamped by the recorder with the latest sample stamp it has
written), or, without that topic, from the recorder's copy of the latest set in the bag's
metadata (custom data ``mr_halfcar.run_params``). The run plan of mr-halfcar-run (custom data
``mr_halfcar.plan`` / ``mr_halfcar.controllers``) is read too, as a cross-check only.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from mr_halfcar_ros.contract import load_contract, namespace_of
from mr_halfcar_ros.offline.analyze.errors import AnalysisError
from mr_halfcar_ros.offline.bagio import Bag
from mr_halfcar_ros.offline.results import controller_label
from mr_halfcar_ros.params import (
    ControllerParams,
    ModelParams,
    ParameterError,
    load_controller_params,
    load_model_params,
)

CUSTOM_RUN_PARAMS = "mr_halfcar.run_params"      # recorder: latest --params-file set per node


@dataclass
class ControllerSetting:
    """A controller parameter set, published after the sample stamped `t` (ns): it governs the
    samples stamped after `t` (the recorder stamps a headerless run_params message with the
    latest sample stamp it has written)."""
    t: int
    params: ControllerParams
    node: str

    @property
    def label(self) -> str:
        return controller_label(self.params.algorithm, self.params.passive_current)


@dataclass
class RunInfo:
    """The run parameters stored with a bag: the nodes' parameters as published on the
    run_params topic (each message a --params-file mapping {node: {ros__parameters: {...}}}),
    or, without that topic, the recorder's copy of the latest set in the metadata's custom_data.
    `plan`: segment index -> controller parameters, if the bag's metadata holds the run plan of
    mr-halfcar-run (custom data mr_halfcar.plan / mr_halfcar.controllers), as a cross-check."""
    source: str
    controllers: list[ControllerSetting]
    plant: dict
    model: ModelParams
    model_source: str
    notes: list[str] = field(default_factory=list)
    plan: dict[int, ControllerParams] = field(default_factory=dict)

    def controller_for(self, start: int, last: int
                       ) -> tuple[ControllerSetting, list[ControllerSetting]]:
        """The setting in force for a segment whose samples are stamped start .. last, and any
        that replaced it before its last sample. A set stamped `start` counts as in force: it was
        published with the segment's announcement, before its first command."""
        before = [c for c in self.controllers if c.t <= start]
        current = before[-1] if before else self.controllers[0]
        changed = []
        for c in self.controllers:
            if start < c.t < last and c.params != (changed[-1] if changed else current).params:
                changed.append(c)
        return current, changed

    @property
    def namespace(self) -> str | None:
        """The car's namespace, from its controller's node name ("/car1/controller" ->
        "/car1"); None if the bag holds controllers of several (or a name without a "/")."""
        spaces = {namespace_of(c.node) for c in self.controllers if c.node.startswith("/")}
        return spaces.pop() if len(spaces) == 1 else None


def _params_documents(text: str, where: str) -> dict[str, dict]:
    """node -> its ros__parameters, from one --params-file YAML text."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise AnalysisError(f"{where}: run parameters are not valid YAML: "
                            f"{str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise AnalysisError(f"{where}: run parameters are not a --params-file mapping")
    out = {}
    for node, body in data.items():
        if isinstance(body, dict) and isinstance(body.get("ros__parameters"), dict):
            out[str(node)] = body["ros__parameters"]
    return out


def _controller_params(values: dict, where: str) -> ControllerParams:
    """The controller parameters among a node's stored values (others, e.g. ROS's own, ignored)."""
    known = set(ControllerParams.__dataclass_fields__)
    try:
        return load_controller_params(overrides={
            k: v for k, v in values.items()
            if k in known or ("." in k and not k.startswith("qos_overrides."))})   # law params
    except ParameterError as exc:
        raise AnalysisError(f"{where}: stored controller parameters: {exc}") from None


def _model(plant: dict, where: str) -> tuple[ModelParams, str, list[str]]:
    """The model of the run (its plant's model_file), where it came from, and notes."""
    model_file = str(plant.get("model_file") or "")
    if not model_file:
        return load_model_params(), "the paper's model (msg_configs/model.yaml; model_file '')", []
    if not Path(model_file).is_file():
        return (load_model_params(), "package defaults (msg_configs/model.yaml)",
                [f"the run's model_file {model_file} is not readable here: the package's "
                 f"model was used for the analysis (plant rate, current range, batch reference)"])
    try:
        return load_model_params(model_file), f"model_file {model_file}", []
    except ParameterError as exc:
        raise AnalysisError(f"{where}: model_file {model_file}: {exc}") from None


def load_run_info(bag: Bag, to_sample_time: Callable[[int], int]) -> RunInfo:
    """The run parameters of `bag` (see RunInfo); `to_sample_time` maps bag time to sample time."""
    topic = load_contract()["run_params"].name
    docs: list[tuple[int, str, dict]] = []
    if topic in bag.topics:
        source = f"topic {topic}"
        for t, msg in bag.read_messages(topic):
            for node, values in _params_documents(msg.data, f"{bag.path}: {topic}").items():
                docs.append((int(to_sample_time(t)), node, values))
    if not docs and CUSTOM_RUN_PARAMS in bag.custom_data:
        source = f"metadata.yaml custom_data {CUSTOM_RUN_PARAMS} (latest set only)"
        for node, values in _params_documents(bag.custom_data[CUSTOM_RUN_PARAMS],
                                              f"{bag.path}: custom_data").items():
            docs.append((-(2 ** 62), node, values))
    where = f"{bag.path}: {source}" if docs else str(bag.path)
    controllers: list[ControllerSetting] = []
    for t, node, v in docs:
        if "algorithm" in v:
            c = ControllerSetting(t, _controller_params(v, where), node)
            # a parameter change arrives as one message per parameter, all at one stamp: only
            # the last set at a stamp is ever in force
            if controllers and controllers[-1].t == t and controllers[-1].node == node:
                controllers[-1] = c
            else:
                controllers.append(c)
    plants = [v for _, _, v in docs if "dwell" in v or "frequencies" in v]
    if not controllers:
        raise AnalysisError(f"{bag.path}: no controller parameters stored with the bag (no "
                            f"{topic} message from a controller, no custom_data "
                            f"{CUSTOM_RUN_PARAMS}): the controller of its segments is unknown")
    controllers.sort(key=lambda c: c.t)
    plant = plants[-1] if plants else {}
    model, msrc, notes = _model(plant, where)
    if not plants:
        notes.append("no plant parameters stored: the package's model was assumed")
    return RunInfo(source, controllers, plant, model, msrc, notes, _plan(bag))


def _plan(bag: Bag) -> dict[int, ControllerParams]:
    """mr-halfcar-run's plan (custom data), segment index -> controller parameters; {} if absent
    or unreadable (it is only a cross-check)."""
    custom = bag.custom_data
    try:
        plan = yaml.safe_load(custom.get("mr_halfcar.plan", "") or "null")
        configs = yaml.safe_load(custom.get("mr_halfcar.controllers", "") or "null")
        if not isinstance(plan, list) or not isinstance(configs, dict):
            return {}
        return {int(p["index"]): _controller_params(configs[p["controller"]], "plan")
                for p in plan}
    except (yaml.YAMLError, KeyError, TypeError, ValueError, AnalysisError):
        return {}
