"""`--help` of a command loads none of the heavy libraries (issue 15: commands start fast): the
batch engine's compiled kernels (numba), scipy, matplotlib, rclpy, the bag readers, optuna and
dask are imported after the arguments are parsed. Each command's main() runs in a fresh
interpreter, which then lists what it imported. The node commands (plant, controller, recorder)
are not in the list: their --help is their own executables' business (nodes/process.py)."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NODES = {"mr-halfcar-plant", "mr-halfcar-controller", "mr-halfcar-recorder"}
HEAVY = ("numba", "scipy", "matplotlib", "rclpy", "rosbags", "mcap", "optuna", "dask",
         "distributed", "mr_halfcar_ros.accel.kernels")
COMMANDS = sorted((name, mod, fn) for name, mod, fn in re.findall(
    r"'(mr-halfcar-[\w-]+) = ([\w.]+):(\w+)'", (ROOT / "setup.py").read_text())
    if name not in NODES)
PROBE = """
import contextlib, io, json, sys
from {mod} import {fn}
out = io.StringIO()
with contextlib.redirect_stdout(out):
    rc = {fn}(["--help"])
print(json.dumps({{"rc": rc, "usage": out.getvalue().startswith("usage: {name}"),
                   "loaded": sorted(m for m in sys.modules
                                    if m.split(".")[0] in {heavy!r} or m in {heavy!r})}}))
"""


def test_every_offline_command_is_listed():
    assert {n for n, _, _ in COMMANDS} >= {"mr-halfcar-sweep", "mr-halfcar-run",
                                            "mr-halfcar-analyze", "mr-halfcar-reproduce",
                                            "mr-halfcar-tune", "mr-halfcar-montecarlo"}


@pytest.mark.parametrize(("name", "mod", "fn"), COMMANDS, ids=[c[0] for c in COMMANDS])
def test_help_imports_no_heavy_library(name, mod, fn):
    code = PROBE.format(mod=mod, fn=fn, name=name, heavy=HEAVY)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["rc"] == 0 and r["usage"]
    assert r["loaded"] == [], f"{name} --help imported {r['loaded']}"
