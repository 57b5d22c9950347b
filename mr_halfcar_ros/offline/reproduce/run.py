"""The whole reproduction, in order; each step's many simulations go into as few `run_batch`
calls as possible, because the batch engine is vectorised over scenarios:

1. optimisation rounds: every optimiser's proposals of one round, for both sensing modes, in
   ONE batch (`plans.searches`: quarter Skyhook on J_avg, 2-D heave Skyhook on J_vs in phase,
   2-D pitch Skyhook on J_ws antiphase);
2. the optimised controllers, the mixed Skyhook/FxLMS (front gain = the optimised g_f) and its
   two diagnostic variants (mu = 0; leakage 0.9999);
3. the noise check: the key configurations with more RK4 substeps;
4. Fig. 6 time traces and the instrumented FxLMS runs;
5. figures, the claims and report.md (`finish`, which `report_from_dump` re-runs alone).

Set MR_HALFCAR_REPRODUCE_DUMP=FILE to pickle the numbers `finish` works from."""
from __future__ import annotations

import dataclasses
import math
import os
import pickle
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mr_halfcar_ros.control.laws import c_avg_of
from mr_halfcar_ros.offline.batch import PHASES, Scenario, run_batch
from mr_halfcar_ros.offline.reproduce import laws
from mr_halfcar_ros.offline.reproduce.body_modes import body_modes
from mr_halfcar_ros.offline.reproduce.claims import FLAT_REL, claim_inputs_from, evaluate_claims
from mr_halfcar_ros.offline.reproduce.evaluate import Evaluator
from mr_halfcar_ros.offline.reproduce.figures import (
    fig6_time_domain,
    fig7_quarter_skyhook,
    fig8_heave_skyhook,
    fig9_2d_skyhook,
    fig_fxlms,
    fig_sensing_difference,
    fig_transmissibility,
)
from mr_halfcar_ros.offline.reproduce.instrumented import fxlms_diagnostics
from mr_halfcar_ros.offline.reproduce.noise import noise_level
from mr_halfcar_ros.offline.reproduce.plans import MODE_TITLES, MODES, PAPER_GAINS, Plan, searches
from mr_halfcar_ros.offline.reproduce.report import write_report
from mr_halfcar_ros.offline.reproduce.search import PatternSearch, Point, flat_interval
from mr_halfcar_ros.offline.results import REFERENCE_LABEL, compute_indices
from mr_halfcar_ros.params import ControllerParams, ModelParams

DUMP_ENV = "MR_HALFCAR_REPRODUCE_DUMP"
OBJECTIVES = {"quarter": "J_avg", "heave": "J_vs", "pitch": "J_ws"}   # what each search minimises


@dataclass
class ModeResult:
    """One sensing mode: its base parameters, its three searches and the configurations run."""
    base: ControllerParams
    quarter: PatternSearch
    heave: PatternSearch
    pitch: PatternSearch
    final: dict[str, ControllerParams] = field(default_factory=dict)
    extra: dict[str, ControllerParams] = field(default_factory=dict)

    def config(self, which: str, x: Point) -> ControllerParams:
        """The configuration a search point stands for (which: quarter, heave or pitch)."""
        if which == "quarter":
            return self.base.replace(algorithm="skyhook", g_f=x[0], g_r=x[1])
        if which == "heave":
            return self.base.replace(algorithm="skyhook2d_heave", s_vs=x[0])
        return self.base.replace(algorithm="skyhook2d_pitch", s_ws=x[0])


def log_stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _optimise(ev: Evaluator, modes: dict[str, ModeResult], passive: ControllerParams) -> None:
    """Step 1: ask every search, run all proposals in one batch, tell; until all are done."""
    rnd = 0
    while True:
        asks = {(mode, which): getattr(modes[mode], which).ask()
                for mode in MODES for which in ("quarter", "heave", "pitch")}
        cfgs = [modes[m].config(w, x) for (m, w), pts in asks.items() for x in pts]
        if not cfgs:
            return
        rnd += 1
        ev.run([passive] + cfgs, desc=f"optimisation round {rnd}"
               + (" (coarse grids, Fig. 7/9 scans)" if rnd == 1 else " (local stencils)"))
        for (m, w), pts in asks.items():
            if pts:
                getattr(modes[m], w).tell({x: ev.j_pair(modes[m].config(w, x))[OBJECTIVES[w]]
                                           for x in pts})


def _finalise(modes: dict[str, ModeResult], passive: ControllerParams) -> None:
    """Step 2: the optimised controllers (final) and the diagnostic variants (extra)."""
    for mr in modes.values():
        (g_f, g_r), _ = mr.quarter.best
        mr.final = {REFERENCE_LABEL: passive,
                    "skyhook": mr.config("quarter", (g_f, g_r)),
                    "skyhook2d_heave": mr.config("heave", mr.heave.best[0]),
                    "skyhook2d_pitch": mr.config("pitch", mr.pitch.best[0]),
                    "mixed_fxlms": mr.base.replace(algorithm="mixed_fxlms", g_f=g_f)}
        mixed = mr.final["mixed_fxlms"]
        mr.extra = {"skyhook_paper": mr.config("quarter", PAPER_GAINS),
                    "mixed_mu0": mixed.replace(fxlms_mu=0.0),
                    "mixed_leak0.9999": mixed.replace(fxlms_leakage=0.9999)}


def _noise_rows(ev: Evaluator, modes: dict[str, ModeResult], passive: ControllerParams,
                plan: Plan, progress: bool, log: Callable[[str], None]
                ) -> tuple[list[tuple[str, str, dict, dict]], int]:
    """Step 3: (mode, label, J with the plant's substeps, J with plan.noise_substeps) of the key
    configurations, and how many scenarios that took."""
    mp8 = dataclasses.replace(ev.mp, timing=dataclasses.replace(ev.mp.timing,
                                                                substeps=plan.noise_substeps))
    ev8 = Evaluator(mp8, plan.freqs, plan.dwell, plan.eval_window, progress, log)
    ev8.reference = passive
    key_cfgs = {mode: {**mr.final, "skyhook_paper": mr.extra["skyhook_paper"],
                       "mixed_mu0": mr.extra["mixed_mu0"]} for mode, mr in modes.items()}
    ev8.run([passive] + [c for d in key_cfgs.values() for c in d.values()],
            desc=f"noise check: key configurations with {plan.noise_substeps} substeps")
    rows = [(mode, label, ev.j_pair(cfg), ev8.j_pair(cfg))
            for mode, d in key_cfgs.items() for label, cfg in d.items()
            if label != REFERENCE_LABEL]
    return rows, ev8.n_scenarios


def _fig6_traces(modes: dict[str, ModeResult], mp: ModelParams, plan: Plan, progress: bool,
                 log: Callable[[str], None]) -> tuple[dict[str, dict[str, dict]], int]:
    """Step 4a: per mode and final controller, a_s in phase at 2 Hz and eps_s antiphase at
    4.8 Hz over the whole dwell; and how many scenarios that took."""
    fig6_sc = []
    for mr in modes.values():
        for cfg in mr.final.values():
            fig6_sc += [Scenario(cfg, "in", 2.0), Scenario(cfg, "anti", 4.8)]
    log(f"Fig. 6 time traces: {len(fig6_sc)} scenarios")
    r6 = run_batch(fig6_sc, mp, dwell=plan.dwell, eval_window=plan.eval_window,
                   record=("a_s", "eps_s"), progress=progress, desc="Fig. 6")
    traces: dict[str, dict[str, dict]] = {mode: {} for mode in MODES}
    j = 0
    for mode, mr in modes.items():
        for label in mr.final:
            traces[mode][label] = {"a_s": r6.traces["a_s"][:, j],
                                   "eps_s": r6.traces["eps_s"][:, j + 1]}
            j += 2
    return traces, len(fig6_sc)


def _fig8_curves(ev: Evaluator, mr: ModeResult) -> list[tuple[str, np.ndarray]]:
    """Fig. 8: T_vs in phase of the heave 2-D Skyhook at the evaluated s_vs nearest to 4, 2, 1,
    1/2 and 1/4 times the optimum, largest s_vs (least actuated) first."""
    s_vs = mr.heave.best[0][0]
    grid = sorted(x[0] for x in mr.heave.history)
    picks: list[tuple[float, str]] = []
    for factor, word in ((4.0, "under-actuated"), (2.0, "under-actuated"), (1.0, "optimum"),
                         (0.5, "over-actuated"), (0.25, "over-actuated")):
        s = min(grid, key=lambda v: abs(math.log(v / (s_vs * factor))))
        if s not in [q for q, _ in picks]:
            picks.append((s, word))
    return [(rf"$s_{{v_s}}$ = {s:.3g} ({word})", ev.T(mr.config("heave", (s,)), "in")["T_vs"])
            for s, word in sorted(picks, reverse=True)]


def _summarise_mode(mode: str, mr: ModeResult, ev: Evaluator, traces: dict, plan: Plan,
                    out: Path, figures: list[Path]) -> dict:
    """Step 5 for one mode: its Fig. 6-11 (appended to `figures`) and its numbers."""
    suffix = "" if mode == "ideal" else "_estimator"
    title = MODE_TITLES[mode]
    freqs = np.asarray(plan.freqs)
    Jf = {lab: ev.j_pair(cfg) for lab, cfg in mr.final.items()}
    curves = {lab: {p: ev.T(cfg, p) for p in PHASES} for lab, cfg in mr.final.items()}
    equal = [(g, ev.j_pair(mr.config("quarter", (g, g)))) for g in plan.equal_gains]
    line = [(g, ev.j_pair(mr.config("quarter", (plan.g_f_line, g)))) for g in plan.g_r_line]
    eq_flat = flat_interval([g for g, _ in equal], [j["J_avg"] for _, j in equal], FLAT_REL)
    ln_flat = flat_interval([g for g, _ in line], [j["J_avg"] for _, j in line], FLAT_REL)
    box, n_flat = mr.quarter.flat_region(FLAT_REL)
    heave_scan = sorted((x[0], ev.j_pair(mr.config("heave", x))) for x in mr.heave.history)
    pitch_scan = sorted((x[0], ev.j_pair(mr.config("pitch", x))) for x in mr.pitch.history)
    s_vs, s_ws = mr.heave.best[0][0], mr.pitch.best[0][0]
    passive = mr.final[REFERENCE_LABEL]
    figures.append(fig6_time_domain(traces[mode], ev.mp.timing.dt, title,
                                    out / f"fig06_time_domain{suffix}.png"))
    figures.append(fig7_quarter_skyhook(equal, line, plan.g_f_line, Jf["mixed_fxlms"], title,
                                        out / f"fig07_quarter_skyhook_gains{suffix}.png"))
    figures.append(fig8_heave_skyhook(freqs, _fig8_curves(ev, mr), ev.T(passive, "in")["T_vs"],
                                      title, out / f"fig08_heave_skyhook{suffix}.png"))
    figures.append(fig9_2d_skyhook(heave_scan, pitch_scan, (s_vs, s_ws), Jf["mixed_fxlms"],
                                   title, out / f"fig09_2d_skyhook{suffix}.png"))
    figures.append(fig_transmissibility(freqs, {lab: c["in"] for lab, c in curves.items()},
                                        ("T_vs", "T_as"), "in-phase excitation (heave)", 10,
                                        title, out / f"fig10_heave_in_phase{suffix}.png"))
    figures.append(fig_transmissibility(freqs, {lab: c["anti"] for lab, c in curves.items()},
                                        ("T_ws", "T_es"), "antiphase excitation (pitch)", 11,
                                        title, out / f"fig11_pitch_antiphase{suffix}.png"))
    labelled = list(mr.final.items()) + [
        ("skyhook_1800_1400", mr.extra["skyhook_paper"]),
        ("mixed_fxlms_mu0", mr.extra["mixed_mu0"]),
        ("mixed_fxlms_leak0.9999", mr.extra["mixed_leak0.9999"])]
    index_rows = compute_indices(ev.rows(labelled), reference=REFERENCE_LABEL)
    eq_opt, _, eq_lo, eq_hi = eq_flat
    ln_opt, _, ln_lo, ln_hi = ln_flat
    return dict(J=Jf, Jx={k: ev.j_pair(c) for k, c in mr.extra.items()},
                index_rows=index_rows, equal=equal, line=line,
                equal_flat=(eq_opt, eq_lo, eq_hi), line_flat=(ln_opt, ln_lo, ln_hi),
                quarter=mr.quarter, heave=mr.heave, pitch=mr.pitch, heave_scan=heave_scan,
                pitch_scan=pitch_scan, box=box, n_flat=n_flat, final=mr.final, curves=curves)


def reproduce(out: Path, plan: Plan, mp: ModelParams, base: ControllerParams, progress: bool,
              log: Callable[[str], None] = log_stderr, argv_text: str = "") -> dict:
    """Run steps 1-5 (the module docstring) into `out`; returns the summary `finish` made."""
    t_start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    ev = Evaluator(mp, plan.freqs, plan.dwell, plan.eval_window, progress, log)
    passive = base.replace(algorithm="passive", passive_current=0.0, ideal_sensing=True)
    ev.reference = passive
    modes = {mode: ModeResult(base.replace(ideal_sensing=(mode == "ideal")), *searches(plan))
             for mode in MODES}

    _optimise(ev, modes, passive)
    _finalise(modes, passive)
    comparison = {mode: laws.configs(mr.base) for mode, mr in modes.items()}
    ev.run([passive] + [c for mr in modes.values()
                        for c in (*mr.final.values(), *mr.extra.values())]
           + [c for d in comparison.values() for c in d.values()],
           desc="final controllers, FxLMS variants and comparison laws")
    noise_rows, n_noise = _noise_rows(ev, modes, passive, plan, progress, log)
    traces, n_fig6 = _fig6_traces(modes, mp, plan, progress, log)
    diag = fxlms_diagnostics(mp, {m: mr.final["mixed_fxlms"] for m, mr in modes.items()}, plan,
                             log)

    summary: dict = {"modes": {}, "noise_rows": noise_rows, "diag": diag,
                     "comparison": {m: laws.numbers(ev, c) for m, c in comparison.items()}}
    figures: list[Path] = []
    for mode, mr in modes.items():
        summary["modes"][mode] = _summarise_mode(mode, mr, ev, traces, plan, out, figures)
    figures.append(fig_sensing_difference({m: summary["modes"][m]["J"] for m in MODES},
                                          out / "fig_sensing_difference.png"))
    figures.append(fig_fxlms(diag, out / "fig_fxlms_contribution.png"))
    wall = time.perf_counter() - t_start
    summary.update(wall=wall, n_scenarios=ev.n_scenarios + n_noise + n_fig6,
                   figures=figures, plan=plan, mp=mp, base=base, argv_text=argv_text,
                   c_avg=c_avg_of(modes["ideal"].final["mixed_fxlms"], mp))
    summary["body_modes"] = body_modes(mp.vehicle)
    dump = os.environ.get(DUMP_ENV)
    if dump:                     # developer aid: the numbers, see report_from_dump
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
    return finish(pickle.loads(Path(dump).read_bytes()), Path(out))
