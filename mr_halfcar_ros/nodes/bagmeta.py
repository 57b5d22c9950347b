"""The bag's metadata.yaml names the ROS distribution it was recorded on (rosbags writes
`ros_distro: rosbags`; `ros2 bag info` and rosbag2 readers expect the distribution, here
`jazzy`). The copy of the metadata inside the MCAP file (its `rosbag2` metadata record) keeps
what rosbags wrote: rewriting the binary is not worth it, and rosbag2 reads metadata.yaml."""
from __future__ import annotations

import os
from pathlib import Path

ROS_DISTRO = "jazzy"          # the distribution of the pinned wheels (docs/ros_platform.md)


def name_distribution(bag: Path, distro: str | None = None) -> None:
    """Replace rosbags' `ros_distro` in `bag`/metadata.yaml with `distro` (default:
    $ROS_DISTRO, else jazzy); nothing if there is no metadata.yaml."""
    meta = Path(bag) / "metadata.yaml"
    if not meta.is_file():
        return
    distro = distro or os.environ.get("ROS_DISTRO") or ROS_DISTRO
    text = meta.read_text()
    new = text.replace("  ros_distro: rosbags\n", f"  ros_distro: {distro}\n")
    if new != text:
        tmp = meta.with_suffix(".yaml.tmp")
        tmp.write_text(new)
        tmp.replace(meta)
