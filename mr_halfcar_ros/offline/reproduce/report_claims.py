"""The report's claims and noise sections: the claims table per sensing mode with its rules,
the numbers behind every claim that does not hold (or only within noise), and the two
estimates of the noise of J the verdicts are judged against."""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mr_halfcar_ros.offline.reproduce.claims import HOLDS, PITCH_HZ, format_claims
from mr_halfcar_ros.offline.reproduce.plans import (
    CONTROLLED,
    FINAL_LABELS,
    MODE_TITLES,
    MODES,
    Plan,
)
from mr_halfcar_ros.params import ModelParams


def claims_section(a: Callable[[str], None], s: dict) -> None:
    a("## Claims (docs/model.md, \"What the paper claims\")")
    a("")
    a("Each verdict comes from `evaluate_claims` applied to the numbers below; the rules are "
      "fixed in the code (`RESONANCE_TOL_HZ`, `COMPARABLE_J`, ...) and printed in the last column "
      "of the rule table. *within noise*: the difference the claim rests on is not larger than "
      "the noise of the indices (next section).")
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


def noise_section(a: Callable[[str], None], s: dict) -> None:
    plan: Plan = s["plan"]
    mp: ModelParams = s["mp"]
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
        return (f"spread of T_es at {f[k48]:.1f} Hz: {spread[k48]:.3f} (largest "
                f"{spread.max():.3f} "
                f"at {f[int(np.argmax(spread))]:.1f} Hz; >= 90 % of it at {near.min():.1f}.."
                f"{near.max():.1f} Hz); largest relative spread "
                f"{100 * rel.max():.0f} % at {f[int(np.argmax(rel))]:.1f} Hz. T_es at "
                f"{f[k48]:.1f} Hz: "
                + ", ".join(f"{c} {Tes[c][k48]:.3f}" for c in CONTROLLED) + ".")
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

