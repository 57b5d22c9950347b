"""A node process's SIGINT / SIGTERM (nodes/process.py): the first stops the spin loop and the
node closes cleanly; a second within RELAY_S is the same stop, as `ros2 launch` sends one after
a terminal's Ctrl-C reached the whole process group (a second signal used to raise
KeyboardInterrupt, inside an executor callback an abort: "terminate called after throwing an
instance of 'pybind11::error_already_set'", exit -6, seen with the real ros2 launch); a later
one interrupts for good."""
import contextlib
import os
import signal
import sys
import time

import pytest
from helpers import spin_until, start_process
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from mr_halfcar_ros.nodes import endpoints, process
from mr_halfcar_ros.nodes.codec import codec


def test_a_second_signal_soon_after_the_first_is_the_same_stop_and_a_later_one_ends_it():
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    flag = process.install_stop_handlers(relay_s=3600.0)
    try:
        assert not flag
        signal.raise_signal(signal.SIGINT)          # (the handler runs before this returns)
        assert flag and flag.signum == signal.SIGINT
        signal.raise_signal(signal.SIGTERM)         # the relay: nothing more
        signal.raise_signal(signal.SIGINT)
        assert flag.signum == signal.SIGINT
        flag.at -= 3600.0                           # as if an hour later: interrupted for good
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_DFL
        # the node executable done after a signal: a relayed signal is ignored while it ends
        flag.restore(ending=True)
        assert [signal.getsignal(s) for s in previous] == [signal.SIG_IGN] * 2
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    # done without a signal, or in a process that goes on: the previous handlers come back
    flag = process.install_stop_handlers()
    flag.restore(ending=True)
    assert {s: signal.getsignal(s) for s in previous} == previous
    flag = process.install_stop_handlers()
    signal.raise_signal(signal.SIGINT)
    flag.restore()
    assert flag and {s: signal.getsignal(s) for s in previous} == previous


def test_a_recorder_busy_with_messages_closes_its_bag_on_a_burst_of_signals(
        ros_context, graph, tmp_path):
    bag = tmp_path / "bag"
    proc = start_process([sys.executable, "-m", "mr_halfcar_ros.nodes.recorder_node",
                          "--ros-args", "-p", f"bag:={bag}", "-p", "topics:=[truth]"])
    try:
        node = graph(Node("feeder", context=ros_context))
        pub = endpoints.publisher(node, "truth", min_depth=1000)
        ex = graph(EventsExecutor(context=ros_context))
        ex.add_node(node)
        spin_until(ex, lambda: pub.get_subscription_count() >= 1, 40.0,
                   "the recorder never subscribed", [proc])
        tc = codec("truth")
        for k in range(3000):                        # its callbacks busy when the signals come
            pub.publish(tc.encode(k * 1_000_000, [0.0] * 24))
        # the first signal, then more while it stops, destroys its node and closes the bag
        # (where the relayed one of a launch came); the process ends well within RELAY_S
        start = time.monotonic()
        os.kill(proc.pid, signal.SIGINT)
        k = 3000
        while proc.poll() is None and time.monotonic() - start < 0.5 * process.RELAY_S:
            pub.publish(tc.encode(k * 1_000_000, [0.0] * 24))
            k += 1
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGINT)
            time.sleep(0.005)
        output = proc.communicate(timeout=60)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, output
    assert "terminate called" not in output and "bag closed" in output, output
    assert (bag / "metadata.yaml").is_file()
