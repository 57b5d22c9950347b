"""Pytest session isolation for mr_halfcar_ros tests.

Runs at import time, i.e. before any test module (and so rclpy) is imported:
- ROS_LOG_DIR -> a fresh temp dir unless already set (no logs under ~/.ros/log);
- ROS_DOMAIN_ID -> a domain id this process holds a lock on (below), so parallel xdist workers
  and concurrent test runs on one machine never cross-talk.
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone does NOT isolate (docs/ros_platform.md);
- FASTRTPS_DEFAULT_PROFILES_FILE -> the package's discovery profile unless one is chosen, as
  the node executables do (nodes/process.py, discovery_profile_default).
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


# Each test process (the pytest master, or each xdist worker) claims a domain id that no other
# test process on this machine holds: a lock on a file per id, held until the process exits, so
# concurrent test runs never share a domain (deriving ids from PIDs collided). Ids 1..81: 0 is
# everybody's default, 82..101 are the one-process graphs' private range (nodes/process.py).
# MR_HALFCAR_TEST_DOMAIN_BASE, if set, gives base + worker number instead.
_DOMAIN_LOCK = None
TEST_DOMAINS = range(1, 82)


def _claim_domain() -> int:
    global _DOMAIN_LOCK
    import fcntl
    lock_dir = os.path.join(tempfile.gettempdir(), 'mr_halfcar_test_domains')
    os.makedirs(lock_dir, exist_ok=True)
    n = len(TEST_DOMAINS)
    for k in range(n):
        domain = TEST_DOMAINS[(os.getpid() + k) % n]
        f = open(os.path.join(lock_dir, f'{domain}.lock'), 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _DOMAIN_LOCK = f
        return domain
    raise RuntimeError(f'no free ROS domain id in {TEST_DOMAINS} for the tests')


if os.environ.get('MR_HALFCAR_TEST_DOMAIN_BASE'):
    os.environ['ROS_DOMAIN_ID'] = str(
        int(os.environ['MR_HALFCAR_TEST_DOMAIN_BASE']) + _xdist_worker_index())
else:
    os.environ['ROS_DOMAIN_ID'] = str(_claim_domain())

# the node executables' Fast DDS profile (nodes/process.py) for this process's own participants
from mr_halfcar_ros.nodes.process import discovery_profile_default  # noqa: E402

discovery_profile_default()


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
