"""Pytest session isolation for mr_halfcar_ros tests.

Runs at import time, i.e. before any test module (and so rclpy) is imported:
- ROS_LOG_DIR -> a fresh temp dir unless already set (no logs under ~/.ros/log);
- ROS_DOMAIN_ID -> MR_HALFCAR_TEST_DOMAIN_BASE (default: from the master's PID) + xdist worker
  number (gwN -> N, no xdist -> 0), so parallel workers and concurrent runs don't cross-talk.
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone does NOT isolate (docs/ros_platform.md).
"""
import os
import re
import tempfile

import pytest

if not os.environ.get('ROS_LOG_DIR'):
    os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='mr_halfcar_roslog_')


def _xdist_worker_index():
    m = re.fullmatch(r'gw(\d+)', os.environ.get('PYTEST_XDIST_WORKER', ''))
    return int(m.group(1)) if m else 0


# The base comes from the pytest master's PID (workers inherit it through the environment), so
# two test runs on one machine at the same time don't share domains; ids stay in 0..101.
if not os.environ.get('MR_HALFCAR_TEST_DOMAIN_BASE'):
    os.environ['MR_HALFCAR_TEST_DOMAIN_BASE'] = str(2 * (os.getpid() % 50))
os.environ['ROS_DOMAIN_ID'] = str(
    int(os.environ['MR_HALFCAR_TEST_DOMAIN_BASE']) + _xdist_worker_index())


@pytest.fixture
def ros_context():
    """A private rclpy Context: pass ``context=ros_context`` to nodes and executors."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)


@pytest.fixture
def graph(ros_context):
    """Collects executors and nodes (`graph(thing)` returns it); destroys them before the context
    is shut down (a node left alive keeps its DDS endpoints, e.g. a latched sample that a later
    test would receive)."""
    made = []

    def add(thing):
        made.append(thing)
        return thing

    yield add
    for thing in reversed(made):
        if hasattr(thing, "destroy_node"):
            thing.destroy_node()
        else:
            thing.shutdown()


@pytest.fixture
def tmp_out(tmp_path):
    """An output directory path (not created) inside the test's tmp_path."""
    return tmp_path / 'out'
