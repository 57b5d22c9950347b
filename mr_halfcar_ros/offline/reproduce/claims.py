"""The paper's results (Section 4) as claims C1-C8, each decided from the numbers by a rule fixed
before any run: the heave resonance near 2 Hz (C1), pitch differences largest near 4.8 Hz
antiphase (C2), quarter Skyhook good at heave and weaker at pitch (C3), the mixed Skyhook/FxLMS
comparable at heave (C4) and clearly better at pitch (C5), the 2-D Skyhook trade-off (C6), the
Skyhook optimum near g_f = 1800, g_r = 1400 in a wide flat region (C7), and the Fig. 9
statements of Sec. 4.2 (C8). A difference not larger than the noise of J is "within noise"."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mr_halfcar_ros.offline.batch import PHASES
from mr_halfcar_ros.offline.reproduce.evaluate import Evaluator
from mr_halfcar_ros.offline.reproduce.plans import CONTROLLED, FINAL_LABELS
from mr_halfcar_ros.offline.reproduce.search import PatternSearch, flat_interval
from mr_halfcar_ros.offline.results import REFERENCE_LABEL
from mr_halfcar_ros.params import ControllerParams

# --- the claim rules (fixed before any run; see evaluate_claims) -----------------------------
RESONANCE_HZ, RESONANCE_TOL_HZ = 2.0, 0.3      # "close to 2 Hz": within +-0.3 Hz
PITCH_HZ, PITCH_TOL_HZ = 4.8, 0.5              # "near 4.8 Hz": within +-0.5 Hz
COMPARABLE_J = 0.05                            # "comparable": |dJ| <= 0.05 (5 % of passive)
CLEARLY_J = 0.05                               # "clearly better": dJ >= 0.05 and above noise
FLAT_REL = 0.01                                # "flat": J within 1 % of the optimum
WIDE_REL = 0.5                                 # "wide": the 1 % region spans >= 50 % of g*

HOLDS, FAILS, NOISE = "holds", "does not hold", "within noise"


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


Curves = Mapping[str, Mapping[str, Mapping[str, np.ndarray]]]   # label -> phase -> T name


def claim_inputs_from(freqs: np.ndarray, curves: Curves,
                      J: Mapping[str, Mapping[str, float]], J_paper: Mapping[str, float],
                      quarter: PatternSearch, equal: Sequence[tuple[float, dict]],
                      noise: float) -> ClaimInputs:
    """ClaimInputs from the numbers: curves and J (j_pair dicts) of FINAL_LABELS, J of quarter
    Skyhook at the paper's gains, the (g_f, g_r) search and the equal-gain scan [(g, j_pair)]."""
    eq_opt, _, eq_lo, eq_hi = flat_interval([g for g, _ in equal],
                                            [j["J_avg"] for _, j in equal], FLAT_REL)
    (g_f, g_r), j_opt = quarter.best
    box, _ = quarter.flat_region(FLAT_REL)
    return ClaimInputs(freqs=np.asarray(freqs, dtype=float),
                       curves={lab: dict(curves[lab]) for lab in FINAL_LABELS},
                       J={lab: {"J_vs": J[lab]["J_vs"], "J_ws": J[lab]["J_ws"]}
                          for lab in FINAL_LABELS},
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

def _diff_verdict(delta: float, noise: float) -> str:
    """delta > 0 supports the claim."""
    if abs(delta) <= noise:
        return NOISE
    return HOLDS if delta > 0 else FAILS


def evaluate_claims(m: ClaimInputs) -> list[Claim]:
    """The claims C1-C8 (the module docstring), each decided from `m` by a fixed rule."""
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
                     f"J_avg within 1 %: equal gains {lo:.0f}..{hi:.0f} (optimum "
                     f"{m.equal_opt:.0f}, width {100 * width:.0f} %); 2-D search g_f "
                     f"{gf0:.0f}..{gf1:.0f}, g_r {gr0:.0f}..{gr1:.0f}",
                     HOLDS if width >= WIDE_REL else FAILS,
                     f"the equal-gain 1 % region spans >= {100 * WIDE_REL:.0f} % of its optimum"))

    # C8 the paper's Fig. 9 statements (Sec. 4.2)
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
