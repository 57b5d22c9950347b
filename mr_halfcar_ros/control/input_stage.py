"""The controller's input stage for sensor streams without exact stamps (docs/streams.md): five
topics at their own rates, clocks, delays and losses into the velocity estimator and the law.

Choice: resampling on the controller's own clock, not grouping by stamp. Each topic's newest
accepted sample is held (zero-order hold) as it arrives; at every estimator instant (the plant
period dt = 1 ms of the controller's clock, `tick`) the estimator eats one row made of each
channel's newest value, and at every control instant (each control_every-th tick, 500 Hz) the
law runs on the newest estimate. Why: the estimator is a discrete-time design (leaky integrator
and alpha-beta observer with poles at exp(-2 pi f dt), control/estimator.py) that needs a
uniform step; grouping by stamp within a tolerance would feed it irregular steps, and wait for
groups that a lost message never completes. The stamps still matter: each topic's stamps are
checked (control/stamps.py: backwards or jumping samples rejected and counted) so the held
value is always the newest sample *by its own stamp*; staleness is measured on the controller's
clock from the arrival, so a sensor clock offset does not make a sensor look dead. With the ideal
stream every topic delivers sample k just before tick k, the row is the plant's reading of sample
k, and the numbers are today's bit for bit (test/test_input_stage.py).

Per-sensor health, per scenario: a value that fails the limits of safety.readings_plausible is
counted and not held (the channel keeps its last good value, as if the sample were lost); a
channel is healthy while its last good value arrived at most sensor_timeout ago; a topic is
stale when no message of it arrived for sensor_timeout (or none ever came), implausible when
its messages come but a channel's values are not plausible. Degraded modes (`mode`), from the
healthy channels, one per damper side (both may be degraded, e.g. 'no_stroke_f+no_stroke_r'):
- `full`: every channel healthy;
- `no_stroke_f` / `no_stroke_r`: that stroke missing, its axle accelerometer healthy: the
  damper velocity comes from the body and axle accelerometers alone (the stroke observer runs on
  its own prediction, innovation zero, and both its states leak with the integrator's pole
  exp(-2 pi f_hp dt), as the body velocity does, so it cannot drift away);
- `no_axle_f` / `no_axle_r`: that axle accelerometer missing, the stroke healthy: the observer
  runs on the stroke alone (relative acceleration taken as zero);
- `failsafe`: a body accelerometer or the gyro missing, or both the stroke and the axle
  accelerometer of one damper: no usable velocity; both dampers get cp.failsafe_current and the
  estimator holds its state; when the channels return it restarts from rest.
Recovery is automatic: a channel that is fresh and plausible again is used at the next tick.
"""
from __future__ import annotations

import numpy as np

from mr_halfcar_ros.control.estimator import estimates_of
from mr_halfcar_ros.control.runtime import ControllerRuntime
from mr_halfcar_ros.control.stamps import StampGate
from mr_halfcar_ros.model.streams import STREAM_CHANNELS, StreamMessage
from mr_halfcar_ros.params import STREAM_NAMES, ModelParams

DEGRADED = ("no_stroke_f", "no_stroke_r", "no_axle_f", "no_axle_r", "failsafe")
STREAM_OF_CHANNEL = np.array([next(i for i, n in enumerate(STREAM_NAMES)
                                   if c in STREAM_CHANNELS[n]) for c in range(7)])
_REST = np.array([1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0])     # times g for the accelerometers


def channels_plausible(values: np.ndarray, a_max: float, w_max: float, z_max: float,
                       channels: list[int] | None = None) -> np.ndarray:
    """(N, c) bool: each value (SensorReadings order, or the given channels) within the limit of
    safety.readings_plausible (NaN, inf: False)."""
    lim = np.array([a_max, a_max, w_max, a_max, a_max, z_max, z_max])
    if channels is not None:
        lim = lim[channels]
    with np.errstate(invalid="ignore"):
        return np.abs(values) <= lim


class InputStage:
    """Sensor streams -> ControllerRuntime (module doc). `receive` each delivered message (any
    order between topics), then `tick(k, now_ns)` once per plant period of the controller's
    clock; returns currents (N, 2) at control instants (k % control_every == 0), else None."""

    def __init__(self, runtime: ControllerRuntime, mp: ModelParams) -> None:
        self.rt, self.mp, self.n = runtime, mp, runtime.n
        self.ce = mp.timing.control_every
        self.rest_row = _REST * mp.vehicle.g
        self.gates = [StampGate(self.n, int(round(runtime.cp.max_stamp_jump * 1e9)))
                      for _ in STREAM_NAMES]
        self.received = np.zeros(len(STREAM_NAMES), dtype=np.int64)
        self.implausible = np.zeros(7, dtype=np.int64)     # implausible values per channel
        self.failsafe_commands = 0
        self.reset()

    def reset(self) -> None:
        """A new segment: nothing held, every topic's clock forgotten, estimator and law from
        rest (the runtime's reset)."""
        n = self.n
        self.rt.reset()
        self.held = np.tile(self.rest_row, (n, 1))
        self.arrived = np.zeros((n, len(STREAM_NAMES)), dtype=np.int64)
        self.seen = np.zeros((n, len(STREAM_NAMES)), dtype=bool)
        self.good_at = np.zeros((n, 7), dtype=np.int64)       # last plausible value, per channel
        self.good_seen = np.zeros((n, 7), dtype=bool)
        self.was_failsafe = np.ones(n, dtype=bool)
        self.degraded = np.zeros((n, 5), dtype=bool)      # DEGRADED order
        self.degraded[:, 4] = True
        self.health = np.zeros((n, 7), dtype=bool)
        self.fresh = np.zeros((n, len(STREAM_NAMES)), dtype=bool)
        for g in self.gates:
            g.reset()

    @property
    def stamp_rejects(self) -> dict[str, tuple[int, int]]:
        """Per topic: (samples rejected as backwards, as jumps)."""
        return {n: (g.backwards, g.jumps) for n, g in zip(STREAM_NAMES, self.gates)}

    def receive(self, msg: StreamMessage, now_ns: int) -> None:
        """One topic's message (per scenario, where delivered) arrives at now_ns."""
        ok = self.gates[msg.stream].check(msg.stamps, msg.delivered)
        if not ok.any():
            return
        ch = list(STREAM_CHANNELS[STREAM_NAMES[msg.stream]])
        C = self.rt.estimator.C
        good = ok[:, None] & channels_plausible(msg.values, C.a_max, C.w_max, C.z_max, ch)
        if good.all():
            self.held[:, ch] = msg.values
            self.good_at[:, ch] = now_ns
        else:                  # an implausible value is not held: the last good one stays
            self.implausible[ch] += (ok[:, None] & ~good).sum(axis=0)
            self.held[:, ch] = np.where(good, msg.values, self.held[:, ch])
            self.good_at[:, ch] = np.where(good, now_ns, self.good_at[:, ch])
        self.good_seen[:, ch] |= good
        self.arrived[ok, msg.stream] = now_ns
        self.seen[ok, msg.stream] = True
        self.received[msg.stream] += int(ok.sum())

    def tick(self, k: int, now_ns: int) -> np.ndarray | None:
        rt, cp = self.rt, self.rt.cp
        timeout = int(round(cp.sensor_timeout * 1e9))
        self.fresh = self.seen & (now_ns - self.arrived <= timeout)
        ok = self.health = self.good_seen & (now_ns - self.good_at <= timeout)
        row = self.held
        if ok.all():
            failsafe = np.zeros(self.n, dtype=bool)
            self.degraded[:] = False
            no_stroke = None
        else:
            row = self.held.copy()
            body = ok[:, 0] & ok[:, 1] & ok[:, 2]
            failsafe = ~body | (~ok[:, 5] & ~ok[:, 3]) | (~ok[:, 6] & ~ok[:, 4])
            no_axle = ~ok[:, 3:5] & ~failsafe[:, None]
            no_stroke = ~ok[:, 5:7] & ~failsafe[:, None]
            row[:, 3:5] = np.where(no_axle, row[:, 0:2], row[:, 3:5])
            if no_stroke.any():
                row[:, 5:7] = np.where(no_stroke, self._stroke_prediction(row), row[:, 5:7])
            row[failsafe] = self.rest_row
            self.degraded = np.concatenate([no_stroke, no_axle, failsafe[:, None]], axis=1)
        back = self.was_failsafe & ~failsafe
        if back.any():                           # channels back: restart from their samples
            rt.estimator.reset(back)
        self.was_failsafe = failsafe
        if failsafe.any():
            saved = rt.estimator.state.copy(), rt.estimator.est.copy()
        rt.update_estimates(row)
        if failsafe.any():
            rt.estimator.state[failsafe] = saved[0][failsafe]
            rt.estimator.est[failsafe] = saved[1][failsafe]
        if no_stroke is not None and no_stroke.any():
            self._leak(no_stroke)
        if k % self.ce:
            return None
        out = rt.command(rt.estimator.estimates)
        if failsafe.any():
            out = np.where(failsafe[:, None], cp.failsafe_current, out)
            self.failsafe_commands += int(failsafe.sum())
        return out

    def _stroke_prediction(self, row: np.ndarray) -> np.ndarray:
        """(N, 2) the stroke observers' predictions for this tick (estimator.estimator_update's
        z_pred): fed as the measurement, the innovation is zero."""
        C, e = self.rt.estimator.C, self.rt.estimator.state
        dt = C.dt
        started = e[:, 11] != 0.0
        a_rel = np.stack([(row[:, 0] - row[:, 3]) * C.sin_f, (row[:, 1] - row[:, 4]) * C.sin_r],
                         axis=1)
        a0 = np.where(started[:, None], e[:, 7:9], a_rel)
        z = e[:, 3:5] + dt * e[:, 5:7] + (dt * dt / 6.0) * (2.0 * a0 + a_rel)
        return np.where(started[:, None], z, 0.0)

    def _leak(self, no_stroke: np.ndarray) -> None:
        est = self.rt.estimator
        leak = est.C.leak
        for j in range(2):
            m = no_stroke[:, j]
            if m.any():
                est.state[m, 3 + j] *= leak
                est.state[m, 5 + j] *= leak
        estimates_of(est.state.T, est.C, est.est.T)

    def mode(self, j: int = 0) -> str:
        """Scenario j's mode: 'full', 'failsafe', or its degraded sides joined by '+'."""
        d = self.degraded[j]
        if d[4]:
            return "failsafe"
        return "+".join(m for m, on in zip(DEGRADED, d) if on) or "full"

    def sensor_report(self, j: int = 0) -> dict[str, str]:
        """Scenario j: each topic's state ('ok', 'stale', 'never', 'implausible <channel>')."""
        from mr_halfcar_ros.signals import SensorReadings
        names = SensorReadings.names()
        out = {}
        for s, topic in enumerate(STREAM_NAMES):
            if not self.seen[j, s]:
                out[topic] = "never"
            elif not self.fresh[j, s]:
                out[topic] = "stale"
            else:
                bad = [names[c] for c in STREAM_CHANNELS[topic] if not self.health[j, c]]
                out[topic] = "implausible " + ", ".join(bad) if bad else "ok"
        return out
