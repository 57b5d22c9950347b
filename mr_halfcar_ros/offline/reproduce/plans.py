"""What the reproduction runs: the controllers and sensing modes compared, and the experiment
plans (frequency grid, dwell, the gain grids of Fig. 7 and Fig. 9 and the optimiser's steps).

`full_plan` is the paper's setting (Section 4: 1-10 Hz, the gain ranges of Fig. 7/9);
`quick_plan` is a smoke run on coarse grids whose numbers are not the paper's."""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mr_halfcar_ros.offline.reproduce.search import PatternSearch
from mr_halfcar_ros.offline.results import REFERENCE_LABEL

MODES = ("ideal", "estimator")                 # ideal_sensing True / False
MODE_TITLES = {"ideal": "ideal sensing (the paper's setting: true states)",
               "estimator": "sensor-based estimator"}
PAPER_GAINS = (1800.0, 1400.0)                 # the paper's quarter-Skyhook g_f, g_r [N s/m]
CONTROLLED = ("skyhook", "skyhook2d_heave", "skyhook2d_pitch", "mixed_fxlms")
FINAL_LABELS = (REFERENCE_LABEL,) + CONTROLLED


@dataclass(frozen=True)
class Plan:
    """One experiment: the sweep (freqs x both phases, dwell from rest, evaluated over the last
    eval_window s), the optimisers' coarse grids and stencil steps, the FxLMS diagnostic
    frequencies and the RK4 substep count of the noise check."""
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
    """The paper's setting: the Fig. 7 gain lines 0..4000 step 200, log grids 0.04..1.6 for
    s_vs and s_ws, stencils down to 100 N s/m and a factor 1.05."""
    return Plan(tuple(freqs), dwell, eval_window,
                equal_gains=tuple(float(g) for g in range(0, 4001, 200)),
                g_f_line=1800.0, g_r_line=tuple(float(g) for g in range(0, 4001, 200)),
                gain_step=400.0, gain_xtol=100.0,
                s_vs_grid=tuple(np.round(np.geomspace(0.04, 1.6, 13), 4)),
                s_ws_grid=tuple(np.round(np.geomspace(0.04, 1.6, 13), 4)),
                log_step=math.log(1.36) / 2, log_xtol=math.log(1.05),
                diag_freqs=(1.5, 2.0, 3.0, 4.8, 7.0))


def quick_plan(freqs: Sequence[float], dwell: float, eval_window: float) -> Plan:
    """A smoke run: three or two points per grid and a single coarse stencil step."""
    return Plan(tuple(freqs), dwell, eval_window,
                equal_gains=(600.0, 1800.0, 3600.0), g_f_line=1800.0, g_r_line=(700.0, 1400.0),
                gain_step=600.0, gain_xtol=600.0,
                s_vs_grid=(0.1, 0.3, 0.9), s_ws_grid=(0.1, 0.3, 0.9),
                log_step=math.log(1.7), log_xtol=math.log(1.7),
                diag_freqs=(2.0, 4.8), quick=True)


def searches(plan: Plan) -> tuple[PatternSearch, PatternSearch, PatternSearch]:
    """The three optimisers of one sensing mode, started on the plan's coarse grids:
    quarter Skyhook (g_f, g_r) from the two lines of Fig. 7, and the 2-D heave (s_vs) and pitch
    (s_ws) Skyhook on log grids (Fig. 9)."""
    quarter = PatternSearch([(g, g) for g in plan.equal_gains]
                            + [(plan.g_f_line, g) for g in plan.g_r_line],
                            step=(plan.gain_step, plan.gain_step),
                            xtol=(plan.gain_xtol, plan.gain_xtol), bounds=((0.0, 8000.0),) * 2)
    heave = PatternSearch([(s,) for s in plan.s_vs_grid], step=(plan.log_step,),
                          xtol=(plan.log_xtol,), bounds=((0.005, 20.0),), log=(True,))
    pitch = PatternSearch([(s,) for s in plan.s_ws_grid], step=(plan.log_step,),
                          xtol=(plan.log_xtol,), bounds=((0.005, 20.0),), log=(True,))
    return quarter, heave, pitch
