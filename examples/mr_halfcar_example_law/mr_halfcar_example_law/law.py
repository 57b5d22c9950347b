"""Skyhook with a dead band, a law written in plain numpy on the public interface.

    F_alg = -g (v_s - b sign(v_s))   where |v_s| > b,   else 0          (per damper)

v_s the body point above the damper (v_sf, v_sr), g the gain and b the dead band. With b = 0 it
is quarter Skyhook (eq. 8 of the paper) with g_f = g_r = g; inside the band the damper is left at
0 A, so small body motions (sensor noise) do not switch it.
"""
from __future__ import annotations

import numpy as np

from mr_halfcar_ros.control.interface import Controller, LawParam


class DeadbandSkyhook(Controller):
    name = "deadband_skyhook"
    output = "force"                      # desired forces; the package turns them into currents
    parameters = (
        LawParam("gain", float, 1600.0, "Skyhook gain g, N s/m", lo=0.0, hi=1e5),
        LawParam("band", float, 0.01, "dead band b on the body velocity, m/s", lo=0.0, hi=1.0),
    )

    def desired_forces(self, est):
        g, b = self.p["gain"], self.p["band"]
        out = []
        for v in (est.v_sf, est.v_sr):
            shrunk = np.sign(v) * np.maximum(np.abs(v) - b, 0.0)
            out.append(-g * shrunk)
        return out[0], out[1]
