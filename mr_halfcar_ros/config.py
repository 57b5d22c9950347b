"""Where `msg_configs/` is: the source tree, an editable install, or a colcon install."""
from __future__ import annotations

import os
from pathlib import Path

_ENV = "MR_HALFCAR_CONFIG_DIR"


def config_dir() -> Path:
    """`msg_configs/`: $MR_HALFCAR_CONFIG_DIR, else next to the package (source tree), else the
    ament share directory of an installed package (`<prefix>/share/mr_halfcar_ros/msg_configs`)."""
    if os.environ.get(_ENV):
        return Path(os.environ[_ENV])
    here = Path(__file__).resolve().parent
    candidates = [here.parent / "msg_configs"]
    # colcon: <prefix>/lib/python3.X/site-packages/mr_halfcar_ros -> <prefix>/share/mr_halfcar_ros
    for parent in here.parents:
        candidates.append(parent / "share" / "mr_halfcar_ros" / "msg_configs")
    for c in candidates:
        if (c / "model.yaml").is_file():
            return c
    looked = ", ".join(map(str, candidates[:3]))
    raise FileNotFoundError(f"msg_configs/ not found (looked in {looked}, ...); set {_ENV}")


def config_path(name: str) -> Path:
    """A file of `msg_configs/`, e.g. config_path("model.yaml")."""
    return config_dir() / name
