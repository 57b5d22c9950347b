"""The report's section on what the FxLMS part of the mixed controller contributes: J with and
without adaptation, the instrumented runs (FIR output next to the c_avg term, the leaky NLMS
fixed point of eq. 19 and the Wiener filter of the linear model) and the semi-active limit of
the rear damper (eq. 7 commanding 0 A or i_max)."""
from __future__ import annotations

from collections.abc import Callable

from mr_halfcar_ros.offline.reproduce.plans import MODES
from mr_halfcar_ros.params import ControllerParams


def fxlms_section(a: Callable[[str], None], s: dict, base: ControllerParams) -> None:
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
        a(f"| {mode} | {jm['J_vs']:.4f} | {j0['J_vs']:.4f} | {jl['J_vs']:.4f} | "
          f"{jm['J_ws']:.4f} | "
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
        a(f"| {r['mode']} | {r['phase']} | {r['f']:.1f} | {r['rms_avg']:.0f} | "
          f"{r['rms_fir']:.2f} | "
          f"{r['rms_fir'] / max(r['rms_avg'], 1e-12):.4f} | {r['rms_w_mu0']:.4f} | "
          f"{r['rms_w']:.4f} | {r['rms_y_ss']:.2f} | "
          f"{r['rms_e_ss'] / max(r['rms_d'], 1e-12):.3f} | "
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
      f"actual output is {min(act):.2f}..{max(act):.2f} times the h_ss prediction "
      "(ideal sensing).")
    a(f"- Effect: the linear model predicts that h_ss leaves {min(lin):.2f}..{max(lin):.2f} of "
      f"the pitch rate; in the nonlinear runs the adaptation leaves "
      f"{min(wred):.2f}..{max(wred):.2f} of "
      "the mu = 0 pitch rate (RMS of w_s at the diagnostic frequencies).")
    for mode in MODES:
        ms = s["modes"][mode]
        jm, j0, jl = ms["J"]["mixed_fxlms"], ms["Jx"]["mixed_mu0"], ms["Jx"]["mixed_leak0.9999"]
        js = ms["J"]["skyhook"]
        n = s["noise"][mode]["level"]
        a(f"- {mode}: adaptation changes J_ws (antiphase) from {j0['J_ws']:.3f} (mu = 0) to "
          f"{jm['J_ws']:.3f} ({jm['J_ws'] - j0['J_ws']:+.3f}, noise {n:.3f}) and J_vs (in phase) "
          f"from {j0['J_vs']:.3f} to {jm['J_vs']:.3f}; leakage 0.9999 gives J_ws "
          f"{jl['J_ws']:.3f}. "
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
