"""`mr-halfcar-reproduce --out DIR`: the paper's whole evaluation (Section 4) regenerated with
this project's numbers, as PNG figures and one Markdown report, DIR/report.md.

What it does, in order (each step's many simulations go into as few `run_batch` calls as possible,
because the batch engine is vectorised over scenarios):

1. Optimisation of the non-adaptive controllers by a batched pattern search (`PatternSearch`):
   a coarse grid first, then full 3^d stencils around the incumbent, halving the step when the
   centre stays best, down to a few percent. Every optimiser's proposals of one round, for both
   sensing modes, run in ONE batch.
   - quarter Skyhook (g_f, g_r), objective: the paper's averaged index
     J_avg = (J_vs in phase + J_ws antiphase) / 2; the coarse stage is the paper's own two lines
     (equal front/rear gains; g_f = 1800 with g_r varied), which are also Fig. 7;
   - 2-D heave Skyhook s_vs, objective J_vs in phase ("optimised with respect to heave", Fig. 9a);
   - 2-D pitch Skyhook s_ws, objective J_ws antiphase (Fig. 9b).
   The flatness of each optimum is reported as the range of evaluated gains within 1 % of it.
2. The optimised controllers and the mixed Skyhook/FxLMS (front gain = the optimised g_f), plus
   two FxLMS diagnostics (mu = 0: front Skyhook + rear c_avg damper only; leakage 0.9999).
3. The noise of the indices: the key configurations re-run with 8 instead of 4 RK4 substeps;
   the largest change of a J is the noise level the claims are judged against.
4. Fig. 6 time traces; an instrumented run of the mixed controller that records what its FIR
   puts out next to the c_avg term, and the steady state a leaky normalised LMS can reach.
5. The claims of SPEC.md ("Results the project should reproduce") evaluated from the numbers by
   `evaluate_claims`, for ideal sensing (the paper's setting) and for the sensor-based estimator.
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mr_halfcar_ros.accel.backend import kernels_for
from mr_halfcar_ros.control.fxlms import StateSpaceFilter, rear_secondary_path
from mr_halfcar_ros.control.laws import MixedFxLMS, c_avg_of
from mr_halfcar_ros.offline.batch import (
    PHASES,
    Scenario,
    prepare,
    run_batch,
    sample_counts,
    sweep_scenarios,
)
from mr_halfcar_ros.offline.cli import CliParser, UsageError, parse_freqs, positive_float
from mr_halfcar_ros.offline.evaluation import SIGNALS, quality_index, transmissibilities_from_sums
from mr_halfcar_ros.offline.plots import save_png
from mr_halfcar_ros.offline.results import (
    REFERENCE_LABEL,
    TransmissibilityRow,
    compute_indices,
    format_index_table,
    out_dir_problem,
)
from mr_halfcar_ros.params import (
    ControllerParams,
    ModelParams,
    ParameterError,
    load_controller_params,
    load_model_params,
)
from mr_halfcar_ros.signals import GroundTruth

T_NAMES = ("T_vs", "T_ws", "T_as", "T_es")
MODES = ("ideal", "estimator")                 # ideal_sensing True / False
MODE_TITLES = {"ideal": "ideal sensing (the paper's setting: true states)",
               "estimator": "sensor-based estimator"}
PAPER_GAINS = (1800.0, 1400.0)
CONTROLLED = ("skyhook", "skyhook2d_heave", "skyhook2d_pitch", "mixed_fxlms")
FINAL_LABELS = (REFERENCE_LABEL,) + CONTROLLED

# --- the claim rules (fixed before any run; see evaluate_claims) -----------------------------
RESONANCE_HZ, RESONANCE_TOL_HZ = 2.0, 0.3      # "close to 2 Hz": within +-0.3 Hz
PITCH_HZ, PITCH_TOL_HZ = 4.8, 0.5              # "near 4.8 Hz": within +-0.5 Hz
COMPARABLE_J = 0.05                            # "comparable": |dJ| <= 0.05 (5 % of passive)
CLEARLY_J = 0.05                               # "clearly better": dJ >= 0.05 and above noise
FLAT_REL = 0.01                                # "flat": J within 1 % of the optimum
WIDE_REL = 0.5                                 # "wide": the 1 % region spans >= 50 % of g*

HOLDS, FAILS, NOISE = "holds", "does not hold", "within noise"


# =============================================================================================
# The optimiser: a batched pattern search for a noisy objective
# =============================================================================================

Point = tuple[float, ...]


class PatternSearch:
    """Derivative-free minimiser of a noisy objective, asked for points in batches.

    Start: evaluate `initial` (a coarse grid, any list of points); the incumbent is the best.
    Then, repeatedly, evaluate the full stencil incumbent + step * k, k in {-1, 0, 1}^d (in log
    coordinates for `log` dimensions), clipped to `bounds`: if a stencil point beats the centre,
    move there with the same step; if the centre stays best, halve the step, or stop once every
    step is <= `xtol` (so the last stencil evaluated had steps <= xtol). With noise, the step
    never needs to go below what the objective can resolve: set xtol to a few percent.

    Usage: `while (pts := s.ask()): s.tell({p: f(p) for p in pts})`; then `s.best`. Points are
    rounded (integers/`resolution` for linear dimensions, 4 significant digits for log ones) so
    that stencils on the same lattice reuse evaluations."""

    def __init__(self, initial: Sequence[Sequence[float]], step: Sequence[float],
                 xtol: Sequence[float], bounds: Sequence[tuple[float, float]],
                 log: Sequence[bool] | None = None, resolution: Sequence[float] | None = None,
                 max_iter: int = 30) -> None:
        self.d = len(step)
        self.log = tuple(log) if log is not None else (False,) * self.d
        self.res = tuple(resolution) if resolution is not None else (1.0,) * self.d
        if not (len(xtol) == len(bounds) == len(self.log) == len(self.res) == self.d):
            raise ValueError("step, xtol, bounds, log and resolution need one entry per dimension")
        if not initial:
            raise ValueError("need at least one initial point")
        for lo, hi in bounds:
            if not lo < hi:
                raise ValueError(f"bad bounds {lo}..{hi}")
        self.bounds = tuple((float(lo), float(hi)) for lo, hi in bounds)
        for b, lg in zip(self.bounds, self.log):
            if lg and b[0] <= 0.0:
                raise ValueError("a log dimension needs positive bounds")
        self.step = np.array(step, dtype=float)      # in transformed coordinates
        self.xtol = np.array(xtol, dtype=float)
        self.max_iter = max_iter
        self.history: dict[Point, float] = {}
        self.path: list[tuple[Point, tuple[float, ...]]] = []   # (centre, step) per stencil
        self._initial = [self._round(np.asarray(p, dtype=float)) for p in initial]
        self._pending: list[Point] = []
        self._centre: Point | None = None
        self._iter = 0
        self.done = False

    # coordinates ------------------------------------------------------------------------------
    def _to_u(self, x: Sequence[float]) -> np.ndarray:
        return np.array([math.log(v) if lg else v for v, lg in zip(x, self.log)], dtype=float)

    def _round(self, x: np.ndarray) -> Point:
        out = []
        for v, (lo, hi), lg, r in zip(x, self.bounds, self.log, self.res):
            v = min(max(float(v), lo), hi)
            if lg:
                v = float(f"{v:.4g}")
            else:
                v = round(v / r) * r
                v = float(round(v, 9))
            out.append(v)
        return tuple(out)

    def _stencil(self, centre: Point) -> list[Point]:
        u0 = self._to_u(centre)
        pts = []
        for k in itertools.product((-1, 0, 1), repeat=self.d):
            u = u0 + self.step * np.array(k, dtype=float)
            x = np.array([math.exp(v) if lg else v for v, lg in zip(u, self.log)])
            pts.append(self._round(x))
        return list(dict.fromkeys(pts))

    # ask / tell -------------------------------------------------------------------------------
    def ask(self) -> list[Point]:
        """Points to evaluate next (none already evaluated); [] when the search is done."""
        if self.done:
            return []
        if self._centre is None:
            self._pending = [p for p in dict.fromkeys(self._initial) if p not in self.history]
            if self._pending:
                return list(self._pending)
            self._centre = min(self._initial, key=lambda p: self.history[p])
        while True:
            stencil = self._stencil(self._centre)
            self._pending = [p for p in stencil if p not in self.history]
            if self._pending:
                return list(self._pending)
            self.path.append((self._centre, tuple(float(s) for s in self.step)))
            best = min(stencil, key=lambda p: (self.history[p], p != self._centre))
            if best == self._centre or self.history[best] >= self.history[self._centre]:
                if np.all(self.step <= self.xtol * (1 + 1e-9)):
                    self.done = True
                    return []
                self.step = np.maximum(self.step / 2.0, np.minimum(self.step, self.xtol))
            else:
                self._centre = best
            self._iter += 1
            if self._iter >= self.max_iter:
                self.done = True
                return []

    def tell(self, values: Mapping[Sequence[float], float]) -> None:
        for p, v in values.items():
            key = tuple(float(x) for x in p)
            if not math.isfinite(float(v)):
                v = math.inf
            self.history[key] = float(v)
        missing = [p for p in self._pending if p not in self.history]
        if missing:
            raise ValueError(f"tell() is missing values for {missing}")
        self._pending = []
        if self._centre is None:
            self._centre = min(dict.fromkeys(self._initial), key=lambda p: self.history[p])

    @property
    def best(self) -> tuple[Point, float]:
        """The incumbent (the lowest value evaluated) and its value."""
        p = min(self.history, key=lambda q: self.history[q])
        return p, self.history[p]

    def flat_region(self, rel: float = FLAT_REL) -> tuple[list[tuple[float, float]], int]:
        """Per dimension (min, max) of the evaluated points within `rel` of the best value, and
        how many points that is."""
        _, f0 = self.best
        pts = [p for p, v in self.history.items() if v <= f0 * (1.0 + rel) + 1e-15]
        return [(min(p[i] for p in pts), max(p[i] for p in pts)) for i in range(self.d)], len(pts)


def minimise(f_batch: Callable[[list[Point]], Sequence[float]], search: PatternSearch
             ) -> tuple[Point, float]:
    """Drive `search` with an objective that takes a list of points and returns their values."""
    while True:
        pts = search.ask()
        if not pts:
            return search.best
        search.tell(dict(zip(pts, f_batch(pts))))


def flat_interval(x: Sequence[float], y: Sequence[float], rel: float = FLAT_REL
                  ) -> tuple[float, float, float, float]:
    """Along a 1-D scan: (argmin, min, lo, hi), [lo, hi] the contiguous run of scan points
    around the minimum whose value is within `rel` of it."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    x, y = x[order], y[order]
    k = int(np.argmin(y))
    lim = y[k] * (1.0 + rel)
    lo = hi = k
    while lo > 0 and y[lo - 1] <= lim:
        lo -= 1
    while hi < len(y) - 1 and y[hi + 1] <= lim:
        hi += 1
    return float(x[k]), float(y[k]), float(x[lo]), float(x[hi])


# =============================================================================================
# Plan (grids) and the cached evaluation of controller configurations
# =============================================================================================

@dataclass(frozen=True)
class Plan:
    freqs: tuple[float, ...]
    dwell: float
    eval_window: float
    equal_gains: tuple[float, ...]          # Fig. 7, g_f = g_r
    g_f_line: float                         # Fig. 7, g_f fixed ...
    g_r_line: tuple[float, ...]             # ... and g_r varied
    gain_step: float                        # first stencil step of the (g_f, g_r) search
    gain_xtol: float
    s_vs_grid: tuple[float, ...]
    s_ws_grid: tuple[float, ...]
    log_step: float                         # first stencil step, in ln(s)
    log_xtol: float
    diag_freqs: tuple[float, ...]           # FxLMS diagnostics
    noise_substeps: int = 8
    quick: bool = False


def full_plan(freqs: Sequence[float], dwell: float, eval_window: float) -> Plan:
    return Plan(tuple(freqs), dwell, eval_window,
                equal_gains=tuple(float(g) for g in range(0, 4001, 200)),
                g_f_line=1800.0, g_r_line=tuple(float(g) for g in range(0, 4001, 200)),
                gain_step=400.0, gain_xtol=100.0,
                s_vs_grid=tuple(np.round(np.geomspace(0.04, 1.6, 13), 4)),
                s_ws_grid=tuple(np.round(np.geomspace(0.04, 1.6, 13), 4)),
                log_step=math.log(1.36) / 2, log_xtol=math.log(1.05),
                diag_freqs=(1.5, 2.0, 3.0, 4.8, 7.0))


def quick_plan(freqs: Sequence[float], dwell: float, eval_window: float) -> Plan:
    return Plan(tuple(freqs), dwell, eval_window,
                equal_gains=(600.0, 1800.0, 3600.0), g_f_line=1800.0, g_r_line=(700.0, 1400.0),
                gain_step=600.0, gain_xtol=600.0,
                s_vs_grid=(0.1, 0.3, 0.9), s_ws_grid=(0.1, 0.3, 0.9),
                log_step=math.log(1.7), log_xtol=math.log(1.7),
                diag_freqs=(2.0, 4.8), quick=True)


class Evaluator:
    """Runs controller configurations over plan.freqs x both phases and caches their
    transmissibility curves; many configurations go into one run_batch."""

    def __init__(self, mp: ModelParams, freqs: Sequence[float], dwell: float, eval_window: float,
                 progress: bool, log: Callable[[str], None]) -> None:
        self.mp, self.freqs = mp, np.asarray(freqs, dtype=float)
        self.dwell, self.eval_window = dwell, eval_window
        self.progress, self.log = progress, log
        self.cache: dict[ControllerParams, dict[str, dict[str, np.ndarray]]] = {}
        self.n_scenarios = 0
        self.reference: ControllerParams | None = None

    def run(self, configs: Sequence[ControllerParams], desc: str) -> None:
        new = [c for c in dict.fromkeys(configs) if c not in self.cache]
        if not new:
            return
        scenarios = sweep_scenarios(new, PHASES, self.freqs)
        self.log(f"{desc}: {len(new)} configurations x {len(PHASES)} phases x "
                 f"{self.freqs.size} frequencies = {len(scenarios)} scenarios of {self.dwell:g} s")
        t0 = time.perf_counter()
        res = run_batch(scenarios, self.mp, dwell=self.dwell, eval_window=self.eval_window,
                        progress=self.progress, desc=desc)
        self.log(f"  {time.perf_counter() - t0:.1f} s")
        self.n_scenarios += len(scenarios)
        shape = (len(new), len(PHASES), self.freqs.size)
        T = {n: res.T[n].reshape(shape) for n in T_NAMES}
        for i, c in enumerate(new):
            self.cache[c] = {p: {n: T[n][i, j].copy() for n in T_NAMES}
                             for j, p in enumerate(PHASES)}

    def T(self, cfg: ControllerParams, phase: str) -> dict[str, np.ndarray]:
        return self.cache[cfg][phase]

    def J(self, cfg: ControllerParams, phase: str, t_name: str) -> float:
        T0 = self.cache[self.reference][phase][t_name]
        return quality_index(self.freqs, self.cache[cfg][phase][t_name], T0)

    def j_pair(self, cfg: ControllerParams) -> dict[str, float]:
        """The paper's two velocity indices and their average."""
        j_vs, j_ws = self.J(cfg, "in", "T_vs"), self.J(cfg, "anti", "T_ws")
        return {"J_vs": j_vs, "J_ws": j_ws, "J_avg": 0.5 * (j_vs + j_ws)}

    def rows(self, labelled: Sequence[tuple[str, ControllerParams]]) -> list[TransmissibilityRow]:
        out = []
        for label, cfg in labelled:
            for p in PHASES:
                T = self.cache[cfg][p]
                for k, f in enumerate(self.freqs):
                    out.append(TransmissibilityRow(label, p, float(f),
                                                   *(float(T[n][k]) for n in T_NAMES)))
        return out


# =============================================================================================
# Claims
# =============================================================================================

@dataclass(frozen=True)
class Claim:
    key: str
    claim: str
    measured: str
    verdict: str
    rule: str


@dataclass
class ClaimInputs:
    """Everything the claims are decided from, as plain numbers (a test can build one by hand).
    curves: label -> phase -> T name -> values at `freqs`, for FINAL_LABELS; J: label ->
    {'J_vs': in-phase heave index, 'J_ws': antiphase pitch index}."""
    freqs: np.ndarray
    curves: dict[str, dict[str, dict[str, np.ndarray]]]
    J: dict[str, dict[str, float]]
    noise: float
    sky_opt: tuple[float, float]
    J_avg_opt: float
    J_avg_paper: float
    equal_opt: float
    equal_flat: tuple[float, float]
    flat_box: tuple[tuple[float, float], tuple[float, float]]


def claim_inputs_from(freqs: np.ndarray, curves: Mapping[str, Mapping[str, Mapping[str, np.ndarray]]],
                      J: Mapping[str, Mapping[str, float]], J_paper: Mapping[str, float],
                      quarter: PatternSearch, equal: Sequence[tuple[float, dict]],
                      noise: float) -> ClaimInputs:
    """ClaimInputs from the numbers: curves and J (j_pair dicts) of FINAL_LABELS, J of quarter
    Skyhook at the paper's gains, the (g_f, g_r) search and the equal-gain scan [(g, j_pair)]."""
    eq_opt, _, eq_lo, eq_hi = flat_interval([g for g, _ in equal], [j["J_avg"] for _, j in equal])
    (g_f, g_r), j_opt = quarter.best
    box, _ = quarter.flat_region()
    return ClaimInputs(freqs=np.asarray(freqs, dtype=float),
                       curves={lab: dict(curves[lab]) for lab in FINAL_LABELS},
                       J={lab: {"J_vs": J[lab]["J_vs"], "J_ws": J[lab]["J_ws"]} for lab in FINAL_LABELS},
                       noise=noise, sky_opt=(g_f, g_r), J_avg_opt=j_opt,
                       J_avg_paper=J_paper["J_avg"], equal_opt=eq_opt,
                       equal_flat=(eq_lo, eq_hi), flat_box=(box[0], box[1]))


def claim_inputs(ev: Evaluator, final: Mapping[str, ControllerParams],
                 paper_cfg: ControllerParams, quarter: PatternSearch,
                 equal: Sequence[tuple[float, dict]], noise: float) -> ClaimInputs:
    """ClaimInputs straight from an Evaluator's runs (`final` maps FINAL_LABELS to configs)."""
    return claim_inputs_from(ev.freqs, {lab: {p: ev.T(cfg, p) for p in PHASES}
                                        for lab, cfg in final.items()},
                             {lab: ev.j_pair(cfg) for lab, cfg in final.items()},
                             ev.j_pair(paper_cfg), quarter, equal, noise)


def scan_roughness(scans: Sequence[Sequence[tuple[float, dict]]],
                   keys: Sequence[str] = ("J_vs", "J_ws", "J_avg")) -> float:
    """Noise of J seen as roughness along evenly spaced 1-D scans: fourth differences
    d4 = y[k] - 4 y[k+1] + 6 y[k+2] - 4 y[k+3] + y[k+4] cancel any cubic trend, and for white
    noise of std s have std s*sqrt(70). Returns the pooled sqrt(mean(d4^2) / 70) (what smooth
    curvature is left still counts as noise: an upper bound)."""
    d4 = []
    for scan in scans:
        for key in keys:
            y = np.array([j[key] for _, j in scan], dtype=float)
            if y.size >= 5:
                d4.append(y[:-4] - 4.0 * y[1:-3] + 6.0 * y[2:-2] - 4.0 * y[3:-1] + y[4:])
    if not d4:
        return 0.0
    d = np.concatenate(d4)
    return float(np.sqrt(np.mean(d * d) / 70.0))


def noise_level(noise_rows: Sequence[tuple[str, str, dict, dict]], scans: Sequence,
                mode: str) -> dict[str, float]:
    """The J noise the claims are judged against: the larger of the largest change under the
    substep perturbation and twice the scan roughness."""
    deltas = [abs(a[k] - b[k]) for m, _, a, b in noise_rows if m == mode
              for k in ("J_vs", "J_ws", "J_avg")]
    sub_max = float(max(deltas)) if deltas else 0.0
    sub_rms = float(np.sqrt(np.mean(np.square(deltas)))) if deltas else 0.0
    sigma = scan_roughness(scans)
    return {"level": max(sub_max, 2.0 * sigma), "substeps_max": sub_max, "substeps_rms": sub_rms,
            "scan_sigma": sigma}


def _diff_verdict(delta: float, noise: float) -> str:
    """delta > 0 supports the claim."""
    if abs(delta) <= noise:
        return NOISE
    return HOLDS if delta > 0 else FAILS


def evaluate_claims(m: ClaimInputs) -> list[Claim]:
    """SPEC.md's list of results to reproduce, each decided from `m` by a fixed rule."""
    f = np.asarray(m.freqs, dtype=float)
    n = m.noise
    J = m.J
    out: list[Claim] = []

    # C1 heave resonance
    ref_in = m.curves[REFERENCE_LABEL]["in"]["T_vs"]
    f_peak = float(f[int(np.argmax(ref_in))])
    f_sky = float(f[int(np.argmax(m.curves["skyhook"]["in"]["T_vs"]))])
    out.append(Claim("C1", "Heave resonance close to 2 Hz for in-phase excitation",
                     f"peak of T_vs (in phase): passive 0 A at {f_peak:.1f} Hz, "
                     f"quarter Skyhook at {f_sky:.1f} Hz",
                     HOLDS if abs(f_peak - RESONANCE_HZ) <= RESONANCE_TOL_HZ else FAILS,
                     f"passive 0 A peak within {RESONANCE_HZ:g} +- {RESONANCE_TOL_HZ:g} Hz"))

    # C2 pitch differences
    spread = (np.max([m.curves[c]["anti"]["T_es"] for c in CONTROLLED], axis=0)
              - np.min([m.curves[c]["anti"]["T_es"] for c in CONTROLLED], axis=0))
    k = int(np.argmax(spread))
    out.append(Claim("C2", "Pitch differences largest near 4.8 Hz antiphase",
                     f"largest spread of T_es (antiphase) among the 4 controllers: "
                     f"{spread[k]:.3f} at {f[k]:.1f} Hz",
                     HOLDS if abs(f[k] - PITCH_HZ) <= PITCH_TOL_HZ else FAILS,
                     f"argmax within {PITCH_HZ:g} +- {PITCH_TOL_HZ:g} Hz"))

    # C3 quarter Skyhook: good heave, weaker pitch (against the best of the other three)
    others = [c for c in CONTROLLED if c != "skyhook"]
    best_vs = min(others, key=lambda c: J[c]["J_vs"])
    d_heave = J["skyhook"]["J_vs"] - J[best_vs]["J_vs"]
    out.append(Claim("C3a", "Quarter Skyhook: good heave",
                     f"J_vs: skyhook {J['skyhook']['J_vs']:.3f}, best other ({best_vs}) "
                     f"{J[best_vs]['J_vs']:.3f}",
                     HOLDS if d_heave <= max(COMPARABLE_J, n) else FAILS,
                     f"skyhook J_vs at most {COMPARABLE_J:g} (or the noise) above the best "
                     f"other controller's"))
    best_ws = min(others, key=lambda c: J[c]["J_ws"])
    d_pitch = J["skyhook"]["J_ws"] - J[best_ws]["J_ws"]
    out.append(Claim("C3b", "Quarter Skyhook: weaker pitch",
                     f"J_ws: skyhook {J['skyhook']['J_ws']:.3f}, best other ({best_ws}) "
                     f"{J[best_ws]['J_ws']:.3f}",
                     _diff_verdict(d_pitch, n),
                     "skyhook J_ws above the best other controller's by more than the noise"))

    # C4/C5 mixed vs quarter Skyhook
    d4 = J["mixed_fxlms"]["J_vs"] - J["skyhook"]["J_vs"]
    out.append(Claim("C4", "Mixed Skyhook/FxLMS: comparable heave for in-phase excitation",
                     f"J_vs: mixed {J['mixed_fxlms']['J_vs']:.3f}, skyhook "
                     f"{J['skyhook']['J_vs']:.3f} (diff {d4:+.3f})",
                     HOLDS if abs(d4) <= max(COMPARABLE_J, n) else FAILS,
                     f"|diff| <= {COMPARABLE_J:g} (or the noise)"))
    d5 = J["skyhook"]["J_ws"] - J["mixed_fxlms"]["J_ws"]
    v5 = NOISE if abs(d5) <= n else (HOLDS if d5 >= max(CLEARLY_J, n) else FAILS)
    out.append(Claim("C5", "Mixed Skyhook/FxLMS: clearly better pitch for antiphase excitation",
                     f"J_ws: mixed {J['mixed_fxlms']['J_ws']:.3f}, skyhook "
                     f"{J['skyhook']['J_ws']:.3f} (mixed better by {d5:+.3f})",
                     v5, f"mixed better by >= {CLEARLY_J:g} and by more than the noise"))

    # C6 2-D Skyhook trade-off
    d6a = J["skyhook2d_heave"]["J_ws"] - J["skyhook2d_pitch"]["J_ws"]
    out.append(Claim("C6a", "2-D Skyhook tuned for heave worsens pitch",
                     f"J_ws: heave-tuned {J['skyhook2d_heave']['J_ws']:.3f}, pitch-tuned "
                     f"{J['skyhook2d_pitch']['J_ws']:.3f}",
                     _diff_verdict(d6a, n), "heave-tuned J_ws above pitch-tuned by > noise"))
    d6b = J["skyhook2d_pitch"]["J_vs"] - J["skyhook2d_heave"]["J_vs"]
    out.append(Claim("C6b", "... and vice versa (tuned for pitch worsens heave)",
                     f"J_vs: pitch-tuned {J['skyhook2d_pitch']['J_vs']:.3f}, heave-tuned "
                     f"{J['skyhook2d_heave']['J_vs']:.3f}",
                     _diff_verdict(d6b, n), "pitch-tuned J_vs above heave-tuned by > noise"))

    # C7 Skyhook optimum and flatness
    d7 = m.J_avg_paper - m.J_avg_opt
    tol7 = max(FLAT_REL * m.J_avg_opt, n)
    out.append(Claim("C7a", "Skyhook's optimum near g_f = 1800, g_r = 1400",
                     f"optimum g_f = {m.sky_opt[0]:.0f}, g_r = {m.sky_opt[1]:.0f}, J_avg "
                     f"{m.J_avg_opt:.4f}; at 1800/1400 J_avg {m.J_avg_paper:.4f} (+{d7:.4f})",
                     HOLDS if d7 <= tol7 else FAILS,
                     "J_avg at 1800/1400 within 1 % (or the noise) of the optimum"))
    lo, hi = m.equal_flat
    width = (hi - lo) / max(m.equal_opt, 1e-9)
    (gf0, gf1), (gr0, gr1) = m.flat_box
    out.append(Claim("C7b", "... in a wide flat region of gains",
                     f"J_avg within 1 %: equal gains {lo:.0f}..{hi:.0f} (optimum {m.equal_opt:.0f},"
                     f" width {100 * width:.0f} %); 2-D search g_f {gf0:.0f}..{gf1:.0f}, "
                     f"g_r {gr0:.0f}..{gr1:.0f}",
                     HOLDS if width >= WIDE_REL else FAILS,
                     f"the equal-gain 1 % region spans >= {100 * WIDE_REL:.0f} % of its optimum"))

    # C8 the paper's Fig. 9 statements (Sec. 4.2), beyond SPEC.md's list
    d8a = J["skyhook2d_heave"]["J_vs"] - J["mixed_fxlms"]["J_vs"]
    out.append(Claim("C8a", "(Sec. 4.2, Fig. 9a) mixed slightly better than heave-tuned 2-D "
                            "Skyhook in phase",
                     f"J_vs: mixed {J['mixed_fxlms']['J_vs']:.3f}, heave-tuned "
                     f"{J['skyhook2d_heave']['J_vs']:.3f}",
                     _diff_verdict(d8a, n), "mixed J_vs lower by more than the noise"))
    d8b = J["skyhook2d_pitch"]["J_ws"] - J["mixed_fxlms"]["J_ws"]
    v8b = NOISE if abs(d8b) <= n else (HOLDS if d8b >= max(CLEARLY_J, n) else FAILS)
    out.append(Claim("C8b", "(Sec. 4.2, Fig. 9b) mixed significantly better than pitch-tuned "
                            "2-D Skyhook antiphase",
                     f"J_ws: mixed {J['mixed_fxlms']['J_ws']:.3f}, pitch-tuned "
                     f"{J['skyhook2d_pitch']['J_ws']:.3f}",
                     v8b, f"mixed better by >= {CLEARLY_J:g} and by more than the noise"))
    return out


def format_claims(claims: Sequence[Claim]) -> str:
    lines = ["| # | claim | measured | verdict |", "|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c.key} | {c.claim} | {c.measured} | **{c.verdict}** |")
    return "\n".join(lines)


def body_modes(vehicle) -> dict[str, float]:
    """Undamped natural frequencies (Hz) of the linear model (eq. 12-15 with all c = 0, no MR
    damper) whose mode shapes are mostly body heave or body pitch."""
    from mr_halfcar_ros.model.linear import LQ_V_S, LQ_W_S, linear_model
    v0 = dataclasses.replace(vehicle, c_sf=0.0, c_sr=0.0, c_uf=0.0, c_ur=0.0)
    A, _, _ = linear_model(v0)
    lam, vec = np.linalg.eig(A)
    L = 0.5 * (vehicle.L_f + vehicle.L_r)
    out: dict[str, float] = {}
    for k in np.argsort(np.abs(lam)):
        if lam[k].imag <= 0:
            continue
        heave, pitch = abs(vec[LQ_V_S, k]), abs(vec[LQ_W_S, k]) * L
        body = max(heave, pitch) / max(np.max(np.abs(vec[[1, 3], k])), 1e-30)
        if body < 1.0:          # a wheel-hop mode
            continue
        out.setdefault("heave" if heave >= pitch else "pitch", float(lam[k].imag / (2 * math.pi)))
    return out


# =============================================================================================
# FxLMS diagnostics: an instrumented copy of run_batch's loop
# =============================================================================================

@dataclass
class Instrumented:
    scenarios: list[Scenario]
    T: dict[str, np.ndarray]
    # per scenario, at every control instant: the FIR's reference u (v_uf), its output y,
    # the error e (w_s) it adapts on, the rear desired force F_r = y + F_avg, the rear current
    # commanded at that instant and the plant's (lagged) rear damper force F* at that sample
    u: np.ndarray
    y: np.ndarray
    e: np.ndarray
    F_r: np.ndarray
    i_cmd_r: np.ndarray
    F_plant_r: np.ndarray
    h_final: np.ndarray


def run_instrumented(scenarios: Sequence[Scenario], mp: ModelParams, dwell: float,
                     eval_window: float) -> Instrumented:
    """run_batch's loop (same ordering, plant, runtimes), for mixed_fxlms scenarios only, that
    also records what each controller's FxLMS sees and puts out."""
    if any(s.controller.algorithm != "mixed_fxlms" for s in scenarios):
        raise ValueError("run_instrumented is for mixed_fxlms scenarios")
    n_samples, k_eval = sample_counts(mp, dwell, eval_window)
    order, ordered, plant, groups = prepare(scenarios, mp)
    N = len(ordered)
    n_ctrl = (n_samples + mp.timing.control_every - 1) // mp.timing.control_every
    rec = {k: np.zeros((n_ctrl, N)) for k in ("u", "y", "e", "F_r", "i_cmd_r", "F_plant_r")}
    for sl, rt in groups:
        _instrument(rt.controller, rec, sl)
    sums = {name: np.zeros(N) for name in SIGNALS}
    currents = np.zeros((N, 2))
    counter = {"n": 0}
    for k in range(n_samples):
        readings, truth_m = plant.sample_arrays()
        truth = GroundTruth.from_matrix(truth_m)
        if k >= k_eval:
            for name in SIGNALS:
                sums[name] += np.square(getattr(truth, name))
        is_ctrl = k % mp.timing.control_every == 0
        if is_ctrl:
            for _, rt in groups:
                rt.controller._rec_row = counter["n"]
        for sl, rt in groups:
            out = rt.on_sample(k, readings[sl], truth.take(sl) if rt.cp.ideal_sensing else None)
            if out is not None:
                currents[sl] = out
        if is_ctrl:
            rec["i_cmd_r"][counter["n"]] = currents[:, 1]
            rec["F_plant_r"][counter["n"]] = truth.F_r
            counter["n"] += 1
        plant.apply_currents(currents)
        plant.advance()
    inverse = np.argsort(order)
    h_final = np.zeros((N, ordered[0].controller.fxlms_taps))
    for sl, rt in groups:
        h_final[sl] = rt.controller.fxlms.h
    T = {name: val[inverse] for name, val in transmissibilities_from_sums(sums).items()}
    return Instrumented(list(scenarios), T,
                        *(rec[k][:, inverse] for k in ("u", "y", "e", "F_r", "i_cmd_r", "F_plant_r")),
                        h_final[inverse])


def _instrument(ctrl: MixedFxLMS, rec: dict[str, np.ndarray], sl: slice) -> None:
    """Wrap this controller object's FxLMS calls so that they also write into `rec`."""
    fx = ctrl.fxlms
    out0, upd0, des0 = fx.output, fx.update, ctrl.desired_forces
    ctrl._rec_row = 0

    def output(u):
        y = out0(u)
        rec["u"][ctrl._rec_row, sl] = u
        rec["y"][ctrl._rec_row, sl] = y
        return y

    def update(e):
        rec["e"][ctrl._rec_row, sl] = e
        return upd0(e)

    def desired(est):
        F_f, F_r = des0(est)
        rec["F_r"][ctrl._rec_row, sl] = F_r
        return F_f, F_r

    fx.output, fx.update, ctrl.desired_forces = output, update, desired


def _lagged(x: np.ndarray, M: int) -> np.ndarray:
    """(K, M) rows [x_n, x_{n-1}, ..., x_{n-M+1}], zeros before the start."""
    pad = np.concatenate([np.zeros(M - 1), x])
    return np.lib.stride_tricks.sliding_window_view(pad, M)[:, ::-1]


def lms_steady_state(u: np.ndarray, d: np.ndarray, cp: ControllerParams, mp: ModelParams,
                     n_eval: int) -> dict[str, float]:
    """Linear-model prediction for one scenario from a mu = 0 run (reference u = v_uf, error
    d = w_s at the control instants). With e = d + r'h and r = T_hat * u, the fixed point of
    eq. 19, h = gamma h - mu E[e r / r'r], is h_ss = -(R_w + (1-gamma)/mu I)^-1 p_w
    (R_w = E[r r'/r'r], p_w = E[d r/r'r]); the Wiener filter is h_W = argmin E[(d + r'h)^2].
    Returns the RMS of the forces U h and of the residual errors, over the last n_eval samples."""
    M = cp.fxlms_taps
    c_avg = c_avg_of(cp, mp)
    path = StateSpaceFilter(*rear_secondary_path(mp.vehicle, c_avg, 1.0 / mp.timing.control_rate_hz),
                            n=1, kernels=kernels_for())
    r = np.array([path.step(np.array([v]))[0] for v in u])
    Rm, Um = _lagged(r, M)[-n_eval:], _lagged(u, M)[-n_eval:]
    dd = d[-n_eval:]
    w = 1.0 / (np.sum(Rm * Rm, axis=1) + cp.fxlms_zeta)
    R_w = (Rm * w[:, None]).T @ Rm / n_eval
    p_w = Rm.T @ (w * dd) / n_eval
    h_ss = -np.linalg.solve(R_w + (1.0 - cp.fxlms_leakage) / max(cp.fxlms_mu, 1e-300) * np.eye(M),
                            p_w)
    h_w = -np.linalg.lstsq(Rm, dd, rcond=1e-6)[0]
    rms = lambda a: float(np.sqrt(np.mean(np.square(a))))  # noqa: E731
    return {"rms_d": rms(dd), "rms_y_ss": rms(Um @ h_ss), "rms_y_w": rms(Um @ h_w),
            "rms_e_ss": rms(dd + Rm @ h_ss), "rms_e_w": rms(dd + Rm @ h_w)}


def fxlms_diagnostics(mp: ModelParams, mixed: Mapping[str, ControllerParams], plan: Plan,
                      log: Callable[[str], None]) -> list[dict[str, float | str]]:
    """Per sensing mode, phase and diagnostic frequency: how big the FIR output gets next to the
    c_avg term, and what the leaky NLMS and the Wiener filter would reach (linear model)."""
    scen = []
    for mode, cfg in mixed.items():
        for c in (cfg, cfg.replace(fxlms_mu=0.0)):
            scen += sweep_scenarios([c], PHASES, plan.diag_freqs)
    log(f"FxLMS diagnostics: {len(scen)} instrumented scenarios of {plan.dwell:g} s")
    t0 = time.perf_counter()
    res = run_instrumented(scen, mp, plan.dwell, plan.eval_window)
    log(f"  {time.perf_counter() - t0:.1f} s")
    n_eval = int(round(plan.eval_window * mp.timing.control_rate_hz))
    rms = lambda a: float(np.sqrt(np.mean(np.square(a[-n_eval:]))))  # noqa: E731
    index = {(s.controller, s.phase, s.frequency_hz): j for j, s in enumerate(scen)}
    rows = []
    for mode, cfg in mixed.items():
        zero = cfg.replace(fxlms_mu=0.0)
        for p in PHASES:
            for fz in plan.diag_freqs:
                j, j0 = index[(cfg, p, float(fz))], index[(zero, p, float(fz))]
                y, F_avg = res.y[:, j], res.F_r[:, j] - res.y[:, j]
                th = lms_steady_state(res.u[:, j0], res.e[:, j0], cfg, mp, n_eval)
                i_r = res.i_cmd_r[-n_eval:, j]
                rows.append({"mode": mode, "phase": p, "f": float(fz),
                             "rms_fir": rms(y), "rms_avg": rms(F_avg),
                             "rms_F_des": rms(res.F_r[:, j]), "rms_F_plant": rms(res.F_plant_r[:, j]),
                             "share_0A": float(np.mean(i_r <= 0.0)),
                             "share_imax": float(np.mean(i_r >= mp.bouc_wen.i_max)),
                             "share_0A_mu0": float(np.mean(res.i_cmd_r[-n_eval:, j0] <= 0.0)),
                             "rms_w": rms(res.e[:, j]), "rms_w_mu0": rms(res.e[:, j0]),
                             **th})
    return rows


# =============================================================================================
# Figures
# =============================================================================================

_COLORS = {REFERENCE_LABEL: "black", "skyhook": "tab:blue", "skyhook2d_heave": "tab:green",
           "skyhook2d_pitch": "tab:purple", "mixed_fxlms": "tab:red"}
_NAMES = {REFERENCE_LABEL: "passive 0 A", "skyhook": "quarter Skyhook",
          "skyhook2d_heave": "2-D Skyhook (heave)", "skyhook2d_pitch": "2-D Skyhook (pitch)",
          "mixed_fxlms": "mixed Skyhook/FxLMS"}
DPI = 100


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    return save_png(fig, path, dpi=DPI)


def fig6_time_domain(traces: Mapping[str, Mapping[str, np.ndarray]], dt: float, title: str,
                     path: Path, show_s: float = 2.0) -> Path:
    """traces: label -> {'a_s': in-phase 2 Hz heave acceleration, 'eps_s': antiphase 4.8 Hz
    pitch acceleration}; the last `show_s` seconds are drawn."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5))
    for ax, (key, sub, unit) in zip(axes, (("a_s", "(a) heave acceleration, in phase 2 Hz",
                                            r"$a_s$ [m/s$^2$]"),
                                           ("eps_s", "(b) pitch acceleration, antiphase 4.8 Hz",
                                            r"$\varepsilon_s$ [rad/s$^2$]"))):
        for label, tr in traces.items():
            x = tr[key]
            n = min(len(x), int(round(show_s / dt)))
            t = (np.arange(len(x)) * dt)[-n:]
            ax.plot(t, x[-n:], color=_COLORS.get(label), lw=1.2 if label == REFERENCE_LABEL else 1.5,
                    ls="--" if label == REFERENCE_LABEL else "-", label=_NAMES.get(label, label))
        ax.set_title(sub)
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.4)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(fontsize=8, ncol=3, loc="upper right")
    fig.suptitle(f"Fig. 6: time domain, {title}")
    fig.tight_layout()
    return _save(fig, path)


def fig7_quarter_skyhook(equal: Sequence[tuple[float, dict]], line: Sequence[tuple[float, dict]],
                         g_f_line: float, mixed: dict, title: str, path: Path) -> Path:
    """J_vs (in phase) and J_ws (antiphase) of quarter Skyhook against its gains: equal gains
    (x = g_f = g_r) and g_f fixed (x = g_r); the mixed controller's indices as horizontal lines;
    dashed: the average index J_avg."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for ax, key, sub in ((axes[0], "J_vs", r"(a) heave index $J_{v_s}$, in phase"),
                         (axes[1], "J_ws", r"(b) pitch index $J_{\omega_s}$, antiphase")):
        for data, lab, col in ((equal, r"Skyhook $g_f = g_r$ (x)", "tab:blue"),
                               (line, rf"Skyhook $g_f = {g_f_line:.0f}$, x = $g_r$", "tab:orange")):
            x = [g for g, _ in data]
            ax.plot(x, [j[key] for _, j in data], color=col, marker="o", ms=3, label=lab)
            ax.plot(x, [j["J_avg"] for _, j in data], color=col, ls="--", lw=1.2,
                    label=lab + ", average")
        ax.axhline(mixed[key], color="tab:red", lw=1.5, label="mixed Skyhook/FxLMS")
        ax.axhline(mixed["J_avg"], color="tab:red", lw=1.2, ls="--",
                   label="mixed Skyhook/FxLMS, average")
        ax.set_title(sub)
        ax.set_xlabel("gain [N s/m]")
        ax.grid(True, alpha=0.4)
    axes[0].set_ylabel("J (passive 0 A = 1)")
    axes[1].legend(fontsize=7.5, loc="best")
    fig.suptitle(f"Fig. 7: quarter Skyhook vs its gains, {title}")
    fig.tight_layout()
    return _save(fig, path)


def fig8_heave_skyhook(freqs: np.ndarray, curves: Sequence[tuple[str, np.ndarray]],
                       ref: np.ndarray, title: str, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.plot(freqs, ref, color="black", ls="--", lw=1.2, label="passive 0 A")
    cmap = plt.get_cmap("viridis")
    for k, (lab, T) in enumerate(curves):
        ax.plot(freqs, T, color=cmap(k / max(len(curves) - 1, 1)), lw=1.6, label=lab)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(r"$T_{v_r,v_s}$")
    ax.set_xlim(freqs.min(), freqs.max())
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8)
    ax.set_title(f"Fig. 8: heave 2-D Skyhook for several $s_{{v_s}}$, in phase, {title}",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def fig9_2d_skyhook(heave: Sequence[tuple[float, dict]], pitch: Sequence[tuple[float, dict]],
                    opt: tuple[float, float], mixed: dict, title: str, path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for ax, data, s_opt, xl, sub, key in (
            (axes[0], heave, opt[0], r"$s_{v_s}$ [m/s]", "(a) optimised for heave: "
             r"$J_{v_s}$ in phase", "J_vs"),
            (axes[1], pitch, opt[1], r"$s_{\omega_s}$ [rad/s]", "(b) optimised for pitch: "
             r"$J_{\omega_s}$ antiphase", "J_ws")):
        x = [s for s, _ in data]
        ax.plot(x, [j["J_vs"] for _, j in data], color="tab:blue", marker="o", ms=3,
                label=r"2-D Skyhook $J_{v_s}$ (in phase)")
        ax.plot(x, [j["J_ws"] for _, j in data], color="tab:purple", marker="s", ms=3,
                label=r"2-D Skyhook $J_{\omega_s}$ (antiphase)")
        ax.plot(x, [j["J_avg"] for _, j in data], color="gray", ls="--", lw=1.2,
                label="2-D Skyhook average")
        ax.axhline(mixed["J_vs"], color="tab:red", lw=1.4, label=r"mixed $J_{v_s}$")
        ax.axhline(mixed["J_ws"], color="tab:red", lw=1.4, ls="-.", label=r"mixed $J_{\omega_s}$")
        ax.axvline(s_opt, color="k", lw=0.8, ls=":", label=f"optimum ({key}) {s_opt:.3g}")
        ax.set_xscale("log")
        ax.set_xlabel(xl + "  (smaller = larger gains)")
        ax.set_title(sub)
        ax.grid(True, alpha=0.4, which="both")
    axes[0].set_ylabel("J (passive 0 A = 1)")
    axes[0].legend(fontsize=7.5)
    fig.suptitle(f"Fig. 9: mixed Skyhook/FxLMS vs 2-D Skyhook, {title}")
    fig.tight_layout()
    return _save(fig, path)


def fig_transmissibility(freqs: np.ndarray, curves: Mapping[str, Mapping[str, np.ndarray]],
                         names: tuple[str, str], phase_title: str, fig_no: int, title: str,
                         path: Path) -> Path:
    plt = _plt()
    labels = {"T_vs": r"(a) heave velocity $T_{v_r,v_s}$",
              "T_as": r"(b) heave acceleration $T_{a_r,a_s}$",
              "T_ws": r"(a) pitch velocity $T_{v_r,\omega_s}$",
              "T_es": r"(b) pitch acceleration $T_{a_r,\varepsilon_s}$"}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, name in zip(axes, names):
        for label, T in curves.items():
            ref = label == REFERENCE_LABEL
            ax.plot(freqs, T[name], color=_COLORS.get(label), lw=1.2 if ref else 1.6,
                    ls="--" if ref else "-", label=_NAMES.get(label, label))
        ax.set_title(labels[name])
        ax.set_xlabel("frequency [Hz]")
        ax.set_xlim(freqs.min(), freqs.max())
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.4)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Fig. {fig_no}: {phase_title}, {title}")
    fig.tight_layout()
    return _save(fig, path)


def fig_sensing_difference(J: Mapping[str, Mapping[str, dict]], path: Path) -> Path:
    """J_vs (in) and J_ws (anti) of each controller, ideal sensing vs the estimator."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    x = np.arange(len(CONTROLLED))
    for ax, key, sub in ((axes[0], "J_vs", r"$J_{v_s}$, in phase"),
                         (axes[1], "J_ws", r"$J_{\omega_s}$, antiphase")):
        for k, (mode, hatch) in enumerate((("ideal", None), ("estimator", "//"))):
            vals = [J[mode][c][key] for c in CONTROLLED]
            bars = ax.bar(x - 0.2 + 0.4 * k, vals, 0.38, color=[_COLORS[c] for c in CONTROLLED],
                          hatch=hatch, edgecolor="white" if hatch is None else "black",
                          alpha=1.0 if k == 0 else 0.6,
                          label="ideal sensing" if k == 0 else "estimator (hatched)")
            ax.bar_label(bars, fmt="%.3f", fontsize=7)
        ax.axhline(1.0, color="black", ls="--", lw=1, label="passive 0 A = 1")
        ax.set_xticks(x, [_NAMES[c].replace(" (", "\n(") for c in CONTROLLED], fontsize=8)
        ax.set_title(sub)
        ax.grid(True, axis="y", alpha=0.4)
    axes[0].set_ylabel("J (passive 0 A = 1)")
    axes[0].legend(fontsize=8)
    fig.suptitle("Ideal sensing vs the sensor-based estimator")
    fig.tight_layout()
    return _save(fig, path)


def fig_fxlms(rows: Sequence[dict], path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for ax, phase in zip(axes, PHASES):
        for mode, ls in (("ideal", "-"), ("estimator", "--")):
            sel = [r for r in rows if r["mode"] == mode and r["phase"] == phase]
            f = [r["f"] for r in sel]
            ax.plot(f, [r["rms_avg"] for r in sel], color="tab:gray", ls=ls, marker="o",
                    label=f"RMS c_avg term ({mode})")
            ax.plot(f, [r["rms_fir"] for r in sel], color="tab:red", ls=ls, marker="s",
                    label=f"RMS FIR output h'u ({mode})")
            if mode == "ideal":
                ax.plot(f, [r["rms_y_ss"] for r in sel], color="tab:orange", ls=":", marker="^",
                        label="leaky NLMS fixed point (linear model)")
                ax.plot(f, [r["rms_y_w"] for r in sel], color="tab:green", ls=":", marker="v",
                        label="Wiener filter output (linear model)")
        ax.set_yscale("log")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("desired rear force, RMS [N]")
        ax.set_title("in phase" if phase == "in" else "antiphase")
        ax.grid(True, alpha=0.4, which="both")
    axes[0].legend(fontsize=7)
    fig.suptitle("Mixed Skyhook/FxLMS: what the adaptive FIR contributes")
    fig.tight_layout()
    return _save(fig, path)


# =============================================================================================
# The whole reproduction
# =============================================================================================

@dataclass
class ModeResult:
    base: ControllerParams
    quarter: PatternSearch
    heave: PatternSearch
    pitch: PatternSearch
    final: dict[str, ControllerParams] = field(default_factory=dict)
    extra: dict[str, ControllerParams] = field(default_factory=dict)


def _log_stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def reproduce(out: Path, plan: Plan, mp: ModelParams, base: ControllerParams, progress: bool,
              log: Callable[[str], None] = _log_stderr, argv_text: str = "") -> dict:
    t_start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    ev = Evaluator(mp, plan.freqs, plan.dwell, plan.eval_window, progress, log)
    passive = base.replace(algorithm="passive", passive_current=0.0, ideal_sensing=True)
    ev.reference = passive
    modes: dict[str, ModeResult] = {}
    for mode in MODES:
        b = base.replace(ideal_sensing=(mode == "ideal"))
        quarter = PatternSearch([(g, g) for g in plan.equal_gains]
                                + [(plan.g_f_line, g) for g in plan.g_r_line],
                                step=(plan.gain_step, plan.gain_step),
                                xtol=(plan.gain_xtol, plan.gain_xtol), bounds=((0.0, 8000.0),) * 2)
        heave = PatternSearch([(s,) for s in plan.s_vs_grid], step=(plan.log_step,),
                              xtol=(plan.log_xtol,), bounds=((0.005, 20.0),), log=(True,))
        pitch = PatternSearch([(s,) for s in plan.s_ws_grid], step=(plan.log_step,),
                              xtol=(plan.log_xtol,), bounds=((0.005, 20.0),), log=(True,))
        modes[mode] = ModeResult(b, quarter, heave, pitch)

    def cfg_of(mode: str, which: str, x: Point) -> ControllerParams:
        b = modes[mode].base
        if which == "quarter":
            return b.replace(algorithm="skyhook", g_f=x[0], g_r=x[1])
        if which == "heave":
            return b.replace(algorithm="skyhook2d_heave", s_vs=x[0])
        return b.replace(algorithm="skyhook2d_pitch", s_ws=x[0])

    def objective(mode: str, which: str, x: Point) -> float:
        j = ev.j_pair(cfg_of(mode, which, x))
        return {"quarter": j["J_avg"], "heave": j["J_vs"], "pitch": j["J_ws"]}[which]

    # 1. optimisation rounds ---------------------------------------------------------------
    rnd = 0
    while True:
        asks = {(mode, which): getattr(modes[mode], which).ask()
                for mode in MODES for which in ("quarter", "heave", "pitch")}
        cfgs = [cfg_of(m, w, x) for (m, w), pts in asks.items() for x in pts]
        if not cfgs:
            break
        rnd += 1
        ev.run([passive] + cfgs, desc=f"optimisation round {rnd}"
               + (" (coarse grids, Fig. 7/9 scans)" if rnd == 1 else " (local stencils)"))
        for (m, w), pts in asks.items():
            if pts:
                getattr(modes[m], w).tell({x: objective(m, w, x) for x in pts})

    # 2. final controllers -------------------------------------------------------------------
    for mode, mr in modes.items():
        (g_f, g_r), _ = mr.quarter.best
        mr.final = {REFERENCE_LABEL: passive,
                    "skyhook": cfg_of(mode, "quarter", (g_f, g_r)),
                    "skyhook2d_heave": cfg_of(mode, "heave", mr.heave.best[0]),
                    "skyhook2d_pitch": cfg_of(mode, "pitch", mr.pitch.best[0]),
                    "mixed_fxlms": mr.base.replace(algorithm="mixed_fxlms", g_f=g_f)}
        mixed = mr.final["mixed_fxlms"]
        mr.extra = {"skyhook_paper": cfg_of(mode, "quarter", PAPER_GAINS),
                    "mixed_mu0": mixed.replace(fxlms_mu=0.0),
                    "mixed_leak0.9999": mixed.replace(fxlms_leakage=0.9999)}
    ev.run([passive] + [c for mr in modes.values() for c in (*mr.final.values(), *mr.extra.values())],
           desc="final controllers and FxLMS variants")

    # 3. noise: the key configurations with 8 RK4 substeps -------------------------------------
    mp8 = dataclasses.replace(mp, timing=dataclasses.replace(mp.timing,
                                                             substeps=plan.noise_substeps))
    ev8 = Evaluator(mp8, plan.freqs, plan.dwell, plan.eval_window, progress, log)
    ev8.reference = passive
    key_cfgs = {mode: {**mr.final, "skyhook_paper": mr.extra["skyhook_paper"],
                       "mixed_mu0": mr.extra["mixed_mu0"]} for mode, mr in modes.items()}
    ev8.run([passive] + [c for d in key_cfgs.values() for c in d.values()],
            desc=f"noise check: key configurations with {plan.noise_substeps} substeps")
    noise_rows = [(mode, label, ev.j_pair(cfg), ev8.j_pair(cfg))
                  for mode, d in key_cfgs.items() for label, cfg in d.items()
                  if label != REFERENCE_LABEL]

    # 4. Fig. 6 traces and FxLMS diagnostics ---------------------------------------------------
    fig6_sc = []
    for mode, mr in modes.items():
        for cfg in mr.final.values():
            fig6_sc += [Scenario(cfg, "in", 2.0), Scenario(cfg, "anti", 4.8)]
    log(f"Fig. 6 time traces: {len(fig6_sc)} scenarios")
    r6 = run_batch(fig6_sc, mp, dwell=plan.dwell, eval_window=plan.eval_window,
                   record=("a_s", "eps_s"), progress=progress, desc="Fig. 6")
    traces = {mode: {} for mode in MODES}
    j = 0
    for mode, mr in modes.items():
        for label in mr.final:
            traces[mode][label] = {"a_s": r6.traces["a_s"][:, j],
                                   "eps_s": r6.traces["eps_s"][:, j + 1]}
            j += 2
    diag = fxlms_diagnostics(mp, {m: mr.final["mixed_fxlms"] for m, mr in modes.items()}, plan, log)

    # 5. claims, figures, report ---------------------------------------------------------------
    freqs = np.asarray(plan.freqs)
    summary: dict = {"modes": {}, "noise_rows": noise_rows, "diag": diag}
    figures: list[Path] = []
    for mode, mr in modes.items():
        suffix = "" if mode == "ideal" else "_estimator"
        title = MODE_TITLES[mode]
        Jf = {lab: ev.j_pair(cfg) for lab, cfg in mr.final.items()}
        curves = {lab: {p: ev.T(cfg, p) for p in PHASES} for lab, cfg in mr.final.items()}
        equal = [(g, ev.j_pair(cfg_of(mode, "quarter", (g, g)))) for g in plan.equal_gains]
        line = [(g, ev.j_pair(cfg_of(mode, "quarter", (plan.g_f_line, g)))) for g in plan.g_r_line]
        eq_opt, _, eq_lo, eq_hi = flat_interval([g for g, _ in equal], [j["J_avg"] for _, j in equal])
        ln_opt, _, ln_lo, ln_hi = flat_interval([g for g, _ in line], [j["J_avg"] for _, j in line])
        box, n_flat = mr.quarter.flat_region()
        heave_scan = sorted((x[0], ev.j_pair(cfg_of(mode, "heave", x))) for x in mr.heave.history)
        pitch_scan = sorted((x[0], ev.j_pair(cfg_of(mode, "pitch", x))) for x in mr.pitch.history)
        s_vs, s_ws = mr.heave.best[0][0], mr.pitch.best[0][0]
        figures.append(fig6_time_domain(traces[mode], mp.timing.dt, title,
                                        out / f"fig06_time_domain{suffix}.png"))
        figures.append(fig7_quarter_skyhook(equal, line, plan.g_f_line, Jf["mixed_fxlms"], title,
                                            out / f"fig07_quarter_skyhook_gains{suffix}.png"))
        grid = sorted(x[0] for x in mr.heave.history)
        picks = []
        for factor, word in ((4.0, "under-actuated"), (2.0, "under-actuated"), (1.0, "optimum"),
                             (0.5, "over-actuated"), (0.25, "over-actuated")):
            s = min(grid, key=lambda v: abs(math.log(v / (s_vs * factor))))
            if s not in [q for q, _ in picks]:
                picks.append((s, word))
        f8 = [(rf"$s_{{v_s}}$ = {s:.3g} ({word})", ev.T(cfg_of(mode, "heave", (s,)), "in")["T_vs"])
              for s, word in sorted(picks, reverse=True)]
        figures.append(fig8_heave_skyhook(freqs, f8, ev.T(passive, "in")["T_vs"], title,
                                          out / f"fig08_heave_skyhook{suffix}.png"))
        figures.append(fig9_2d_skyhook(heave_scan, pitch_scan, (s_vs, s_ws), Jf["mixed_fxlms"],
                                       title, out / f"fig09_2d_skyhook{suffix}.png"))
        figures.append(fig_transmissibility(freqs, {l: c["in"] for l, c in curves.items()},
                                            ("T_vs", "T_as"), "in-phase excitation (heave)", 10,
                                            title, out / f"fig10_heave_in_phase{suffix}.png"))
        figures.append(fig_transmissibility(freqs, {l: c["anti"] for l, c in curves.items()},
                                            ("T_ws", "T_es"), "antiphase excitation (pitch)", 11,
                                            title, out / f"fig11_pitch_antiphase{suffix}.png"))
        labelled = list(mr.final.items()) + [
            ("skyhook_1800_1400", mr.extra["skyhook_paper"]),
            ("mixed_fxlms_mu0", mr.extra["mixed_mu0"]),
            ("mixed_fxlms_leak0.9999", mr.extra["mixed_leak0.9999"])]
        index_rows = compute_indices(ev.rows(labelled), reference=REFERENCE_LABEL)
        summary["modes"][mode] = dict(
            J=Jf, Jx={k: ev.j_pair(c) for k, c in mr.extra.items()},
            index_rows=index_rows, equal=equal, line=line,
            equal_flat=(eq_opt, eq_lo, eq_hi), line_flat=(ln_opt, ln_lo, ln_hi),
            quarter=mr.quarter, heave=mr.heave, pitch=mr.pitch, heave_scan=heave_scan,
            pitch_scan=pitch_scan, box=box, n_flat=n_flat, final=mr.final, curves=curves)
    figures.append(fig_sensing_difference({m: summary["modes"][m]["J"] for m in MODES},
                                          out / "fig_sensing_difference.png"))
    figures.append(fig_fxlms(diag, out / "fig_fxlms_contribution.png"))
    wall = time.perf_counter() - t_start
    summary.update(wall=wall, n_scenarios=ev.n_scenarios + ev8.n_scenarios + len(fig6_sc),
                   figures=figures, plan=plan, mp=mp, base=base, argv_text=argv_text,
                   c_avg=c_avg_of(modes["ideal"].final["mixed_fxlms"], mp))
    summary["body_modes"] = body_modes(mp.vehicle)
    dump = os.environ.get("MR_HALFCAR_REPRODUCE_DUMP")
    if dump:                     # developer aid: the numbers, see report_from_dump
        import pickle
        Path(dump).write_bytes(pickle.dumps(summary))
    return finish(summary, out)


def finish(summary: dict, out: Path) -> dict:
    """From the simulated numbers in `summary`: the noise level, the claims, and report.md."""
    for mode in MODES:
        ms = summary["modes"][mode]
        summary.setdefault("noise", {})[mode] = nz = noise_level(
            summary["noise_rows"], [ms["equal"], ms["line"]], mode)
        ms["claims"] = evaluate_claims(claim_inputs_from(
            summary["plan"].freqs, ms["curves"], ms["J"], ms["Jx"]["skyhook_paper"],
            ms["quarter"], ms["equal"], nz["level"]))
    summary["report"] = write_report(Path(out) / "report.md", summary)
    return summary


def report_from_dump(dump: str | Path, out: str | Path) -> dict:
    """Developer aid: re-derive the claims and rewrite report.md from the numbers a run saved
    with MR_HALFCAR_REPRODUCE_DUMP=FILE (no simulation; figures are left as they are)."""
    import pickle
    return finish(pickle.loads(Path(dump).read_bytes()), Path(out))


# =============================================================================================
# Report
# =============================================================================================

def _atomic_write(path: Path, text: str) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _gains(mode_sum: dict, which: str) -> str:
    s: PatternSearch = mode_sum[which]
    x, fx = s.best
    box, n = s.flat_region()
    if which == "quarter":
        return (f"g_f = {x[0]:.0f}, g_r = {x[1]:.0f} N s/m, J_avg = {fx:.4f}; within 1 %: "
                f"g_f {box[0][0]:.0f}..{box[0][1]:.0f}, g_r {box[1][0]:.0f}..{box[1][1]:.0f} "
                f"({n} of {len(s.history)} points evaluated)")
    name = "s_vs" if which == "heave" else "s_ws"
    return (f"{name} = {x[0]:.4g}, {'J_vs' if which == 'heave' else 'J_ws'} = {fx:.4f}; "
            f"within 1 %: {name} {box[0][0]:.3g}..{box[0][1]:.3g} ({n} of {len(s.history)} points)")


def write_report(path: Path, s: dict) -> Path:
    plan: Plan = s["plan"]
    mp: ModelParams = s["mp"]
    base: ControllerParams = s["base"]
    L: list[str] = []
    a = L.append
    a("# The paper's evaluation reproduced")
    a("")
    a("*Mixed Skyhook and FxLMS Control of a Half-Car Model with MR Dampers*, Section 4, "
      "regenerated by this project's batch engine. Generated by `mr-halfcar-reproduce "
      f"{s['argv_text']}`" + (" (**--quick: coarse grids, short dwell; numbers are not the "
                              "paper's setting**)" if plan.quick else "") + ".")
    a("")
    f = plan.freqs
    a(f"- Sweep: {len(f)} bump frequencies {f[0]:g}..{f[-1]:g} Hz"
      + (f" (step {f[1] - f[0]:.3g} Hz)" if len(f) > 1 else "")
      + f", both phases, dwell {plan.dwell:g} s from rest, evaluated over the last "
        f"{plan.eval_window:g} s; plant {mp.timing.plant_rate_hz:g} Hz with "
        f"{mp.timing.substeps} RK4 substeps, controller {mp.timing.control_rate_hz:g} Hz.")
    a(f"- {s['n_scenarios']} simulated scenarios in {s['wall']:.0f} s wall time "
      f"({os.cpu_count()} cores, shared).")
    a(f"- J = integral of T over 1-10 Hz relative to passive 0 A (eq. 24-27). Heave index "
      f"J_vs from in-phase runs, pitch index J_ws from antiphase runs; the paper's averaged index "
      f"J_avg = (J_vs + J_ws)/2. Mixed Skyhook/FxLMS: mu = {base.fxlms_mu:g}, leakage "
      f"{base.fxlms_leakage:g}, M = {base.fxlms_taps}, c_avg = {s['c_avg']:.0f} N s/m "
      f"(tanh-model average), front gain = the optimised quarter-Skyhook g_f.")
    a("")
    a("## Claims (SPEC.md, \"Results the project should reproduce\")")
    a("")
    a("Each verdict comes from `evaluate_claims` applied to the numbers below; the rules are fixed "
      "in the code (`RESONANCE_TOL_HZ`, `COMPARABLE_J`, ...) and printed in the last column of the "
      "rule table. *within noise*: the difference the claim rests on is not larger than the "
      "noise of the indices (next section).")
    for mode in MODES:
        ms = s["modes"][mode]
        a("")
        a(f"### {MODE_TITLES[mode]} (noise level {s['noise'][mode]['level']:.4f})")
        a("")
        a(format_claims(ms["claims"]))
    a("")
    a("Rules:")
    a("")
    for c in s["modes"]["ideal"]["claims"]:
        a(f"- {c.key}: {c.rule}")
    a("")
    _investigation(a, s)
    a("## Noise of the indices")
    a("")
    a("Closed loop, eq. 6-7's sign(z_mr) switching makes single transmissibility points move by "
      "several percent under any tiny perturbation. Two estimates of the noise of J: (1) the key "
      f"configurations re-run with {plan.noise_substeps} instead of {mp.timing.substeps} RK4 "
      "substeps (the sensors are noise-free by default, so sensor seeds change nothing); (2) the "
      "roughness of the evenly spaced Fig. 7 gain scans, sigma = sqrt(mean(d4^2)/70) from their "
      "fourth differences d4, which cancel smooth (up to cubic) trends. The noise level the "
      "claims are judged against is max(largest substep change, 2 sigma).")
    a("")
    a(f"| sensing | configuration | J_vs ({mp.timing.substeps}) | J_vs ({plan.noise_substeps}) | "
      f"J_ws ({mp.timing.substeps}) | J_ws ({plan.noise_substeps}) | "
      f"J_avg ({mp.timing.substeps}) | J_avg ({plan.noise_substeps}) |")
    a("|---|---|--:|--:|--:|--:|--:|--:|")
    for mode, label, j4, j8 in s["noise_rows"]:
        a(f"| {mode} | {label} | {j4['J_vs']:.4f} | {j8['J_vs']:.4f} | {j4['J_ws']:.4f} | "
          f"{j8['J_ws']:.4f} | {j4['J_avg']:.4f} | {j8['J_avg']:.4f} |")
    a("")
    for mode in MODES:
        nz = s["noise"][mode]
        a(f"- {mode}: substeps {mp.timing.substeps} -> {plan.noise_substeps}: largest |dJ| = "
          f"{nz['substeps_max']:.4f}, RMS {nz['substeps_rms']:.4f}; scan roughness sigma = "
          f"{nz['scan_sigma']:.4f}; **noise level {nz['level']:.4f}**.")
    a("")
    a("## Optimisation")
    a("")
    a("Batched pattern search (`PatternSearch`): the coarse grid, then full 3^d stencils around "
      "the incumbent, moving while a neighbour is better and halving the step while the centre "
      f"stays best, down to {plan.gain_xtol:g} N s/m for the gains and a factor "
      f"{math.exp(plan.log_xtol):.3g} for s_vs, s_ws. Quarter Skyhook: coarse stage = the two "
      f"lines of Fig. 7 (equal gains {plan.equal_gains[0]:g}..{plan.equal_gains[-1]:g}; g_f = "
      f"{plan.g_f_line:g} with g_r {plan.g_r_line[0]:g}..{plan.g_r_line[-1]:g}), objective "
      "J_avg, first stencil step "
      f"{plan.gain_step:g}. 2-D Skyhook: log grid {plan.s_vs_grid[0]:g}..{plan.s_vs_grid[-1]:g} "
      "(s_F = %g N); the heave variant minimises J_vs (in phase), the pitch variant J_ws "
      "(antiphase), as in Fig. 9. Flatness: the evaluated points within 1 %% of the optimum."
      % base.s_F)
    for mode in MODES:
        ms = s["modes"][mode]
        a("")
        a(f"### {MODE_TITLES[mode]}")
        a("")
        eo, el, eh = ms["equal_flat"]
        lo_, ll, lh = ms["line_flat"]
        jeq = dict(ms["equal"])[eo]["J_avg"]
        jln = dict(ms["line"])[lo_]["J_avg"]
        a(f"- Equal gains (paper: 1800): best g = {eo:.0f}, J_avg = {jeq:.4f}; within 1 %: "
          f"{el:.0f}..{eh:.0f}.")
        a(f"- g_f = {plan.g_f_line:g}, g_r varied (paper: 1400): best g_r = {lo_:.0f}, J_avg = "
          f"{jln:.4f}; within 1 %: {ll:.0f}..{lh:.0f}.")
        a(f"- **Quarter Skyhook optimum** (2-D search): {_gains(ms, 'quarter')}. "
          f"Paper's 1800/1400: J_avg = {ms['Jx']['skyhook_paper']['J_avg']:.4f}.")
        a(f"- **2-D heave Skyhook**: {_gains(ms, 'heave')}; the J_avg argmin on the same points "
          f"is s_vs = {min(ms['heave_scan'], key=lambda t: t[1]['J_avg'])[0]:.3g}.")
        a(f"- **2-D pitch Skyhook**: {_gains(ms, 'pitch')}; the J_avg argmin on the same points "
          f"is s_ws = {min(ms['pitch_scan'], key=lambda t: t[1]['J_avg'])[0]:.3g}.")
        path_txt = " -> ".join(f"({c[0]:.0f},{c[1]:.0f})/{st[0]:.0f}" for c, st in ms["quarter"].path)
        a(f"- Quarter search path (centre/step): {path_txt}.")
    a("")
    a("## Indices of the optimised controllers")
    for mode in MODES:
        ms = s["modes"][mode]
        a("")
        a(f"### {MODE_TITLES[mode]}")
        a("")
        a("Rows `in` give the heave indices (J_vs, J_as) of the paper, rows `anti` the pitch "
          "indices (J_ws, J_es).")
        a("")
        a(format_index_table(ms["index_rows"], digits=4))
    a("")
    a("### Estimator minus ideal sensing")
    a("")
    a("| controller | dJ_vs (in) | dJ_ws (anti) | dJ_avg |")
    a("|---|--:|--:|--:|")
    for lab in CONTROLLED:
        ji, je = s["modes"]["ideal"]["J"][lab], s["modes"]["estimator"]["J"][lab]
        a(f"| {lab} | {je['J_vs'] - ji['J_vs']:+.4f} | {je['J_ws'] - ji['J_ws']:+.4f} | "
          f"{je['J_avg'] - ji['J_avg']:+.4f} |")
    a("")
    a("![ideal vs estimator](fig_sensing_difference.png)")
    a("")
    _fxlms_section(a, s, base)
    a("## Figures")
    a("")
    for p in s["figures"]:
        if p.name.startswith("fig_"):
            continue
        a(f"![{p.stem}]({p.name})")
        a("")
    return _atomic_write(path, "\n".join(L) + "\n")


def _context(key: str, mode: str, s: dict) -> str:
    """Numbers beyond the claim's own that bear on why it does not hold."""
    ms = s["modes"][mode]
    plan: Plan = s["plan"]
    f = np.asarray(plan.freqs)
    final = ms["final"]
    if key == "C1":
        bm = s.get("body_modes", {})
        peaks = []
        for lab in FINAL_LABELS:
            T = ms["curves"][lab]["in"]["T_vs"]
            peaks.append(f"{lab} {f[int(np.argmax(T))]:.1f} Hz")
        return (f"T_vs peaks (in phase): {', '.join(peaks)}. Linear model without the MR "
                f"dampers (undamped): heave mode {bm.get('heave', float('nan')):.2f} Hz, pitch "
                f"mode {bm.get('pitch', float('nan')):.2f} Hz (the Bouc-Wen damper at 0 A adds "
                "viscous and hysteretic force, which moves the damped peak; not separated here). "
                f"Grid step {(f[1] - f[0]):.2g} Hz.")
    if key == "C2":
        Tes = {c: ms["curves"][c]["anti"]["T_es"] for c in CONTROLLED}
        spread = np.max(list(Tes.values()), axis=0) - np.min(list(Tes.values()), axis=0)
        k48 = int(np.argmin(np.abs(f - PITCH_HZ)))
        rel = spread / np.maximum(np.max(list(Tes.values()), axis=0), 1e-12)
        near = f[spread >= 0.9 * spread.max()]
        return (f"spread of T_es at {f[k48]:.1f} Hz: {spread[k48]:.3f} (largest {spread.max():.3f} "
                f"at {f[int(np.argmax(spread))]:.1f} Hz; >= 90 % of it at {near.min():.1f}.."
                f"{near.max():.1f} Hz); largest relative spread "
                f"{100 * rel.max():.0f} % at {f[int(np.argmax(rel))]:.1f} Hz. T_es at "
                f"{f[k48]:.1f} Hz: " + ", ".join(f"{c} {Tes[c][k48]:.3f}" for c in CONTROLLED) + ".")
    if key in ("C4", "C5", "C8a", "C8b", "C3a", "C3b"):
        j0, jl = ms["Jx"]["mixed_mu0"], ms["Jx"]["mixed_leak0.9999"]
        return (f"mixed with mu = 0 (rear = c_avg damper only): J_vs {j0['J_vs']:.3f}, J_ws "
                f"{j0['J_ws']:.3f}; with leakage 0.9999: J_vs {jl['J_vs']:.3f}, J_ws "
                f"{jl['J_ws']:.3f}. See 'What the FxLMS part contributes'.")
    if key in ("C6a", "C6b"):
        return (f"s_vs* = {final['skyhook2d_heave'].s_vs:.3g}, s_ws* = "
                f"{final['skyhook2d_pitch'].s_ws:.3g}; Fig. 9 shows both indices along each scan.")
    if key in ("C7a", "C7b"):
        eo, el, eh = ms["equal_flat"]
        nz = s['noise'][mode]['level']
        return (f"equal-gain scan: optimum {eo:.0f}, 1 % band {el:.0f}..{eh:.0f}; the J noise "
                f"level is {nz:.4f} = {100 * nz / ms['quarter'].best[1]:.2f} % of J_avg.")
    return ""


def _investigation(a: Callable[[str], None], s: dict) -> None:
    a("### Claims that do not hold, or only within noise: the numbers behind them")
    a("")
    any_ = False
    for mode in MODES:
        for c in s["modes"][mode]["claims"]:
            if c.verdict == HOLDS:
                continue
            any_ = True
            a(f"- **{c.key}, {mode}** ({c.verdict}): {c.measured}. {_context(c.key, mode, s)}")
    if not any_:
        a("- none")
    a("")


def _fxlms_section(a: Callable[[str], None], s: dict, base: ControllerParams) -> None:
    a("## What the FxLMS part contributes")
    a("")
    simple = base.fxlms_mu / (base.fxlms_taps * (1.0 - base.fxlms_leakage))
    a("The mixed controller's rear force is F_r = h'u + F_avg, u = v_uf, F_avg = -c_avg v_mr,r. "
      "Below: J of the mixed controller as configured, with mu = 0 (h = 0: front Skyhook + rear "
      "c_avg damper only) and with leakage 0.9999 instead of 0.997.")
    a("")
    a("| sensing | mixed J_vs | mu=0 J_vs | leak 0.9999 J_vs | mixed J_ws | mu=0 J_ws | "
      "leak 0.9999 J_ws | quarter Skyhook J_ws |")
    a("|---|--:|--:|--:|--:|--:|--:|--:|")
    for mode in MODES:
        ms = s["modes"][mode]
        jm, j0, jl = ms["J"]["mixed_fxlms"], ms["Jx"]["mixed_mu0"], ms["Jx"]["mixed_leak0.9999"]
        a(f"| {mode} | {jm['J_vs']:.4f} | {j0['J_vs']:.4f} | {jl['J_vs']:.4f} | {jm['J_ws']:.4f} | "
          f"{j0['J_ws']:.4f} | {jl['J_ws']:.4f} | {ms['J']['skyhook']['J_ws']:.4f} |")
    a("")
    a("Instrumented runs (RMS over the evaluation window, at the control instants): the FIR "
      "output h'u next to the c_avg term, the pitch rate with and without adaptation, and the "
      "linear-model prediction from the mu = 0 run: the fixed point of eq. 19 with leakage, "
      "h_ss = -(R_w + (1-gamma)/mu I)^-1 p_w, and the Wiener filter h_W (least squares), with the "
      "pitch rate each would leave (e/d).")
    a("")
    a("| sensing | phase | f [Hz] | RMS c_avg term [N] | RMS h'u [N] | ratio | RMS w_s mu=0 | "
      "RMS w_s mixed | h_ss: RMS h'u [N] | h_ss: e/d | h_W: RMS h'u [N] | h_W: e/d | "
      "h_ss/h_W output |")
    a("|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|")
    for r in s["diag"]:
        a(f"| {r['mode']} | {r['phase']} | {r['f']:.1f} | {r['rms_avg']:.0f} | {r['rms_fir']:.2f} | "
          f"{r['rms_fir'] / max(r['rms_avg'], 1e-12):.4f} | {r['rms_w_mu0']:.4f} | "
          f"{r['rms_w']:.4f} | {r['rms_y_ss']:.2f} | {r['rms_e_ss'] / max(r['rms_d'], 1e-12):.3f} | "
          f"{r['rms_y_w']:.0f} | {r['rms_e_w'] / max(r['rms_d'], 1e-12):.3f} | "
          f"{r['rms_y_ss'] / max(r['rms_y_w'], 1e-12):.4f} |")
    a("")
    a("Rear damper in the same runs: share of control instants at which the inverse model "
      "(eq. 7) commands 0 A (the demanded force is not dissipative, or softer than the damper at "
      "0 A) or i_max, with and without adaptation, and the RMS of the demanded vs the plant's "
      "(lagged Bouc-Wen) rear force.")
    a("")
    a("| sensing | phase | f [Hz] | 0 A share mixed | 0 A share mu=0 | i_max share mixed | "
      "RMS demanded F_r [N] | RMS plant F_r [N] |")
    a("|---|---|--:|--:|--:|--:|--:|--:|")
    for r in s["diag"]:
        a(f"| {r['mode']} | {r['phase']} | {r['f']:.1f} | {r['share_0A']:.2f} | "
          f"{r['share_0A_mu0']:.2f} | {r['share_imax']:.2f} | {r['rms_F_des']:.0f} | "
          f"{r['rms_F_plant']:.0f} |")
    a("")
    ratios = [r["rms_fir"] / max(r["rms_avg"], 1e-12) for r in s["diag"]]
    shrink = [r["rms_y_ss"] / max(r["rms_y_w"], 1e-12) for r in s["diag"] if r["mode"] == "ideal"]
    act = [r["rms_fir"] / max(r["rms_y_ss"], 1e-12) for r in s["diag"] if r["mode"] == "ideal"]
    wred = [r["rms_w"] / max(r["rms_w_mu0"], 1e-12) for r in s["diag"] if r["mode"] == "ideal"]
    lin = [r["rms_e_ss"] / max(r["rms_d"], 1e-12) for r in s["diag"] if r["mode"] == "ideal"]
    a("Findings (computed from the tables above):")
    a("")
    a(f"- Size: the FIR output h'u is {min(ratios):.2f}..{max(ratios):.2f} times the c_avg term "
      "(RMS over the diagnostic runs), i.e. not a small correction. The estimate "
      f"mu / (M (1 - gamma)) = {simple:.4f} of the Wiener optimum holds for a white reference, "
      "where the normalisation r'r spreads the step over all M taps; for the periodic bump "
      "train the power sits in a few directions of R and the leaky fixed point h_ss keeps "
      f"{100 * min(shrink):.0f}..{100 * max(shrink):.0f} % of the Wiener filter's output. The "
      f"actual output is {min(act):.2f}..{max(act):.2f} times the h_ss prediction (ideal sensing).")
    a(f"- Effect: the linear model predicts that h_ss leaves {min(lin):.2f}..{max(lin):.2f} of the "
      f"pitch rate; in the nonlinear runs the adaptation leaves {min(wred):.2f}..{max(wred):.2f} of "
      "the mu = 0 pitch rate (RMS of w_s at the diagnostic frequencies).")
    for mode in MODES:
        ms = s["modes"][mode]
        jm, j0, jl = ms["J"]["mixed_fxlms"], ms["Jx"]["mixed_mu0"], ms["Jx"]["mixed_leak0.9999"]
        js = ms["J"]["skyhook"]
        n = s["noise"][mode]["level"]
        a(f"- {mode}: adaptation changes J_ws (antiphase) from {j0['J_ws']:.3f} (mu = 0) to "
          f"{jm['J_ws']:.3f} ({jm['J_ws'] - j0['J_ws']:+.3f}, noise {n:.3f}) and J_vs (in phase) "
          f"from {j0['J_vs']:.3f} to {jm['J_vs']:.3f}; leakage 0.9999 gives J_ws {jl['J_ws']:.3f}. "
          f"Quarter Skyhook's J_ws is {js['J_ws']:.3f}: mixed minus Skyhook "
          f"{jm['J_ws'] - js['J_ws']:+.3f}.")
    for mode in MODES:
        rows = {(r.controller, r.phase): r for r in s["modes"][mode]["index_rows"]}
        mx, sk = rows[("mixed_fxlms", "anti")], rows[("skyhook", "anti")]
        a(f"- Side effect ({mode}): under antiphase excitation the mixed controller's heave "
          f"indices are J_vs {mx.J_vs:.3f}, J_as {mx.J_as:.3f} (quarter Skyhook {sk.J_vs:.3f}, "
          f"{sk.J_as:.3f}; passive 1).")
    sh = [r["share_0A"] for r in s["diag"]]
    sh0 = [r["share_0A_mu0"] for r in s["diag"]]
    fr = [r["rms_F_plant"] / max(r["rms_F_des"], 1e-12) for r in s["diag"]]
    a(f"- Semi-active limit: with adaptation the inverse model commands 0 A at "
      f"{100 * min(sh):.0f}..{100 * max(sh):.0f} % of the rear control instants (mu = 0: "
      f"{100 * min(sh0):.0f}..{100 * max(sh0):.0f} %), and the plant's rear force is "
      f"{min(fr):.2f}..{max(fr):.2f} times the demanded one (RMS): much of what the FIR asks for "
      "(sized through T_hat, a linear path that assumes any force can be made) is not "
      "dissipative, and the damper cannot make it.")
    a("")
    a("![FxLMS contribution](fig_fxlms_contribution.png)")
    a("")


# =============================================================================================
# Command line
# =============================================================================================

def build_parser() -> argparse.ArgumentParser:
    p = CliParser(prog="mr-halfcar-reproduce",
                description="Reproduce the paper's Section 4 (Fig. 6-11, the gain optimisation "
                            "and the claims) with the batch engine; writes PNGs and report.md.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--quick", action="store_true",
                   help="coarse grids, few frequencies (1:10:1.5), dwell 1 s: a smoke run (~30 s)")
    p.add_argument("--dwell", type=positive_float, metavar="S",
                   help="simulated seconds per point from rest (default 8, --quick 1)")
    p.add_argument("--eval-window", type=positive_float, metavar="S",
                   help="evaluate over the last S s (default: half the dwell)")
    p.add_argument("--freqs", metavar="START:STOP:STEP",
                   help="bump frequencies in Hz, inclusive (default 1.0:10.0:0.1, --quick "
                        "1.0:10.0:1.5)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:            # --help
            return int(exc.code or 0)
        freqs = parse_freqs(args.freqs or ("1.0:10.0:1.5" if args.quick else "1.0:10.0:0.1"))
        if not any(1.0 - 1e-9 <= f <= 10.0 + 1e-9 for f in freqs):
            raise UsageError(f"--freqs {args.freqs!r}: no point inside 1-10 Hz, the range of J")
        if len(freqs) < 2:
            raise UsageError("--freqs: need at least 2 frequencies")
        dwell = args.dwell if args.dwell is not None else (1.0 if args.quick else 8.0)
        window = args.eval_window if args.eval_window is not None else dwell / 2.0
        if window > dwell:
            raise UsageError(f"--eval-window {window:g} must be <= --dwell {dwell:g}")
        mp = load_model_params()
        if window < 10 * mp.timing.dt:
            raise UsageError(f"--eval-window {window:g}: must be at least {10 * mp.timing.dt:g} s")
        base = load_controller_params()
        out = Path(args.out)
        if problem := out_dir_problem(out):
            raise UsageError(problem)
    except (UsageError, ParameterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    plan = (quick_plan if args.quick else full_plan)(freqs, dwell, window)
    log = (lambda msg: None) if args.quiet else _log_stderr
    try:
        s = reproduce(out, plan, mp, base, progress=not args.quiet, log=log,
                      argv_text=" ".join(argv))
    except OSError as exc:
        print(f"error: writing to {args.out}: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        for mode in MODES:
            print(f"## {MODE_TITLES[mode]}")
            print(format_claims(s["modes"][mode]["claims"]))
    print(f"wrote {s['report']} and {len(s['figures'])} figures in {s['wall']:.0f} s")
    return 0


if __name__ == "__main__":
    # run the module's imported copy, so that objects belong to mr_halfcar_ros.offline.reproduce, not
    # __main__ (pickles of MR_HALFCAR_REPRODUCE_DUMP stay loadable)
    from mr_halfcar_ros.offline.reproduce import main as _main
    sys.exit(_main())
