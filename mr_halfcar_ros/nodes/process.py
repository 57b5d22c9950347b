"""Process control of a node executable: flag-based SIGINT/SIGTERM handling, discovery kept on
this machine and quick (the package's Fast DDS profile), rclpy init and the spin loop of a
node's main() with its exit statuses."""
from __future__ import annotations

# a signal this soon after the first is the same stop: `ros2 launch` relays a terminal's Ctrl-C
# to each node after the terminal sent it to the whole process group
RELAY_S = 2.0


class StopFlag:
    """Set by SIGINT / SIGTERM (see install_stop_handlers)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.at = 0.0                          # time.monotonic() of the first signal
        self.previous: dict = {}

    def __bool__(self) -> bool:
        return self.signum is not None

    def restore(self, ending: bool = False) -> None:
        """Put the previous signal handlers back. `ending` (a node executable's main, about to
        exit): after a stop by signal, ignore SIGINT and SIGTERM instead, since a relayed signal
        while the process ends would raise KeyboardInterrupt inside a destructor that rclpy
        calls from C++ (an abort) or, once Python's finalization has reset a Python handler to
        the default, kill the process (exit -2). Not for a process that goes on (tests, an
        embedding program: it would no longer stop on Ctrl-C, nor would its children)."""
        import signal
        for s, h in self.previous.items():
            signal.signal(s, signal.SIG_IGN if ending and self.signum is not None else h)
        self.previous = {}


def install_stop_handlers(relay_s: float = RELAY_S) -> StopFlag:
    """SIGINT and SIGTERM only set a flag that the spin loop checks. Use with
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO): rclpy's own handler chains to
    Python's KeyboardInterrupt, which can be raised inside a callback that the EventsExecutor
    runs from C++ and then aborts the process (measured here) instead of closing a bag cleanly.
    A second signal within `relay_s` of the first is the same stop (a launch's relay of
    Ctrl-C: it came while the node was still spinning and aborted it, "terminate called after
    throwing an instance of 'pybind11::error_already_set'"); a later one interrupts for good,
    e.g. a bag's close that takes too long."""
    import signal
    import time

    flag = StopFlag()

    def handler(signum, frame):
        now = time.monotonic()
        if flag.signum is None:
            flag.signum, flag.at = signum, now
        elif now - flag.at >= relay_s:
            signal.signal(signum, signal.SIG_DFL)
            raise KeyboardInterrupt

    for s in (signal.SIGINT, signal.SIGTERM):
        flag.previous[s] = signal.signal(s, handler)
    return flag


def isolation_defaults(env=None, *, private_domain: bool = False) -> dict[str, str]:
    """Keep discovery on this machine unless the user chose otherwise:
    ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST (Jazzy's own default is SUBNET) and,
    with `private_domain` (a one-process graph that nothing else needs to find), ROS_DOMAIN_ID
    to one of 82..101 that no other run on this machine holds (nodes/domain.py); and Fast DDS's
    participants announce themselves every 0.5 s (discovery_profile_default). Values already
    set are kept. Returns the domain id and discovery range in effect.
    LOCALHOST alone does not isolate two graphs on one machine (docs/ros_platform.md): that is
    what the domain id is for."""
    import os
    env = os.environ if env is None else env
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if private_domain and not env.get("ROS_DOMAIN_ID"):
        from mr_halfcar_ros.nodes.domain import claim_domain
        env["ROS_DOMAIN_ID"] = str(claim_domain())      # one no other run here holds
    discovery_profile_default(env)
    return {k: env.get(k, "") for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}


# Fast DDS 2.x (Jazzy's 2.14) reads the profile file FASTRTPS_DEFAULT_PROFILES_FILE names, and
# then also DEFAULT_FASTRTPS_PROFILES.xml in the working directory if there is one (whose default
# participant profile, loaded last, wins); 3.x reads FASTDDS_DEFAULT_PROFILES_FILE instead
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
FAST_DDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


def discovery_profile_default(env=None) -> str | None:
    """Point Fast DDS at msg_configs/fastdds_discovery.xml (a participant announces itself every
    0.5 s instead of every 3 s, so a node that joins a running graph finds it within half a
    second; the file says why) unless a profile file is named already (one of PROFILE_VARS
    set: the user's choice, or an earlier call) or the RMW is not Fast DDS. Returns the file
    set, or None if nothing was set (also when the file is missing, e.g. an old
    MR_HALFCAR_CONFIG_DIR: Fast DDS would log an error at every start). Must run before the
    process's first DDS participant (rclpy.init)."""
    import os
    env = os.environ if env is None else env
    if env.get("RMW_IMPLEMENTATION", "") not in FAST_DDS_RMWS:
        return None
    if any(env.get(v) for v in PROFILE_VARS):
        return None
    from mr_halfcar_ros.config import config_path
    try:
        path = config_path("fastdds_discovery.xml")
    except FileNotFoundError:      # no msg_configs/: the node's own start says so, clearly
        return None
    if not path.is_file():
        return None
    env[PROFILE_VARS[0]] = str(path)
    return str(path)


def release_default_context(ctx) -> None:
    """End of a node main(): shut the default context down and drop it, so that another main()
    in the same process (tests, embedding) starts from a fresh one."""
    import rclpy.utilities
    if ctx.ok():
        ctx.shutdown()
    if rclpy.utilities.get_default_context() is ctx:
        rclpy.utilities.get_default_context(shutting_down=True)


def init_process(args) -> StopFlag:
    """rclpy.init for a node process (discovery on this machine unless the user set
    ROS_AUTOMATIC_DISCOVERY_RANGE), with flag-based SIGINT/SIGTERM handling."""
    isolation_defaults()
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return install_stop_handlers()


def usage(prog: str) -> str:
    """The `--help` text of a node executable."""
    return (f"usage: {prog} [--ros-args [-p NAME:=VALUE]... [--params-file FILE] "
            f"[-r __ns:=/NAMESPACE]]\n"
            f"Runs the {prog.removeprefix('mr-halfcar-')} node of mr_halfcar_ros until its work "
            f"is done or SIGINT/SIGTERM.\nIts parameters (names, ranges, descriptions): "
            f"`ros2 param describe` on the running node, or docs/ros_graph.md.")


def spin_while(ex, node, keep_going) -> None:
    """Spin executor `ex` while `keep_going()` (and the context is up) in the C++ loop of
    spin_until_future_complete, not one Python spin_once per event (a lockstep step is about 7
    events, each a Python round trip). That call does not return on its timeout while callbacks
    keep coming, so a 10 Hz wall-clock timer on `node` completes its future once keep_going()
    is false (as nodes/graph.py does); the timer is removed afterwards."""
    from rclpy.clock import Clock, ClockType
    from rclpy.task import Future
    done = Future()

    def watch() -> None:
        if not keep_going() and not done.done():
            done.set_result(True)
    timer = node.create_timer(0.1, watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
    try:
        while node.context.ok() and keep_going():
            ex.spin_until_future_complete(done, timeout_sec=0.1)
    finally:
        node.destroy_timer(timer)


def run_node(prog: str, argv, make_node, finished=lambda node: False, linger: float = 0.0,
             user_errors: tuple = (), destroy=None) -> int:
    """The body of a node executable's main(): init (flag-based SIGINT/SIGTERM), build the node,
    spin an EventsExecutor until a signal or `finished(node)`, spin `linger` s more (so the last
    messages reach late subscribers), destroy the node and release the context. Exit status 0;
    2 with one `prog: ...` line on stderr for a start-up error, a bad parameter or one of
    `user_errors`; `destroy(node)` (default node.destroy_node) may return a status of its own."""
    import gc
    import sys
    import time

    import rclpy
    import rclpy.exceptions
    import rclpy.executors
    args = sys.argv if argv is None else argv
    own = list(args[1:])
    if "--ros-args" in own:
        own = own[:own.index("--ros-args")]
    if "-h" in own or "--help" in own:          # usage only: no node, no run, no bag
        print(usage(prog))
        return 0
    try:
        stop = init_process(args)
    except Exception as exc:         # RCLError: e.g. a --params-file that is not valid YAML
        print(f"{prog}: cannot start: {exc}", file=sys.stderr)
        return 2
    ctx = rclpy.get_default_context()
    node = None
    rc = 0
    try:
        node = make_node()
        # everything built so far (modules, compiled kernels, the node) lives until exit: keep it
        # out of the cyclic collector's scans, whose full passes over it took whole plant periods
        gc.freeze()
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        spin_while(ex, node, lambda: not stop and not finished(node))
        end = time.monotonic() + linger
        while ctx.ok() and time.monotonic() < end and not stop:
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except (ValueError, rclpy.exceptions.ParameterException, *user_errors) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        rc = 2
    finally:
        if node is not None:
            rc = (destroy(node) if destroy else node.destroy_node()) or rc
        release_default_context(ctx)
        stop.restore(ending=True)
    return rc
