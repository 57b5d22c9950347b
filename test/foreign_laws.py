"""Laws from "a file of one's own" (module:Class), for the controller node's tests: one that
raises while FAIL is set, one slower than the control period, one that is not a controller."""
import time

import numpy as np

from mr_halfcar_ros.control.interface import Controller, LawParam

FAIL = {"on": False}


class Flaky(Controller):
    """Quarter Skyhook with a gain of its own; raises while FAIL["on"]."""
    name = "flaky"
    parameters = (LawParam("gain", float, 1500.0, "Skyhook gain, N s/m", lo=0.0, hi=1e4),)

    def desired_forces(self, est):
        if FAIL["on"]:
            raise RuntimeError("flaky law: simulated failure")
        return -self.p["gain"] * est.v_sf, -self.p["gain"] * est.v_sr


class Slow(Controller):
    """A constant current, computed in longer than the 2 ms control period."""
    name = "slow"
    output = "current"

    def currents(self, est):
        end = time.perf_counter() + 0.003       # the law's own work, not a test's wait
        while time.perf_counter() < end:
            pass
        return np.full((self.n, 2), 0.3)


class NotALaw:
    pass
