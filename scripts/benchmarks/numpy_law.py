"""A law as a user writes it, in plain numpy over N rows (module:Class for benchmarks/laws.py):
quarter Skyhook (eq. 8) with gains of its own and the currents from its own numpy inverse of
eq. 6 (eq. 7, semi-active limit), i.e. none of the package's compiled kernels."""
import numpy as np

from mr_halfcar_ros.control.interface import Controller, LawParam


class NumpySkyhook(Controller):
    name = "numpy_skyhook"
    output = "current"
    parameters = (LawParam("g_f", float, 1800.0, "front gain, N s/m", lo=0.0, hi=1e5),
                  LawParam("g_r", float, 1400.0, "rear gain, N s/m", lo=0.0, hi=1e5))

    def currents(self, est):
        th = self.mp.tanh
        out = np.empty((self.n, 2))
        for j, (g, v_s, z, v) in enumerate(((self.p["g_f"], est.v_sf, est.z_mr_f, est.v_mr_f),
                                            (self.p["g_r"], est.v_sr, est.z_mr_r, est.v_mr_r))):
            F = -g * v_s
            t = np.tanh(th.beta * v + th.gamma * np.sign(z))
            small = np.abs(t) < 1e-9
            root = (-F - th.c * v - th.k * z) / np.where(small, 1.0, t) - th.alpha0
            root = np.where(small, 0.0, np.maximum(root, 0.0))
            out[:, j] = np.minimum((root / th.alpha1) ** 2, self.i_max)
        return out
