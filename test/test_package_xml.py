"""Issue 14, finding 9: package.xml declares every dependency the package imports, by its rosdep
key, and names the pip-only ones (no rosdep key) in a comment; the launch files' packages too."""
import ast
import sys
import xml.etree.ElementTree as ET

from helpers import ROOT

# import name -> rosdep key (ROS packages: their own name)
ROSDEP = {"numpy": "python3-numpy", "scipy": "python3-scipy", "numba": "python3-numba",
          "yaml": "python3-yaml", "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
          "sqlalchemy": "python3-sqlalchemy"}
PIP_ONLY = ("rosbags", "mcap", "optuna", "dask", "distributed")
TYPING_ONLY = ("_typeshed",)
OPTIONAL = ("pyarrow",)        # Parquet output of mr-halfcar-montecarlo, when asked for


def _imports(paths):
    mods = set()
    for f in paths:
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, ast.Import):
                mods |= {a.name.split(".")[0] for a in n.names}
            elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
                mods.add(n.module.split(".")[0])
    return {m for m in mods if m not in sys.stdlib_module_names and m != "mr_halfcar_ros"}


def test_every_import_is_declared_with_its_rosdep_key():
    text = (ROOT / "package.xml").read_text()
    root = ET.fromstring(text)
    declared = {e.text for e in root if e.tag in ("exec_depend", "depend")}
    mods = _imports([*(ROOT / "mr_halfcar_ros").rglob("*.py"), *(ROOT / "launch").glob("*.py")])
    missing = sorted(ROSDEP.get(m, m) for m in mods - set(PIP_ONLY) - set(TYPING_ONLY)
                     - set(OPTIONAL)
                     if ROSDEP.get(m, m) not in declared)
    assert not missing, f"imported but not declared in package.xml: {missing}"
    for m in PIP_ONLY:
        assert m in mods
        assert f"{m}==" in text, f"{m}: pip-only, its pinned install must be named"
    assert {"launch", "launch_ros"} <= declared
    for m in OPTIONAL:
        assert m in text, f"{m}: optional, package.xml must say so"
