"""The controller's sensor watchdog as a plain state machine (no rclpy): when is the controller
blind, and when does it see again.

- It arms at the first complete sample: before any data could arrive there is no fault (the
  controller reports WARN "no sensor data yet" on /diagnostics and commands nothing).
- Real time (wall clock): blind when no sample came for `sensor_timeout` s.
- Simulated time (`use_sim_time`): blind when the sim clock has run `sensor_timeout` s past the
  last sample, or when the sim clock has not moved for `clock_timeout` s of wall time while
  samples keep coming (one within the last half of it): no /clock, e.g. a real-time plant,
  which publishes none, with a controller on sim time. A check that itself came late (the
  process stalled) does not count as the clock standing still. Neither clock nor samples
  moving while the plant's publishers are still matched (`sources`) is a paused simulation,
  not a fault (`paused`): a lockstep plant waiting, e.g. for a recorder in another process;
  its time does not pass. With no publisher left (the plant has gone) it is the no /clock
  fault, as is a still clock after that fault began, whether or not samples still come.
- Blind for lack of samples ends with the next sample; blind for lack of /clock when the clock
  moves again.
"""
from __future__ import annotations

from collections.abc import Callable

NO_DATA = "no sensor data"
NO_CLOCK = "no /clock"


class SensorWatchdog:
    def __init__(self, sensor_timeout_ns: int, clock_timeout_ns: int, use_sim_time: bool) -> None:
        self.sensor_timeout_ns = int(sensor_timeout_ns)
        self.clock_timeout_ns = int(clock_timeout_ns)
        self.sim = bool(use_sim_time)
        self.armed = False
        self.reason: str | None = None         # why blind (NO_DATA / NO_CLOCK), None: seeing
        self.last_wall = 0                     # wall time of the last sample
        self.last_stamp = 0                    # its stamp
        self._clock: int | None = None         # sim time at the last check
        self._clock_moved = 0                  # wall time it was last seen to move
        self._last_check: int | None = None

    @property
    def blind(self) -> bool:
        return self.reason is not None

    def paused(self, wall: int) -> bool:
        """Sim time, seeing: neither the clock (as of the last check) nor a sample has moved
        for `clock_timeout` of wall time up to `wall` (the plant's publishers still there: the
        last check found them, else it would be blind)."""
        return (self.sim and self.armed and self.reason is None
                and wall - self._clock_moved > self.clock_timeout_ns
                and wall - self.last_wall > self.clock_timeout_ns)

    def sample(self, stamp: int, wall: int) -> bool:
        """A complete sample; True if it ends a blind spell (no data)."""
        if not self.armed:
            self.armed = True
            self._clock_moved = wall
        self.last_wall, self.last_stamp = wall, stamp
        if self.reason == NO_DATA:
            self.reason = None
            return True
        return False

    def check(self, wall: int, sim_now: int | None = None,
              sources: Callable[[], bool] = lambda: True) -> tuple[str | None, str | None]:
        """A periodic check at `wall` (and the sim time `sim_now`; `sources()`: a publisher of
        the inputs is still matched, asked only while the clock stands still); returns (became
        blind for reason, or None; ended a blind spell of reason, or None)."""
        stalled = (self._last_check is not None
                   and wall - self._last_check > self.clock_timeout_ns // 2)
        self._last_check = wall
        if self.sim and sim_now is not None:
            if sim_now != self._clock or stalled:
                self._clock, self._clock_moved = sim_now, wall
        if not self.armed:
            return None, None
        reason = None
        if not self.sim:
            if wall - self.last_wall > self.sensor_timeout_ns:
                reason = NO_DATA
        elif wall - self._clock_moved > self.clock_timeout_ns and (
                self.reason == NO_CLOCK
                or wall - self.last_wall <= self.clock_timeout_ns // 2 or not sources()):
            reason = NO_CLOCK
        elif sim_now is not None and sim_now - self.last_stamp > self.sensor_timeout_ns:
            reason = NO_DATA
        if reason == self.reason:
            return None, None
        old, self.reason = self.reason, reason
        if old is None:
            return reason, None                 # became blind
        if reason is None:
            return None, old                    # sees again
        return None, None                       # still blind, for the other reason now
