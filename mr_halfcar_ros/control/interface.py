"""The public control-law interface (docs/controllers.md): what a law gets at each control
instant, what it returns, its state and its own declared parameters.

A law is a subclass of `Controller`. The runtime (runtime.py) builds it once per parameter set
for N scenarios (N = 1 in the controller node, N rows in the batch engine) and calls `step(est)`
at every control instant, period `self.T` = 1 / control_rate_hz:

- `est`: `signals.Estimates`, each field an (N,) array (the estimator's, or the true states with
  `ideal_sensing`);
- `output = "force"` (default): implement `desired_forces(est) -> (F_f, F_r)`, axial forces (N,)
  each; the base `step` turns them into currents with the inverse tanh model (eq. 7), which also
  applies the semi-active limit (a force the damper cannot make gives 0 A) and [0, i_max];
- `output = "current"`: implement `currents(est) -> (N, 2)` array of currents in A;
- either way the runtime's output guard follows (safety.safe_currents: non-finite ->
  failsafe_current, clipped to [0, i_max]).

Parameters: the shared ones are `self.cp` (ControllerParams: gains g_f, g_r, ...); the law's own
are declared once in `parameters` (a tuple of `LawParam`) and arrive, validated and with their
defaults filled in, as the mapping `self.p`. Their full name is `<law name>.<name>`: a ROS
parameter of the controller node (with its descriptor), a key of a --params-file (flat or as a
`<law name>:` section) and of `mr-halfcar-sweep --set`.

State: `reset(mask)` at a segment start (mask (N,) bool: the scenarios to reset; None: all).
A parameter change builds a new object; `adopt(old)` is then called with the previous one of
the same class so the law may carry learnt state over (default: nothing is carried).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType, ModuleType
from typing import Any, ClassVar, NamedTuple

import numpy as np

from mr_halfcar_ros.model.damper import inverse_tanh_current
from mr_halfcar_ros.params import ControllerParams, LawValue, ModelParams, ParameterError
from mr_halfcar_ros.signals import Estimates

OUTPUTS = ("force", "current")
# the methods through which a law computes its currents (Controller._is_own_formula)
_OVERRIDABLE = frozenset(("step", "desired_forces", "currents", "forces_to_currents"))
_TYPES: dict[type, str] = {float: "a number", int: "an integer", bool: "true or false",
                           str: "a string"}


@dataclass(frozen=True)
class LawParam:
    """One parameter of a law: name, type (float, int, bool or str, also the ROS parameter's
    type), default, closed range [lo, hi] for numbers or `choices` for strings, and its text."""
    name: str
    type: type
    default: LawValue
    doc: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.type not in _TYPES:
            raise TypeError(f"LawParam {self.name}: type must be float, int, bool or str")
        if not self.name.isidentifier():
            raise TypeError(f"LawParam {self.name!r}: the name must be an identifier")
        self.check(self.default, self.name)

    def check(self, value: Any, where: str = "") -> LawValue:
        """The value as the declared type, or ParameterError with the reason."""
        where = where or self.name
        t = self.type
        ok = (isinstance(value, bool) if t is bool else
              isinstance(value, str) if t is str else
              (isinstance(value, int) or (isinstance(value, float) and value.is_integer()))
              and not isinstance(value, bool) if t is int else
              isinstance(value, (int, float)) and not isinstance(value, bool))
        if not ok:
            raise ParameterError(f"{where} = {value!r}: must be {_TYPES[t]}")
        value = t(value)
        if t is float and not math.isfinite(value):
            raise ParameterError(f"{where} = {value!r}: must be finite")
        if self.choices and value not in self.choices:
            raise ParameterError(f"{where} = {value!r}: must be one of {', '.join(self.choices)}")
        if self.lo is not None and value < self.lo or self.hi is not None and value > self.hi:
            raise ParameterError(f"{where} = {value!r}: must be in [{self.lo:g}, {self.hi:g}]")
        return value


class RowLaw(NamedTuple):
    """A law as the batch engine's compiled closed loop runs it on each scenario's row
    (accel/closed_loop.py, Controller.compiled_rows): `law` its formula (laws.LAW_*), `gains`
    (4,) the gains that formula reads, `tanh` the tanh model's (alpha0, alpha1, beta, gamma, c,
    k) for eq. 7, `filter` the law's FxLMS filter (fxlms.FxLMS, whose arrays the loop adapts in
    place) or None, `c_avg` the fictitious rear damper of eq. 19."""
    law: int
    gains: np.ndarray
    tanh: tuple[float, ...]
    filter: Any = None
    c_avg: float = 0.0


class Controller:
    """Base of every control law: Estimates in, currents (N, 2) out (see the module doc)."""
    name: ClassVar[str] = "base"
    parameters: ClassVar[tuple[LawParam, ...]] = ()
    output: ClassVar[str] = "force"

    def __init__(self, cp: ControllerParams, mp: ModelParams, n: int,
                 kernels: ModuleType | None = None,
                 values: Mapping[str, LawValue] | None = None) -> None:
        self.cp, self.mp, self.n, self.kernels = cp, mp, n, kernels
        self.T = 1.0 / mp.timing.control_rate_hz         # control period, s
        self.i_max = mp.bouc_wen.i_max
        self.p: Mapping[str, Any] = MappingProxyType(
            dict(values) if values is not None else {q.name: q.default for q in self.parameters})
        self._kernels = kernels
        th = mp.tanh
        self._tanh = (th.alpha0, th.alpha1, th.beta, th.gamma, th.c, th.k)

    def desired_forces(self, est: Estimates) -> tuple[np.ndarray, np.ndarray]:
        """output 'force': the law's axial forces F_alg,f and F_alg,r, (N,) each."""
        raise NotImplementedError(f"{type(self).__name__}: output 'force' needs desired_forces")

    def currents(self, est: Estimates) -> np.ndarray:
        """output 'current': the currents (N, 2), A."""
        raise NotImplementedError(f"{type(self).__name__}: output 'current' needs currents")

    def step(self, est: Estimates) -> np.ndarray:
        """Currents (N, 2): `currents`, or the forces through the inverse tanh model (eq. 7)."""
        if self.output == "current":
            return self.currents(est)
        F_f, F_r = self.desired_forces(est)
        return self.forces_to_currents(F_f, F_r, est)

    def forces_to_currents(self, F_f: np.ndarray, F_r: np.ndarray, est: Estimates) -> np.ndarray:
        """Eq. 7 with the semi-active limit, on the compiled kernel where there is one."""
        if self._kernels is not None:
            return self._kernels.inverse_tanh_currents(
                np.ascontiguousarray(F_f, dtype=float), np.ascontiguousarray(F_r, dtype=float),
                est.z_mr_f, est.z_mr_r, est.v_mr_f, est.v_mr_r, self._tanh, self.i_max)
        th = self.mp.tanh
        return np.stack([inverse_tanh_current(F_f, est.z_mr_f, est.v_mr_f, th, self.i_max),
                         inverse_tanh_current(F_r, est.z_mr_r, est.v_mr_r, th, self.i_max)],
                        axis=-1)

    def compiled_step(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """For one scenario on the compiled kernels: a function of the estimator's row of
        estimates ((1, 10), Estimates order) that returns what `step` would, (1, 2) currents, in
        one compiled call (accel/kernels.py), so that the runtime need not build an Estimates
        and run the law's Python on arrays of one entry. None (the default, and for every
        subclass that computes its currents in a way of its own): the runtime calls `step`."""
        return None

    def compiled_rows(self) -> RowLaw | None:
        """For N scenarios on the compiled kernels: the law as one of the formulas the batch
        engine's compiled closed loop knows (accel/closed_loop.py), which then runs it with the
        estimator and the plant per scenario, the numbers of `step` bit for bit
        (test_batch_compiled.py). None (the default, and for every subclass with a formula of
        its own): the batch engine calls `step` on all scenarios at once."""
        return None

    def _is_own_formula(self, cls: type[Controller]) -> bool:
        """Whether this object computes its currents as `cls` does: a subclass that overrides
        desired_forces, step or forces_to_currents or changes `output`, or an object given one
        of those methods of its own, has a formula of its own."""
        me = type(self)
        return (me.desired_forces is cls.desired_forces and me.step is Controller.step
                and me.forces_to_currents is Controller.forces_to_currents
                and me.output == cls.output and not _OVERRIDABLE & vars(self).keys())

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Segment start for the scenarios in `mask` (None: all): forget learnt state."""

    def adopt(self, old: Controller) -> None:
        """After a parameter change: `old` is the previous object of this class (same N)."""
