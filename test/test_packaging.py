"""The ament_python layout is right: `colcon build` installs what `ros2 run` needs.

colcon comes from a cached venv (scripts/colcon_env) but runs under THIS venv's python, so the
installed executables' shebang is a python that has rclpy. Takes a few seconds (first run also
creates the colcon venv, ~10 s).
"""
import configparser
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = 'mr_halfcar_ros'
NODE_EXES = {
    'plant': 'mr_halfcar_ros.nodes.plant_node:main',
    'controller': 'mr_halfcar_ros.nodes.controller_node:main',
    'recorder': 'mr_halfcar_ros.nodes.recorder_node:main',
}
IGNORE = shutil.ignore_patterns(
    '.git', '.venv', 'build', 'install', 'log', 'results', '__pycache__', '*.egg-info',
    '.pytest_cache')


def _colcon_build(ws, *args):
    env = dict(os.environ)
    for var in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        env.pop(var, None)
    env['COLCON_HOME'] = str(ws / 'colcon_home')  # ignore the user's colcon defaults
    env['MR_HALFCAR_VENV'] = sys.prefix           # colcon runs under this venv's python
    cmd = [str(ROOT / 'scripts' / 'colcon_env'), 'build', '--base-paths', 'src', *args]
    proc = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f'{cmd} failed:\n{proc.stdout}\n{proc.stderr}'
    return proc


def _entry_points(ws):
    """console_scripts from the egg-info colcon produced (install/ or, symlinked, build/)."""
    found = {}
    for ep_file in sorted(ws.glob('*/**/entry_points.txt')):
        cp = configparser.ConfigParser()
        cp.optionxform = str
        cp.read(ep_file)
        if cp.has_section('console_scripts'):
            found.update(cp['console_scripts'])
    return found


@pytest.mark.parametrize('mode', ['copy', 'symlink'])
def test_colcon_build_ament_layout(tmp_path, mode):
    ws = tmp_path / 'ws'
    shutil.copytree(ROOT, ws / 'src' / PKG, ignore=IGNORE)
    _colcon_build(ws, *(['--symlink-install'] if mode == 'symlink' else []))

    prefix = ws / 'install' / PKG
    lib = prefix / 'lib' / PKG
    for exe in NODE_EXES:
        assert (lib / exe).is_file(), f'missing {lib / exe}'
        assert os.access(lib / exe, os.X_OK), f'{lib / exe} not executable'
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG
    assert marker.exists(), f'missing ament index marker {marker}'
    assert (prefix / 'share' / PKG / 'package.xml').exists()
    cfg_dir = prefix / 'share' / PKG / 'msg_configs'
    assert cfg_dir.is_dir(), f'missing {cfg_dir}'
    for src_cfg in (ROOT / 'msg_configs').glob('*.yaml'):
        assert (cfg_dir / src_cfg.name).exists(), f'{src_cfg.name} not installed'

    # The shebang is this venv's python (it has rclpy), so the executable can start a node.
    plant = (lib / 'plant').read_text()
    shebang = plant.splitlines()[0]
    assert shebang.startswith('#!')
    assert Path(shebang[2:].split()[0]).parent.parent.resolve() == Path(sys.prefix).resolve()

    # setuptools writes either a direct import or an EASY-INSTALL-ENTRY-SCRIPT that looks the
    # entry point up by name in the installed egg-info: check that it resolves to the node.
    eps = _entry_points(ws)
    for exe, target in NODE_EXES.items():
        assert eps.get(exe) == target, f'{exe}: entry point {eps.get(exe)!r} != {target!r}'
    assert ('mr_halfcar_ros.nodes.plant_node' in plant
            or "'console_scripts', 'plant'" in plant), plant


def test_installed_controller_executable_starts_a_node(tmp_path):
    """The colcon-installed `controller` (what `ros2 run mr_halfcar_ros controller` runs) starts
    a node from the INSTALLED package and config (not this source tree) and stops on SIGINT."""
    import signal
    import time

    ws = tmp_path / 'ws'
    shutil.copytree(ROOT, ws / 'src' / PKG, ignore=IGNORE)
    _colcon_build(ws)
    exe = ws / 'install' / PKG / 'lib' / PKG / 'controller'
    env = {k: v for k, v in os.environ.items() if k != 'MR_HALFCAR_CONFIG_DIR'}
    where = subprocess.run(
        ['bash', '-c', f'source {ws}/install/setup.bash && {sys.executable} -c '
         '"import mr_halfcar_ros, mr_halfcar_ros.config as c; print(mr_halfcar_ros.__file__); '
         'print(c.config_dir())"'],
        env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert where.returncode == 0, where.stderr
    module_file, config_dir = where.stdout.split()
    assert Path(module_file).is_relative_to(ws / 'install'), module_file
    assert Path(config_dir) == ws / 'install' / PKG / 'share' / PKG / 'msg_configs'

    proc = subprocess.Popen(['bash', '-c', f'source {ws}/install/setup.bash && exec {exe} '
                             '--ros-args -p algorithm:=skyhook'], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines, end = [], time.monotonic() + 60
        while time.monotonic() < end:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if '[controller]' in line:       # the node's first log line: it is up
                break
        assert any('[controller]' in ln and 'skyhook' in ln for ln in lines), ''.join(lines)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
