"""Ctrl-C that Python swallows (offline/interrupts.py): a KeyboardInterrupt raised inside a weakref
callback or a destructor is printed and dropped, and a command then went on to write its results
and exit 0 (the stress check caught `mr-halfcar-analyze` so). The commands' runner keeps a flag,
and the results' commit points look at it. Each case runs in a child process with SIGINT at its
default, as a shell starts a command (pytest-xdist's workers ignore SIGINT)."""
import subprocess
import sys

from helpers import default_sigint

# a command body that is interrupted inside a weakref callback, then publishes its results
BODY = r"""
import os, signal, sys, weakref
from pathlib import Path
from mr_halfcar_ros.offline import interrupts
from mr_halfcar_ros.offline.cli import run_command
from mr_halfcar_ros.offline.results import publish_dir, write_text_file

out = Path(sys.argv[1])
how = sys.argv[2]

def body():
    class Thing:
        pass
    t = Thing()
    keep = weakref.ref(t, lambda ref: os.kill(os.getpid(), signal.SIGINT))
    del t                                   # the callback runs; its KeyboardInterrupt is dropped
    print("went on after the interrupt", flush=True)
    if how == "dir":
        publish_dir(out, lambda tmp: [write_text_file(tmp / "a.txt", "results\n")], ("*.txt",))
    elif how == "file":
        write_text_file(out, "results\n")
    return 0

status = run_command("prog", body)
restored = signal.getsignal(signal.SIGINT) is signal.default_int_handler
print(f"status {status}; handler restored {restored}")
sys.exit(status)
"""


def _run(tmp_path, out, how):
    return subprocess.run([sys.executable, "-c", BODY, str(out), how], capture_output=True,
                          text=True, timeout=120, preexec_fn=default_sigint, cwd=tmp_path)


def test_a_swallowed_ctrl_c_publishes_no_results_and_exits_130(tmp_path):
    for how, out in (("dir", tmp_path / "res"), ("file", tmp_path / "summary.txt")):
        r = _run(tmp_path, out, how)
        # the case this is about: Python dropped the interrupt and the body went on
        assert "Exception ignored" in r.stderr and "KeyboardInterrupt" in r.stderr, r.stderr
        assert "went on after the interrupt" in r.stdout, r.stdout
        assert r.returncode == 130, (r.stdout, r.stderr)
        assert "prog: interrupted" in r.stderr
        assert "handler restored True" in r.stdout
        assert not out.exists()
        assert [p.name for p in tmp_path.iterdir()] == [], list(tmp_path.iterdir())


def test_without_an_interrupt_the_results_are_published(tmp_path):
    body = BODY.replace("os.kill(os.getpid(), signal.SIGINT)", "None")
    r = subprocess.run([sys.executable, "-c", body, str(tmp_path / "res"), "dir"],
                       capture_output=True, text=True, timeout=120, preexec_fn=default_sigint)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "res" / "a.txt").read_text() == "results\n"
    assert "handler restored True" in r.stdout
