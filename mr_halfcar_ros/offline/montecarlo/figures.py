"""Figures of a Monte Carlo run, on offline/plots.py's matplotlib set-up.

``ecdf.png``: the empirical distribution of each headline index (heave J_vs, J_as in phase;
pitch J_ws, J_es in antiphase) over the uncertain vehicles, one curve per controller; J = 1 is
the passive 0 A reference of the same vehicle.

``sensitivity.png``: per phase, the Spearman rank correlation of the velocity index (J_vs in
phase, J_ws in antiphase) with each uncertain parameter, one bar per controller.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mr_halfcar_ros.offline.montecarlo.outputs import Table
from mr_halfcar_ros.offline.montecarlo.work import Plan
from mr_halfcar_ros.offline.plots import CONTROLLER_COLORS, J_LABELS, plt, save_png

HEADLINE = {"in": ("J_vs", "J_as"), "anti": ("J_ws", "J_es")}
_SPARE = ["tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def _color(label: str, k: int) -> str:
    return CONTROLLER_COLORS.get(label, _SPARE[k % len(_SPARE)])


def plot_ecdf(table: Table, plan: Plan, out: Path) -> Path:
    panels = [(p, n) for p in plan.phases for n in HEADLINE[p]]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.0 * len(panels), 3.6), squeeze=False)
    for ax, (phase, name) in zip(axes[0], panels):
        for k, c in enumerate(plan.reported):
            x = np.sort(table.J[name][table.select(c, phase)])
            y = np.arange(1, x.size + 1) / x.size
            ax.step(x, y, where="post", color=_color(c, k), label=c)
        ax.axvline(1.0, color="black", lw=0.8, ls=":")
        ax.set_xlabel(f"{J_LABELS[name]} ({phase})")
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fraction of vehicles <= J")
    axes[0][-1].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Quality indices over {int(table.sample.max()) + 1} uncertain vehicles "
                 f"(J < 1: better than passive 0 A)")
    fig.tight_layout()
    return save_png(fig, out / "ecdf.png")


def plot_sensitivity(rows: Sequence[Sequence[object]], plan: Plan, names: Sequence[str],
                     out: Path) -> Path:
    """Bars of spearman_rho from outputs.sensitivity_rows."""
    rho = {(r[0], r[1], r[2], r[3]): r[4] for r in rows}
    fig, axes = plt.subplots(len(plan.phases), 1, figsize=(max(6.0, 1.1 * len(names) + 2), 3.2
                                                            * len(plan.phases)), squeeze=False)
    width = 0.8 / max(1, len(plan.reported))
    pos = np.arange(len(names))
    for ax, phase in zip(axes[:, 0], plan.phases):
        name = HEADLINE[phase][0]
        for k, c in enumerate(plan.reported):
            v = [rho.get((c, phase, name, p), math.nan) for p in names]
            ax.bar(pos + (k - (len(plan.reported) - 1) / 2) * width,
                   [0.0 if math.isnan(float(x)) else x for x in v], width,  # type: ignore[arg-type]
                   color=_color(c, k), label=c)
        ax.axhline(0.0, color="black", lw=0.8)
        ax.set_xticks(pos, list(names), rotation=20, ha="right", fontsize=8)
        ax.set_ylim(-1.0, 1.0)
        ax.set_ylabel(f"Spearman rho of {J_LABELS[name]}")
        ax.set_title(f"sensitivity of {J_LABELS[name]} ({phase})", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, out / "sensitivity.png")
