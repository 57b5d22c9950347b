"""Result tables: transmissibility curves (eq. 20-23) and quality indices (eq. 24-27) as CSV.

Pure Python + numpy, independent of the batch engine, so the sweep command and the bag-analysis
command write exactly the same files.

Files
-----
``transmissibility.csv``: ``controller,phase,frequency_hz,T_vs,T_ws,T_as,T_es``, one row per
(controller, phase, frequency); ``phase`` is ``in`` (heave) or ``anti`` (pitch).

``indices.csv``: ``controller,phase,J_vs,J_ws,J_as,J_es``, one row per (controller, phase); each
J divides a curve's integral by that of the passive 0 A reference curve *of the same phase*.

Controller labels
-----------------
A table row names its controller by :func:`controller_label`: the algorithm name
(``skyhook``, ``skyhook2d_heave``, ``skyhook2d_pitch``, ``mixed_fxlms``), except that a
``passive`` controller always carries its constant current, ``passive_<current>A``
(``passive_0A``, ``passive_0.5A``, ``passive_1.33A``). So the soft 0 A reference of eq. 24-27
is always ``passive_0A`` (:data:`REFERENCE_LABEL`) and can never be confused with a passive
run at another current.

Floats are written with ``repr`` so that reading a file back gives the same numbers bit for bit.
Writes are atomic: a temporary file in the target directory, then ``os.replace``.
"""
from __future__ import annotations

import csv
import fnmatch
import io
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mr_halfcar_ros.control.registry import passive_label
from mr_halfcar_ros.offline import interrupts
from mr_halfcar_ros.offline.evaluation import INDICES, PHASES, TRANSMISSIBILITIES, quality_index

PHASE_TITLES = {"in": "in phase (heave)", "anti": "antiphase (pitch)"}
T_NAMES = tuple(TRANSMISSIBILITIES)                    # T_vs, T_ws, T_as, T_es
J_NAMES = tuple(INDICES)                               # J_vs, J_ws, J_as, J_es
T_COLUMNS = ("controller", "phase", "frequency_hz") + T_NAMES
J_COLUMNS = ("controller", "phase") + J_NAMES
REFERENCE_LABEL = "passive_0A"


def controller_label(algorithm: str, passive_current: float = 0.0) -> str:
    """The name a table uses for a controller configuration (see the module docstring): the
    algorithm's registered name (control.registry), `passive` as `passive_<current>A`."""
    if algorithm == "passive":
        return passive_label(passive_current)
    return algorithm


@dataclass(frozen=True)
class TransmissibilityRow:
    """One row of transmissibility.csv: the four T of eq. 20-23 at one frequency."""
    controller: str
    phase: str
    frequency_hz: float
    T_vs: float
    T_ws: float
    T_as: float
    T_es: float

    def T(self, name: str) -> float:
        return float(getattr(self, name))


@dataclass(frozen=True)
class IndexRow:
    """One row of indices.csv: the four J of eq. 24-27 of a controller and phase."""
    controller: str
    phase: str
    J_vs: float
    J_ws: float
    J_as: float
    J_es: float

    def J(self, name: str) -> float:
        return float(getattr(self, name))


TransmissibilityTable = list[TransmissibilityRow]


def _check_phase(phase: str, where: str) -> None:
    if phase not in PHASES:
        raise ValueError(f"{where}: phase must be one of {', '.join(PHASES)}, not {phase!r}")


def _fmt(x: float) -> str:
    return repr(float(x))


def _writable_parent(path: Path) -> str | None:
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is not a directory"
    if not os.access(parent, os.W_OK):
        return f"{parent} is not writable"
    return None


def out_dir_problem(out: Path) -> str | None:
    """Why `out` cannot be an output directory (an existing file, or its nearest existing
    parent not writable), or None: the CLIs check it before any long work."""
    if out.exists() and not out.is_dir():
        return f"--out {out}: exists and is not a directory"
    if out.is_dir():
        return None if os.access(out, os.W_OK) else f"--out {out}: not writable"
    if problem := _writable_parent(out):
        return f"--out {out}: {problem}"
    return None


def file_problem(path: Path, option: str) -> str | None:
    """Why `path` cannot be an output file (a directory, unwritable), or None."""
    if path.is_dir():
        return f"{option} {path}: is a directory"
    if path.exists() and not os.access(path, os.W_OK):
        return f"{option} {path}: not writable"
    if problem := _writable_parent(path):
        return f"{option} {path}: {problem}"
    return None


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a new file gets from open(): 0o666 without the process's umask (mkstemp's
    files are 0o600 whatever the umask; results are meant to be read by others, like any
    file the user creates)."""
    return 0o666 & ~_umask()


def publish_dir(out: Path, write: Callable[[Path], list[Path]], own: Sequence[str]
                ) -> list[Path]:
    """Write a command's results into a temporary directory beside `out` (`write(tmp)` gives
    the files it wrote), then move them into `out` (a new `out`: the directory itself), so that
    a failure leaves nothing half written. Afterwards `out` holds only this run's results: a
    file of an earlier run matching the glob patterns `own` (what the command writes) that
    this run did not write is removed (an old transmissibility_anti.png next to in-phase-only
    results); other files are the user's and stay. The paths written."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())              # mkdtemp's 0700 -> what mkdir gives
        names = [f.name for f in write(tmp)]
        interrupts.check()                            # Ctrl-C, even a swallowed one: nothing
        if not out.exists():
            os.rename(tmp, out)
        else:
            stale = [p for p in out.iterdir() if p.name not in names and not p.is_dir()
                     and any(fnmatch.fnmatchcase(p.name, o) for o in own)]
            for name in names:
                os.replace(tmp / name, out / name)
            for p in stale:
                p.unlink(missing_ok=True)
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / n for n in names]


def write_text_file(path: str | Path, text: str) -> Path:
    """`text` into `path` atomically (a temporary file beside it, fsync, os.replace), with the
    mode open() would give it."""
    return _atomic_write_text(path, text)


def _atomic_write_text(path: str | Path, text: str) -> Path:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, file_mode())
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        interrupts.check()
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _csv_text(columns: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows(rows)
    return buf.getvalue()


def _read_rows(path: str | Path, columns: Sequence[str]) -> list[dict[str, str]]:
    path = Path(path)
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != tuple(columns):
            raise ValueError(f"{path}: expected columns {','.join(columns)}, "
                             f"got {','.join(reader.fieldnames or ())}")
        return list(reader)


def _float(value: str, where: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: not a number: {value!r}") from None
    return x


# --- transmissibility.csv -------------------------------------------------------------------

def write_transmissibility_csv(path: str | Path, rows: Iterable[TransmissibilityRow]) -> Path:
    """Write ``transmissibility.csv`` (columns :data:`T_COLUMNS`) atomically."""
    out = []
    for r in rows:
        _check_phase(r.phase, "transmissibility row")
        out.append([r.controller, r.phase, _fmt(r.frequency_hz)] + [_fmt(r.T(n)) for n in T_NAMES])
    return _atomic_write_text(path, _csv_text(T_COLUMNS, out))


def read_transmissibility_csv(path: str | Path) -> TransmissibilityTable:
    """Read a file written by :func:`write_transmissibility_csv`; checks the header and phases."""
    rows = []
    for i, d in enumerate(_read_rows(path, T_COLUMNS), start=2):
        where = f"{path}:{i}"
        _check_phase(d["phase"], where)
        rows.append(TransmissibilityRow(d["controller"], d["phase"],
                                        _float(d["frequency_hz"], where),
                                        *(_float(d[n], where) for n in T_NAMES)))
    return rows


def curve(table: Sequence[TransmissibilityRow], controller: str, phase: str
          ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(frequencies, {T name: values}) of one controller and phase, sorted by frequency."""
    sel = sorted((r for r in table if r.controller == controller and r.phase == phase),
                 key=lambda r: r.frequency_hz)
    f = np.array([r.frequency_hz for r in sel], dtype=float)
    return f, {n: np.array([r.T(n) for r in sel], dtype=float) for n in T_NAMES}


def _unique(items: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(items))


def controllers_of(table: Iterable[TransmissibilityRow | IndexRow]) -> list[str]:
    """Controller labels in order of first appearance."""
    return _unique(r.controller for r in table)


def phases_of(table: Iterable[TransmissibilityRow | IndexRow]) -> list[str]:
    """Phases present, in the canonical order in, anti."""
    present = {r.phase for r in table}
    return [p for p in PHASES if p in present]


# --- indices.csv ----------------------------------------------------------------------------

def compute_indices(table: Sequence[TransmissibilityRow], reference: str = REFERENCE_LABEL,
                    df: float = 0.1, f_lo: float = 1.0, f_hi: float = 10.0) -> list[IndexRow]:
    """J (eq. 24-27) of every (controller, phase) in `table` against the `reference` curve of the
    same phase, via :func:`evaluation.quality_index` (0.1 Hz grid, 1-10 Hz). The reference's own
    rows are included and are exactly 1.0. A controller must have been run at the reference's
    frequencies of that phase (the sweep and the bag analysis both guarantee that)."""
    rows = []
    for phase in phases_of(table):
        f0, T0 = curve(table, reference, phase)
        if f0.size == 0:
            raise ValueError(f"no reference {reference!r} rows for phase {phase!r}: "
                             f"the indices need the passive 0 A curve of each phase")
        for ctrl in controllers_of(table):
            f, T = curve(table, ctrl, phase)
            if f.size == 0:
                continue
            if f.shape != f0.shape or not np.allclose(f, f0, rtol=0.0, atol=1e-6):
                raise ValueError(f"{ctrl!r} ({phase}) was run at other frequencies than the "
                                 f"reference {reference!r}")
            rows.append(IndexRow(ctrl, phase, *(quality_index(f0, T[t], T0[t], df, f_lo, f_hi)
                                                for t in INDICES.values())))
    return rows


def non_finite(table: Iterable[TransmissibilityRow], indices: Iterable[IndexRow],
               most: int = 5) -> str | None:
    """What is not finite in a table and its indices, naming the scenarios (controller, phase,
    frequency) and the values, e.g. 'passive_0A in 1 Hz: T_vs = nan, T_ws = nan; ...', or None
    when every number is finite. A result file never holds a NaN or an inf without a word."""
    bad = []
    for r in table:
        vals = [f"{n} = {r.T(n):g}" for n in T_NAMES if not math.isfinite(r.T(n))]
        if vals:
            bad.append(f"{r.controller} {r.phase} {r.frequency_hz:g} Hz: {', '.join(vals)}")
    for ir in indices:
        vals = [f"{n} = {ir.J(n):g}" for n in J_NAMES if not math.isfinite(ir.J(n))]
        if vals:
            bad.append(f"{ir.controller} {ir.phase}: {', '.join(vals)}")
    if not bad:
        return None
    more = f"; and {len(bad) - most} more" if len(bad) > most else ""
    return f"{len(bad)} non-finite result(s): {'; '.join(bad[:most])}{more}"


def write_indices_csv(path: str | Path, rows: Iterable[IndexRow]) -> Path:
    """Write ``indices.csv`` (columns :data:`J_COLUMNS`) atomically."""
    out = []
    for r in rows:
        _check_phase(r.phase, "index row")
        out.append([r.controller, r.phase] + [_fmt(r.J(n)) for n in J_NAMES])
    return _atomic_write_text(path, _csv_text(J_COLUMNS, out))


def read_indices_csv(path: str | Path) -> list[IndexRow]:
    """Read a file written by :func:`write_indices_csv`; checks the header and phases."""
    rows = []
    for i, d in enumerate(_read_rows(path, J_COLUMNS), start=2):
        where = f"{path}:{i}"
        _check_phase(d["phase"], where)
        rows.append(IndexRow(d["controller"], d["phase"], *(_float(d[n], where) for n in J_NAMES)))
    return rows


def format_index_table(rows: Sequence[IndexRow], digits: int = 3) -> str:
    """A fixed-width table that reads in a terminal and is also a Markdown (pipe) table.
    J < 1 is better than the passive 0 A reference. Heave indices (J_vs, J_as) are the paper's
    for `in`, pitch indices (J_ws, J_es) for `anti`; all four are shown for both phases."""
    header = list(J_COLUMNS)
    body = [[r.controller, r.phase] + [_fmt_j(r.J(n), digits) for n in J_NAMES] for r in rows]
    widths = [max(len(c), *(len(b[i]) for b in body)) if body else len(c)
              for i, c in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.ljust(w) if i < 2 else c.rjust(w)
                                 for i, (c, w) in enumerate(zip(cells, widths))) + " |"

    sep = "|" + "|".join("-" * (w + 1) + (":" if i >= 2 else "-")
                         for i, w in enumerate(widths)) + "|"
    return "\n".join([line(header), sep] + [line(b) for b in body])


def _fmt_j(x: float, digits: int) -> str:
    return f"{x:.{digits}f}" if math.isfinite(x) else str(x)
