"""The study's figures, drawn by Optuna's matplotlib module on the package's one matplotlib
set-up (offline/plots.py: Agg, save_png): the trial history and the parameter importances
(PED-ANOVA, Optuna's default evaluator: it needs no scikit-learn)."""
from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib
import optuna
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from mr_halfcar_ros.offline.plots import save_png

TARGET = "objective"


def _figure(ax: Axes) -> Figure:
    fig = ax.get_figure(root=True)
    assert fig is not None              # Optuna draws on a figure of its own
    return fig


def plot_history(study: optuna.Study, out: Path) -> Path:
    """history.png: every complete trial's objective and the best so far."""
    from optuna.visualization.matplotlib import plot_optimization_history
    with warnings.catch_warnings(), matplotlib.rc_context():   # Optuna sets its own style
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = plot_optimization_history(study, target_name=TARGET)
        ax.set_title(f"Trial history of study {study.study_name!r}")
        ax.legend(loc="upper right")            # inside the axes, not to their right
        fig = _figure(ax)
        fig.set_size_inches(8, 4.8)
        fig.tight_layout()
        return save_png(fig, out / "history.png")


def plot_importances(study: optuna.Study, out: Path) -> Path | None:
    """importances.png, or None when the study has too few complete trials for them."""
    from optuna.visualization.matplotlib import plot_param_importances
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if len(complete) < 2:
        return None
    with warnings.catch_warnings(), matplotlib.rc_context():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = plot_param_importances(study, target_name=TARGET)
        ax.set_title(f"Parameter importances (PED-ANOVA), study {study.study_name!r}",
                     loc="left")                # replaces Optuna's title, at the same place
        fig = _figure(ax)
        fig.set_size_inches(8, 1.6 + 0.5 * len(complete[0].params))
        fig.tight_layout()
        return save_png(fig, out / "importances.png")


def importances(study: optuna.Study) -> dict[str, float]:
    """The importance of each tuned parameter (empty with fewer than two complete trials)."""
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if len(complete) < 2:
        return {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return dict(optuna.importance.get_param_importances(study))
