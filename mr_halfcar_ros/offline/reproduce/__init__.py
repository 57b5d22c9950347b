"""`mr-halfcar-reproduce --out DIR`: the paper's whole evaluation (Section 4) regenerated with
this project's numbers, as PNG figures and one Markdown report, DIR/report.md.

1. Optimisation of the non-adaptive controllers by a batched pattern search: a coarse grid
   first, then full 3^d stencils around the incumbent, halving the step when the centre stays
   best, down to a few percent.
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
5. The paper's results as claims C1-C8, each decided from the numbers by a fixed rule, for
   ideal sensing (the paper's setting) and for the sensor-based estimator.

Where what is: search.py (the optimiser, standalone), plans.py (what is run), evaluate.py (the
evaluator on the batch engine), noise.py, claims.py, body_modes.py, instrumented.py (the FxLMS
runs), figures.py, report.py with report_claims.py and report_fxlms.py, run.py (steps 1-5 in
order), cli.py (the command; `python -m mr_halfcar_ros.offline.reproduce` runs it too).
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# body_modes (numpy only) is imported here: a lazy name equal to its submodule's would be
# shadowed by the submodule once that is imported.
from mr_halfcar_ros.offline.reproduce.body_modes import body_modes
from mr_halfcar_ros.offline.reproduce.cli import build_parser, main

if TYPE_CHECKING:
    from mr_halfcar_ros.offline.reproduce.claims import (
        FAILS,
        HOLDS,
        NOISE,
        Claim,
        ClaimInputs,
        claim_inputs,
        claim_inputs_from,
        evaluate_claims,
        format_claims,
    )
    from mr_halfcar_ros.offline.reproduce.evaluate import Evaluator
    from mr_halfcar_ros.offline.reproduce.instrumented import (
        Instrumented,
        fxlms_diagnostics,
        lms_steady_state,
        run_instrumented,
    )
    from mr_halfcar_ros.offline.reproduce.noise import noise_level, scan_roughness
    from mr_halfcar_ros.offline.reproduce.plans import (
        CONTROLLED,
        FINAL_LABELS,
        MODE_TITLES,
        MODES,
        PAPER_GAINS,
        Plan,
        full_plan,
        quick_plan,
    )
    from mr_halfcar_ros.offline.reproduce.run import finish, report_from_dump, reproduce
    from mr_halfcar_ros.offline.reproduce.search import PatternSearch, flat_interval, minimise

# The rest is imported on first use (PEP 562): `mr-halfcar-reproduce --help` (this package's
# main) need not load the batch engine and matplotlib.
_WHERE = {"Claim": "claims", "ClaimInputs": "claims",
          "FAILS": "claims", "HOLDS": "claims", "NOISE": "claims", "claim_inputs": "claims",
          "claim_inputs_from": "claims", "evaluate_claims": "claims", "format_claims": "claims",
          "Evaluator": "evaluate", "Instrumented": "instrumented",
          "fxlms_diagnostics": "instrumented", "lms_steady_state": "instrumented",
          "run_instrumented": "instrumented", "noise_level": "noise", "scan_roughness": "noise",
          "CONTROLLED": "plans", "FINAL_LABELS": "plans", "MODES": "plans",
          "MODE_TITLES": "plans", "PAPER_GAINS": "plans", "Plan": "plans", "full_plan": "plans",
          "quick_plan": "plans", "finish": "run", "report_from_dump": "run", "reproduce": "run",
          "PatternSearch": "search", "flat_interval": "search", "minimise": "search"}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CONTROLLED", "FAILS", "FINAL_LABELS", "HOLDS", "MODES", "MODE_TITLES", "NOISE",
    "PAPER_GAINS", "Claim", "ClaimInputs", "Evaluator", "Instrumented", "PatternSearch", "Plan",
    "body_modes", "build_parser", "claim_inputs", "claim_inputs_from", "evaluate_claims",
    "finish", "flat_interval", "format_claims", "full_plan", "fxlms_diagnostics",
    "lms_steady_state", "main", "minimise", "noise_level", "quick_plan", "report_from_dump",
    "reproduce", "run_instrumented", "scan_roughness",
]
