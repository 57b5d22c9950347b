"""Tuning controller parameters with Optuna on the batch engine (`mr-halfcar-tune`,
docs/tuning.md): spec (the tuning file) -> space (what is tunable, `tunable`) -> study (Optuna's
storage and sampler) -> loop (ask a batch, evaluate it in one run_batch, tell) -> report and
figures."""
from mr_halfcar_ros.offline.tune.cli import main

__all__ = ["main"]
