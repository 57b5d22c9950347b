"""The reproduction's figures, in the layout of the paper's Fig. 6-11, plus two of this
project's own: ideal sensing vs the estimator, and what the FxLMS part contributes. One PNG per
call, written atomically; matplotlib set-up, colours and saving come from offline/plots.py."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mr_halfcar_ros.offline.batch import PHASES
from mr_halfcar_ros.offline.plots import colors_for, controller_name, plt, save_png
from mr_halfcar_ros.offline.results import REFERENCE_LABEL

DPI = 100


def _save(fig, path: Path) -> Path:
    return save_png(fig, path, dpi=DPI)


def fig6_time_domain(traces: Mapping[str, Mapping[str, np.ndarray]], dt: float, title: str,
                     path: Path, show_s: float = 2.0) -> Path:
    """traces: label -> {'a_s': in-phase 2 Hz heave acceleration, 'eps_s': antiphase 4.8 Hz
    pitch acceleration}; the last `show_s` seconds are drawn."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5))
    for ax, (key, sub, unit) in zip(axes, (("a_s", "(a) heave acceleration, in phase 2 Hz",
                                            r"$a_s$ [m/s$^2$]"),
                                           ("eps_s", "(b) pitch acceleration, antiphase 4.8 Hz",
                                            r"$\varepsilon_s$ [rad/s$^2$]"))):
        colors = colors_for(list(traces))
        for label, tr in traces.items():
            x = tr[key]
            n = min(len(x), int(round(show_s / dt)))
            t = (np.arange(len(x)) * dt)[-n:]
            ref = label == REFERENCE_LABEL
            ax.plot(t, x[-n:], color=colors[label], lw=1.2 if ref else 1.5,
                    ls="--" if ref else "-", label=controller_name(label))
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
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for ax, key, sub in ((axes[0], "J_vs", r"(a) heave index $J_{v_s}$, in phase"),
                         (axes[1], "J_ws", r"(b) pitch index $J_{\omega_s}$, antiphase")):
        line_label = rf"Skyhook $g_f = {g_f_line:.0f}$, x = $g_r$"
        for data, lab, col in ((equal, r"Skyhook $g_f = g_r$ (x)", "tab:blue"),
                               (line, line_label, "tab:orange")):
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
    labels = {"T_vs": r"(a) heave velocity $T_{v_r,v_s}$",
              "T_as": r"(b) heave acceleration $T_{a_r,a_s}$",
              "T_ws": r"(a) pitch velocity $T_{v_r,\omega_s}$",
              "T_es": r"(b) pitch acceleration $T_{a_r,\varepsilon_s}$"}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    colors = colors_for(list(curves))
    for ax, name in zip(axes, names):
        for label, T in curves.items():
            ref = label == REFERENCE_LABEL
            ax.plot(freqs, T[name], color=colors[label], lw=1.2 if ref else 1.6,
                    ls="--" if ref else "-", label=controller_name(label))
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
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    shown = [c for c in J["ideal"] if c != REFERENCE_LABEL]     # CONTROLLED, then any others
    colors = colors_for(shown)
    x = np.arange(len(shown))
    for ax, key, sub in ((axes[0], "J_vs", r"$J_{v_s}$, in phase"),
                         (axes[1], "J_ws", r"$J_{\omega_s}$, antiphase")):
        for k, (mode, hatch) in enumerate((("ideal", None), ("estimator", "//"))):
            vals = [J[mode][c][key] for c in shown]
            bars = ax.bar(x - 0.2 + 0.4 * k, vals, 0.38, color=[colors[c] for c in shown],
                          hatch=hatch, edgecolor="white" if hatch is None else "black",
                          alpha=1.0 if k == 0 else 0.6,
                          label="ideal sensing" if k == 0 else "estimator (hatched)")
            ax.bar_label(bars, fmt="%.3f", fontsize=7)
        ax.axhline(1.0, color="black", ls="--", lw=1, label="passive 0 A = 1")
        ax.set_xticks(x, [controller_name(c).replace(" (", "\n(") for c in shown], fontsize=8)
        ax.set_title(sub)
        ax.grid(True, axis="y", alpha=0.4)
    axes[0].set_ylabel("J (passive 0 A = 1)")
    axes[0].legend(fontsize=8)
    fig.suptitle("Ideal sensing vs the sensor-based estimator")
    fig.tight_layout()
    return _save(fig, path)


def fig_fxlms(rows: Sequence[dict], path: Path) -> Path:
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
