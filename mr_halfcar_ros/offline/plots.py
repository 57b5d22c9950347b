"""Figures of a sweep in the style of the paper's Fig. 10-11 (transmissibilities) and Fig. 7/9
(quality indices). Matplotlib with the Agg backend: no display needed.

The package's one matplotlib set-up: other figure modules (offline/reproduce/figures.py) take
`plt`, `colors_for`, `controller_name` and `save_png` from here."""
from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mr_halfcar_ros.offline.results import (  # noqa: E402
    J_NAMES,
    PHASE_TITLES,
    REFERENCE_LABEL,
    T_NAMES,
    IndexRow,
    TransmissibilityRow,
    controllers_of,
    curve,
    file_mode,
    phases_of,
)

T_LABELS = {"T_vs": r"$T_{v_r,v_s}$ (heave velocity)",
            "T_ws": r"$T_{v_r,\omega_s}$ (pitch velocity)",
            "T_as": r"$T_{a_r,a_s}$ (heave acceleration)",
            "T_es": r"$T_{a_r,\varepsilon_s}$ (pitch acceleration)"}
J_LABELS = {"J_vs": r"$J_{v_s}$", "J_ws": r"$J_{\omega_s}$",
            "J_as": r"$J_{a_s}$", "J_es": r"$J_{\varepsilon_s}$"}
# the built-ins' own colours: the paper's five (as in every figure so far) and the comparison
# laws (control/comparison.py); any other label (passive_<i>A, an entry point, module:Class)
# takes the first colour of the palette not yet used in its figure (colors_for)
CONTROLLER_COLORS = {REFERENCE_LABEL: "black", "skyhook": "tab:blue",
                     "skyhook2d_heave": "tab:green", "skyhook2d_pitch": "tab:purple",
                     "mixed_fxlms": "tab:red", "groundhook": "tab:orange",
                     "hybrid": "tab:brown", "skyhook_onoff": "tab:cyan", "add": "tab:olive"}
_PALETTE = ["tab:pink", "tab:gray", "gold", "navy", "teal", "crimson", "darkkhaki", "indigo",
            "lightcoral", "lime", "sienna", "deepskyblue"]
CONTROLLER_NAMES = {REFERENCE_LABEL: "passive 0 A", "skyhook": "quarter Skyhook",
                    "skyhook2d_heave": "2-D Skyhook (heave)",
                    "skyhook2d_pitch": "2-D Skyhook (pitch)",
                    "mixed_fxlms": "mixed Skyhook/FxLMS", "groundhook": "Groundhook",
                    "hybrid": "hybrid Skyhook-Groundhook", "skyhook_onoff": "on-off Skyhook",
                    "add": "ADD (acceleration-driven)"}


def colors_for(labels: Sequence[str]) -> dict[str, str]:
    """A colour per controller label: the built-ins' own, the others the palette's colours in
    order, skipping those already taken in this figure (cycling past the palette's end)."""
    labels = list(dict.fromkeys(labels))
    taken = {CONTROLLER_COLORS[c] for c in labels if c in CONTROLLER_COLORS}
    free = iter([c for c in _PALETTE if c not in taken] or _PALETTE)
    out = {}
    for k, c in enumerate(labels):
        out[c] = CONTROLLER_COLORS.get(c) or next(free, _PALETTE[k % len(_PALETTE)])
    return out


def controller_name(label: str) -> str:
    """A legend's name for a controller label: 'quarter Skyhook', 'passive 0.5 A', or the label
    itself (a plug-in's registered name or module:Class)."""
    if label in CONTROLLER_NAMES:
        return CONTROLLER_NAMES[label]
    if label.startswith("passive_") and label.endswith("A"):
        return f"passive {label[len('passive_'):-1]} A"
    return label


def save_png(fig, path: Path, dpi: int = 110) -> Path:
    """savefig to a temporary file next to `path`, then os.replace: never a half-written PNG;
    closes the figure."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, file_mode())                 # mkstemp's 0600 -> what open() would give
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, format="png")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        plt.close(fig)
    return path


def _display(label: str) -> str:
    return "passive 0 A (reference)" if label == REFERENCE_LABEL else label


def plot_transmissibilities(table: Sequence[TransmissibilityRow], out_dir: str | Path,
                            f_range: tuple[float, float] = (1.0, 10.0)) -> list[Path]:
    """One PNG per phase (transmissibility_in.png, transmissibility_anti.png), 2x2 panels
    T_vs, T_ws, T_as, T_es vs frequency, one line per controller."""
    out_dir = Path(out_dir)
    controllers = controllers_of(table)
    colors = colors_for(controllers)
    paths = []
    for phase in phases_of(table):
        fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
        for ax, name in zip(axes.flat, T_NAMES):
            for ctrl in controllers:
                f, T = curve(table, ctrl, phase)
                if f.size == 0:
                    continue
                ref = ctrl == REFERENCE_LABEL
                ax.plot(f, T[name], color=colors[ctrl], lw=1.2 if ref else 1.6,
                        ls="--" if ref else "-", marker="." if f.size < 25 else None,
                        label=_display(ctrl))
            ax.set_title(T_LABELS[name], fontsize=11)
            ax.set_ylabel("T")
            ax.set_xlim(*f_range)
            ax.set_ylim(bottom=0.0)
            ax.grid(True, alpha=0.4)
        for ax in axes[-1]:
            ax.set_xlabel("frequency [Hz]")
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 5), frameon=False)
        fig.suptitle(f"Transmissibility, road excitation {PHASE_TITLES[phase]}", fontsize=13)
        fig.tight_layout(rect=(0, 0.06, 1, 0.96))
        path = out_dir / f"transmissibility_{phase}.png"
        paths.append(save_png(fig, path))
    return paths


def plot_indices(rows: Sequence[IndexRow], out_dir: str | Path,
                 reference: str = REFERENCE_LABEL) -> Path:
    """indices.png: per phase, grouped bars of J_vs, J_ws, J_as, J_es, one bar per controller;
    the reference is the dashed line at 1."""
    out_dir = Path(out_dir)
    phases = phases_of(rows)
    controllers = [c for c in controllers_of(rows) if c != reference]
    colors = colors_for(controllers)
    fig, axes = plt.subplots(1, max(len(phases), 1), figsize=(6.5 * max(len(phases), 1), 4.8),
                             sharey=True, squeeze=False)
    x = np.arange(len(J_NAMES))
    width = 0.8 / max(len(controllers), 1)
    top = max([r.J(n) for r in rows for n in J_NAMES if np.isfinite(r.J(n))] + [1.0])
    for ax, phase in zip(axes[0], phases):
        by_ctrl = {r.controller: r for r in rows if r.phase == phase}
        for k, ctrl in enumerate(controllers):
            if ctrl not in by_ctrl:
                continue
            vals = [by_ctrl[ctrl].J(n) for n in J_NAMES]
            bars = ax.bar(x - 0.4 + width * (k + 0.5), vals, width * 0.92, color=colors[ctrl],
                          label=ctrl)
            if len(controllers) <= 6:
                ax.bar_label(bars, fmt="%.2f", fontsize=7, padding=1)
        ax.axhline(1.0, color="black", ls="--", lw=1.2, label="passive 0 A = 1")
        ax.set_xticks(x, [J_LABELS[n] for n in J_NAMES])
        ax.set_title(f"Quality indices, {PHASE_TITLES[phase]}")
        ax.set_ylim(0.0, 1.12 * top)
        ax.grid(True, axis="y", alpha=0.4)
    axes[0][0].set_ylabel("J (relative to passive 0 A)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return save_png(fig, out_dir / "indices.png")
