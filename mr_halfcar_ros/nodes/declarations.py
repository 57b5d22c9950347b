"""The declaration tables of the package's three nodes (see `nodes.parameters`): every parameter's
name, default, range or choices, description and whether it is read-only, in one place per node.
A '/**' section of a --params-file reaches every node, so each node accepts the others' names
(`known_elsewhere`) and refuses only names that no node knows."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from functools import cache

from mr_halfcar_ros.control import registry
from mr_halfcar_ros.control.interface import LawParam
from mr_halfcar_ros.nodes import health
from mr_halfcar_ros.nodes.parameters import Param, names, positive_floats
from mr_halfcar_ros.nodes.recorder_progress import REPORT_EVERY
from mr_halfcar_ros.nodes.road_params import ROAD_TABLE
from mr_halfcar_ros.params import (
    ControllerParams,
    ParameterError,
    describe,
    load_controller_params,
    load_model_params,
)

# the paper's sweep (docs/model.md): 1.0 .. 10.0 Hz in steps of 0.1 Hz
PAPER_SWEEP = [round(1.0 + 0.1 * j, 10) for j in range(91)]
BACKENDS = ("auto", "numba", "numpy")
MODEL_FILE = Param("model_file", "", "YAML overriding msg_configs/model.yaml ('' = the paper's "
                   "model)", read_only=True)


def _recorder_lead_problem(value: int) -> str | None:
    # a recorder reports every REPORT_EVERY per-sample messages (one or two a sample): with a
    # lead of fewer samples the plant could wait for a report that its own wait holds back
    if 0 < value < REPORT_EVERY:
        return (f"recorder_lead = {value}: 0 (off) or at least {REPORT_EVERY} samples (a "
                f"recorder reports every {REPORT_EVERY} messages)")
    return None


@cache
def plant_table() -> tuple[Param, ...]:
    mp = load_model_params()
    return (
        Param("frequencies", PAPER_SWEEP, "bump frequencies of the program, Hz, in order (each "
              "> 0); one segment each", check=positive_floats("frequencies", "Hz")),
        Param("phase", "in", "rear wheel excitation: 'in' (in phase) or 'anti' (antiphase, "
              "delayed by 1/(2f))", choices=("in", "anti")),
        Param("dwell", 8.0, "segment length, s (each segment starts from rest)",
              lo=0.002, hi=3600.0),
        Param("eval_window", 4.0, "evaluation window at the end of each segment, s "
              "(0 < eval_window <= dwell)", lo=0.001, hi=3600.0),
        Param("amplitude", mp.road.amplitude, "bump velocity amplitude A, m/s",
              lo=1e-6, hi=100.0),
        Param("mode", "realtime", "'realtime' (1 kHz wall timer) or 'lockstep' (publishes "
              "/clock, waits for each command)", choices=("realtime", "lockstep"),
              read_only=True),
        Param("backend", "auto", "the plant's arithmetic: 'numba' (compiled kernels), 'numpy' "
              "(reference, several times slower) or 'auto' (numba where it imports); real time "
              "refuses a numpy plant that was not asked for by name", choices=BACKENDS,
              read_only=True),
        Param("command_timeout", 0.5, "wall-clock time without the expected command before "
              "the fallback applies, s", lo=0.001, hi=600.0),
        Param("fallback", "hold", "on command timeout: 'hold' the last command or 'failsafe' "
              "(apply failsafe_current)", choices=("hold", "failsafe")),
        Param("failsafe_current", load_controller_params().failsafe_current,
              "current of the 'failsafe' fallback, A (default: the controller's "
              "failsafe_current, a medium current that keeps the car damped)",
              lo=0.0, hi=mp.bouc_wen.i_max),
        Param("wait_for_controller", 10.0, "before the first segment, wait up to this long "
              "(wall, s) for a controller to match the topics; 0: do not wait",
              lo=0.0, hi=3600.0),
        Param("sensor_qos", "auto", "sensor topic reliability offered: 'auto' (reliable: matches "
              "every subscriber), 'contract' (best effort), 'reliable' or 'best_effort'",
              choices=("auto", "contract", "reliable", "best_effort"), read_only=True),
        Param("recorder_lead", 500, "lockstep: publish no control instant more than this many "
              "samples past what the slowest recorder reports taken on "
              "/halfcar/recorder_progress (its writers keep 1000 for a lagging reader); 0: do "
              "not wait for a recorder",
              lo=0, hi=900, check=_recorder_lead_problem, read_only=True),
        Param("recorder_timeout", 10.0, "lockstep: wall-clock time without a recorder's report "
              "that moves, while it holds the plant up, before the plant stops pacing on it "
              "(and runs on, or ends its program, if no other recorder holds it up), s",
              lo=0.001, hi=600.0),
        Param("max_catchup", 10, "realtime: most plant steps per timer tick when late (a tick "
              "up to this many periods late catches up; later, the plant slips whole control "
              "periods)", lo=1, hi=100),
        MODEL_FILE,
        *health.TABLE,
        *ROAD_TABLE,
    )


CONTROLLER_EXTRA = (
    Param("reset_on_segment", True, "reset estimator and adaptive state at each announced "
          "excitation segment (emulation; false on a real vehicle)"),
    Param("trigger", "sample", "'sample': control at every control instant of the sensor stream "
          "(deterministic); 'timer': 500 Hz timer on the latest estimate (the exact input; the "
          "streams input's own tick runs the law)",
          choices=("sample", "timer")),
    Param("sensor_qos", "auto", "sensor subscriptions: 'auto' (reliable with use_sim_time, else "
          "best effort), 'best_effort' or 'reliable'", choices=("auto", "best_effort", "reliable"),
          read_only=True),
    Param("input_sync", "auto", "sensor input: 'exact' (the five topics synchronised by exact "
          "stamp), 'streams' (each topic held as it comes, control/input_stage.py: own rates, "
          "clocks, delays, losses; lockstep needs the plant's sensor_sync) or 'auto' (streams "
          "when the model's sensor streams are not ideal)", choices=("auto", "exact", "streams"),
          read_only=True),
    Param("clock_timeout", 1.0, "use_sim_time: the sim clock standing still this long (wall, s) "
          "after the first sample is the blind fault (no /clock)", lo=0.01, hi=600.0),
    Param("autostart", True, "managed node: configure and activate at start (true); false: "
          "stay unconfigured until a lifecycle manager configures and activates it",
          read_only=True),
    MODEL_FILE,
    *health.TABLE,
)


def _controller_param(name: str, meta: dict, default, read_only: bool) -> Param:
    doc = meta.get("doc") or name
    choices = tuple(meta.get("choices") or ())
    lo, hi = meta.get("lo"), meta.get("hi")
    if meta["type"] not in ("float", float, "int", int) or lo is None or hi is None:
        lo = hi = None
    constraints = f"> {lo}" if meta.get("lo_open") and lo is not None and meta["type"] in (
        "float", float) else ""
    if choices:
        doc = f"{doc} ({' | '.join(choices)})"
    return Param(name, default, doc, lo=lo, hi=hi, choices=choices, read_only=read_only,
                 constraints=constraints)


ALGORITHM_CONSTRAINTS = ("one of: {}; an installed entry point (group "
                         "mr_halfcar_ros.controllers); passive_<current>A; or module:Class")


def law_table(specs: Mapping[str, Sequence[LawParam]]) -> tuple[Param, ...]:
    """The laws' own parameters `<prefix>.<name>` (control.interface.LawParam: type, default,
    range or choices, text), prefix -> specs as control.registry.law_specs gives them."""
    out = []
    for prefix, qs in specs.items():
        for q in qs:
            ranged = q.type in (int, float) and q.lo is not None and q.hi is not None
            out.append(Param(f"{prefix}.{q.name}", q.default, f"{q.doc} (law {prefix})",
                             lo=q.lo if ranged else None, hi=q.hi if ranged else None,
                             choices=q.choices))
    return tuple(out)


def module_law_table(algorithm: str) -> tuple[Param, ...]:
    """The own parameters of a `module:Class` law (not in controller_table: such a law is known
    only once named); () for any other name. ParameterError (one line) if it does not load."""
    if ":" not in algorithm:
        return ()
    cls, prefix, _ = registry.resolve(algorithm)
    return law_table({prefix: cls.parameters})


def undeclared_law_params(algorithm: str, table: Sequence[Param]) -> tuple[Param, ...]:
    """The parameters of the law `algorithm` missing from the node's `table`: a `module:Class`
    law switched to at run time without having been named at start (the controller node
    declares them then, so that they are ROS parameters like every other law's)."""
    have = {p.name for p in table}
    try:
        return tuple(p for p in module_law_table(algorithm) if p.name not in have)
    except ParameterError:              # it was built a moment ago: cannot happen in practice
        return ()


@cache
def _controller_fields() -> tuple[Param, ...]:
    defaults = load_controller_params()
    fields = tuple(_controller_param(n, meta, getattr(defaults, n), n == "ideal_sensing")
                   for n, meta in describe(ControllerParams).items())
    return tuple(dataclasses.replace(p, constraints=ALGORITHM_CONSTRAINTS.format(
        ", ".join(registry.BUILTINS))) if p.name == "algorithm" else p for p in fields)


def controller_table() -> tuple[Param, ...]:
    """Every ControllerParams field (ranges and text from `params.describe`, defaults from
    msg_configs/controller.yaml; `ideal_sensing` fixed at start-up), then the node's own, then
    the own parameters of every registered law (built-ins and the entry points installed now)."""
    return _controller_fields() + CONTROLLER_EXTRA + law_table(registry.law_specs()[0])


RECORDER_TABLE = (
    Param("bag", "", "bag directory to create (must not exist); '' = halfcar_<date>_<time>",
          read_only=True),
    Param("storage", "mcap", "'mcap' (default) or 'sqlite3'", choices=("mcap", "sqlite3"),
          read_only=True),
    Param("stamp", "header", "bag timestamps: 'header' (sample stamp) or 'receive'",
          choices=("header", "receive"), read_only=True),
    Param("sensor_qos", "best_effort", "sensor subscriptions: 'best_effort' (matches any plant) "
          "or 'reliable' (lossless with a lockstep plant while within its writers' 1000-sample "
          "history; beyond it losses are counted)", choices=("best_effort", "reliable"),
          read_only=True),
    Param("record_clock", False, "also record /clock", read_only=True),
    Param("topics", [""], "contract topic keys to record ([''] = all but clock and the "
          "recorder's own progress report)", read_only=True),
)


def known_to_others(node: str) -> tuple[str, ...]:
    """The parameter names of the package's other nodes than `node` ('plant', 'controller',
    'recorder')."""
    tables = {"plant": plant_table, "controller": controller_table,
              "recorder": lambda: RECORDER_TABLE}
    return tuple(n for key, table in tables.items() if key != node for n in names(table()))
