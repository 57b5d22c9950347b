"""Figures of a road sweep: weighted body acceleration and dynamic tyre load against speed (one
panel per class, one line per controller, mean over seeds with its spread), the comfort against
road-holding trade-off, and the PSD of the body acceleration against passive 0 A."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mr_halfcar_ros.offline.plots import colors_for, plt, save_png
from mr_halfcar_ros.offline.results import REFERENCE_LABEL
from mr_halfcar_ros.offline.roadsweep.tables import MetricsRow, summarise


def _against_speed(rows: Sequence[MetricsRow], metric: str, ylabel: str, path: Path) -> Path:
    summary = summarise(rows)
    classes = list(dict.fromkeys(k[2] for k in summary))
    controllers = list(dict.fromkeys(k[0] for k in summary))
    colors = colors_for(controllers)
    fig, axes = plt.subplots(1, len(classes), figsize=(4.5 * len(classes), 3.6), squeeze=False)
    for ax, cls in zip(axes[0], classes):
        for ctrl in controllers:
            keys = sorted((k for k in summary if k[0] == ctrl and k[2] == cls),
                          key=lambda k: k[3])
            v = np.array([k[3] for k in keys])
            mean = np.array([summary[k][metric][0] for k in keys])
            sd = np.array([summary[k][metric][1] for k in keys])
            ax.errorbar(v, mean, yerr=sd, marker="o", ms=3, capsize=2, label=ctrl,
                        color=colors[ctrl])
        ax.set_title(f"class {cls}" if cls else keys[0][1] if keys else "")
        ax.set_xlabel("speed, m/s")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][-1].legend(fontsize=7)
    return save_png(fig, path)


def _tradeoff(rows: Sequence[MetricsRow], path: Path) -> Path:
    summary = summarise(rows)
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    colors = colors_for([k[0] for k in summary])
    for ctrl, color in colors.items():
        keys = [k for k in summary if k[0] == ctrl]
        x = [0.5 * (summary[k]["tyre_load_f"][0] + summary[k]["tyre_load_r"][0]) for k in keys]
        y = [summary[k]["aw_cg"][0] for k in keys]
        ax.scatter(x, y, s=14, label=ctrl, color=color)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("road holding: RMS F_dyn / F_stat, mean of the axles")
    ax.set_ylabel("comfort: Wk-weighted RMS a_s at the CG, m/s^2")
    ax.set_title("trade-off (each point: one class x speed, mean over seeds)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return save_png(fig, path)


def _psd(rows: Sequence[MetricsRow], f: np.ndarray, psd: np.ndarray, path: Path) -> Path:
    """At the middle class and speed of the sweep: each controller's PSD of a_s (mean over
    seeds) divided by passive 0 A's."""
    classes = sorted({r.road.road_class for r in rows})
    speeds = sorted({r.road.speed for r in rows})
    cls, speed = classes[len(classes) // 2], speeds[len(speeds) // 2]
    mean: dict[str, np.ndarray] = {}
    for ctrl in dict.fromkeys(r.controller for r in rows):
        cols = [j for j, r in enumerate(rows) if r.controller == ctrl
                and r.road.road_class == cls and r.road.speed == speed]
        mean[ctrl] = psd[:, cols].mean(axis=1)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    band = (f > 0.2) & (f <= 30.0)
    colors = colors_for(list(mean))
    for ctrl, p in mean.items():
        a1.loglog(f[band], p[band], label=ctrl, color=colors[ctrl])
        if REFERENCE_LABEL in mean:
            ref = np.maximum(mean[REFERENCE_LABEL][band], 1e-300)
            a2.semilogx(f[band], p[band] / ref, color=colors[ctrl])
    a1.set_ylabel("PSD of a_s, (m/s^2)^2/Hz")
    a1.set_title(f"{rows[0].road.label} {('class ' + cls) if cls else ''}, {speed:g} m/s")
    a1.legend(fontsize=7)
    a2.set_ylabel(f"ratio to {REFERENCE_LABEL}")
    a2.set_xlabel("frequency, Hz")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    return save_png(fig, path)


def plot_all(rows: Sequence[MetricsRow], f: np.ndarray | None, psd: np.ndarray | None,
             out: Path) -> list[Path]:
    """The figures of the module doc; without a PSD (f, psd None: the analysis of bags) the
    first three."""
    files = [_against_speed(rows, "aw_cg", "Wk-weighted RMS a_s at the CG, m/s^2",
                            out / "comfort_vs_speed.png"),
             _against_speed(rows, "tyre_load_f", "front RMS F_dyn / F_stat",
                            out / "tyre_load_vs_speed.png"),
             _tradeoff(rows, out / "tradeoff.png")]
    if f is not None and psd is not None:
        files.append(_psd(rows, f, psd, out / "psd_body_acceleration.png"))
    return files
