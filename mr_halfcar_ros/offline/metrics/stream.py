"""All of a run's ride metrics, streamed: fed one plant sample (the truth of N scenarios) at a
time, holding only running sums, filter states and a block of a few hundred samples, never a
whole run.

Per scenario (units in METRIC_UNITS):
- ISO 2631-1 (iso2631.py): Wk-weighted RMS and VDV of the vertical body acceleration at the CG
  (a_s) and above each axle (eq. 2: a_s - L_f eps_s front, a_s + L_r eps_s rear, pitch positive
  nose-down), We-weighted RMS and VDV of the pitch acceleration eps_s; at each of the three
  points the point vibration total value a_v = sqrt(a_wz^2 + (k_ry a_w,pitch)^2) of ISO 2631-1
  8.2 (comfort, seated: k_z = 1 on the seat surface's vertical axis, k_ry = 0.4 m/rad on its
  pitch axis; the half car has no fore-aft, lateral, roll or yaw motion, so those axes are
  zero), and the Annex C comfort reaction of the worst point's a_v (docs/roads.md says why);
- road holding (road_holding.py): RMS(F_dyn) / F_stat per axle and the fraction of samples in
  lift-off (F_dyn < -F_stat);
- working space (working_space.py): RMS and peak |z_mr| per damper and the fraction of samples
  beyond the damper travel;
- the PSD of the unweighted CG acceleration (non-overlapping Hann segments of `psd_segment`
  samples, one-sided, (m/s^2)^2/Hz), for the plots.
"""
from __future__ import annotations

import numpy as np

from mr_halfcar_ros.offline.metrics.iso2631 import WE, WK, WeightedRms, comfort_reaction
from mr_halfcar_ros.offline.metrics.road_holding import dynamic_tyre_loads, static_tyre_loads
from mr_halfcar_ros.params import VehicleParams
from mr_halfcar_ros.signals import GroundTruth

METRIC_UNITS = {
    "aw_cg": "m/s^2", "aw_front": "m/s^2", "aw_rear": "m/s^2", "aw_pitch": "rad/s^2",
    "vdv_cg": "m/s^1.75", "vdv_front": "m/s^1.75", "vdv_rear": "m/s^1.75",
    "vdv_pitch": "rad/s^1.75",
    "av_cg": "m/s^2", "av_front": "m/s^2", "av_rear": "m/s^2",
    "tyre_load_f": "1 (RMS F_dyn / F_stat)", "tyre_load_r": "1 (RMS F_dyn / F_stat)",
    "lift_off_f": "1 (fraction of samples)", "lift_off_r": "1 (fraction of samples)",
    "stroke_rms_f": "m", "stroke_rms_r": "m", "stroke_peak_f": "m", "stroke_peak_r": "m",
    "beyond_travel_f": "1 (fraction of samples)", "beyond_travel_r": "1 (fraction of samples)",
}
METRICS = tuple(METRIC_UNITS)
K_PITCH = 0.4          # m/rad: ISO 2631-1 8.2.2, comfort, seat surface, rotation about y
_COLUMNS = ("a_s", "eps_s", "z_s", "phi_s", "z_mr_f", "z_mr_r", "v_uf", "v_ur", "z_rf", "v_rf",
            "z_rr", "v_rr")
_INDEX = {name: GroundTruth.names().index(name) for name in _COLUMNS}


class RunMetrics:
    """Streamed metrics of N scenarios sampled at fs (Hz); `add(truth)` once per sample with the
    (N, 24) truth matrix, `results()` at the end."""

    def __init__(self, v: VehicleParams, n: int, fs: float, travel: float, block: int = 250,
                 psd_segment: int = 2048) -> None:
        self.v, self.n, self.fs, self.travel = v, n, fs, travel
        self.block = block
        self.vertical = WeightedRms(WK, fs, (3, n))
        self.pitch = WeightedRms(WE, fs, (n,))
        self.buf = np.empty((block, 4, n))              # a_cg, a_front, a_rear, eps
        self.fill = 0
        self.f_stat = static_tyre_loads(v)
        self.k = 0
        self.tyre2 = np.zeros((2, n))
        self.lift = np.zeros((2, n))
        self.stroke2 = np.zeros((2, n))
        self.peak = np.zeros((2, n))
        self.beyond = np.zeros((2, n))
        self.seg = psd_segment
        self.window = np.hanning(psd_segment)
        self.psd_buf = np.empty((psd_segment, n))
        self.psd_fill = 0
        self.psd_sum = np.zeros((psd_segment // 2 + 1, n))
        self.psd_count = 0

    def add(self, truth: np.ndarray) -> None:
        c = {name: truth[:, j] for name, j in _INDEX.items()}
        v = self.v
        a_s, eps = c["a_s"], c["eps_s"]
        row = self.buf[self.fill]
        row[0], row[1], row[2], row[3] = a_s, a_s - v.L_f * eps, a_s + v.L_r * eps, eps
        self.fill += 1
        if self.fill == self.block:
            self._flush()
        f_dyn = dynamic_tyre_loads(v, c["z_s"], c["phi_s"], c["z_mr_f"], c["z_mr_r"], c["v_uf"],
                                   c["v_ur"], c["z_rf"], c["v_rf"], c["z_rr"], c["v_rr"])
        for i in (0, 1):
            self.tyre2[i] += f_dyn[i] * f_dyn[i]
            self.lift[i] += f_dyn[i] < -self.f_stat[i]
        for i, z in enumerate((c["z_mr_f"], c["z_mr_r"])):
            mag = np.abs(z)
            self.stroke2[i] += z * z
            np.maximum(self.peak[i], mag, out=self.peak[i])
            self.beyond[i] += mag > self.travel
        self.psd_buf[self.psd_fill] = a_s
        self.psd_fill += 1
        if self.psd_fill == self.seg:
            spec = np.fft.rfft(self.psd_buf * self.window[:, None], axis=0)
            self.psd_sum += spec.real ** 2 + spec.imag ** 2
            self.psd_count += 1
            self.psd_fill = 0
        self.k += 1

    def _flush(self) -> None:
        if self.fill:
            self.vertical.add(self.buf[:self.fill, :3])
            self.pitch.add(self.buf[:self.fill, 3])
            self.fill = 0

    def results(self) -> dict[str, np.ndarray]:
        """Every metric of METRICS, (N,) each, over the samples added so far."""
        self._flush()
        k = max(self.k, 1)
        aw, vdv = self.vertical.rms, self.vertical.vdv
        out = {"aw_cg": aw[0], "aw_front": aw[1], "aw_rear": aw[2], "aw_pitch": self.pitch.rms,
               "vdv_cg": vdv[0], "vdv_front": vdv[1], "vdv_rear": vdv[2],
               "vdv_pitch": self.pitch.vdv}
        for point in ("cg", "front", "rear"):
            out[f"av_{point}"] = np.sqrt(out[f"aw_{point}"] ** 2 +
                                         (K_PITCH * out["aw_pitch"]) ** 2)
        for i, axle in enumerate("fr"):
            out[f"tyre_load_{axle}"] = np.sqrt(self.tyre2[i] / k) / self.f_stat[i]
            out[f"lift_off_{axle}"] = self.lift[i] / k
            out[f"stroke_rms_{axle}"] = np.sqrt(self.stroke2[i] / k)
            out[f"stroke_peak_{axle}"] = self.peak[i].copy()
            out[f"beyond_travel_{axle}"] = self.beyond[i] / k
        return out

    def comfort(self) -> list[str]:
        """The Annex C reaction of each scenario's worst point (comfort_of)."""
        return [comfort_reaction(float(a)) for a in worst_point(self.results())]

    def psd(self) -> tuple[np.ndarray, np.ndarray]:
        """(frequencies, Hz; PSD of a_s per scenario, (n_freq, N)); zeros before one segment."""
        f = np.fft.rfftfreq(self.seg, 1.0 / self.fs)
        scale = 2.0 / (self.fs * np.sum(self.window ** 2) * max(self.psd_count, 1))
        return f, self.psd_sum * scale


def worst_point(values: dict) -> np.ndarray:
    """The largest point vibration total value a_v of CG, front and rear, per scenario: the
    value the Annex C comfort reaction is read from (the seats of a car lie between and near
    the axles; the worst of the three bounds every seat on the body's centre line)."""
    return np.maximum(np.maximum(values["av_cg"], values["av_front"]), values["av_rear"])
