"""The tables of a Monte Carlo run.

``samples.csv`` (or ``samples.parquet``): one row per (sample, controller, phase):
``sample,controller,phase,J_vs,J_ws,J_as,J_es,clipped`` then one column per uncertain
parameter (its drawn value; a scale factor for the Bouc-Wen polynomials). Floats with ``repr``:
the file reads back bit for bit, so two runs can be compared byte for byte.

``percentiles.csv``: ``controller,phase,index,n,mean,std,p5,p25,p50,p75,p95`` over the samples.

``sensitivity.csv``: ``controller,phase,index,parameter,spearman_rho,p_value``: the rank
correlation (scipy.stats.spearmanr) of each J with each uncertain parameter over the samples;
empty (nan) where either does not vary.
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mr_halfcar_ros.offline.cli import CommandError
from mr_halfcar_ros.offline.montecarlo.work import Plan, SampleResult
from mr_halfcar_ros.offline.results import J_NAMES, _atomic_write_text, _csv_text

PERCENTILES = (5, 25, 50, 75, 95)
P_COLUMNS = ("controller", "phase", "index", "n", "mean", "std") + tuple(
    f"p{p}" for p in PERCENTILES)
S_COLUMNS = ("controller", "phase", "index", "parameter", "spearman_rho", "p_value")
FORMATS = ("csv", "parquet")


@dataclass(frozen=True)
class Table:
    """The per-sample table as columns: `keys` (sample, controller, phase), J and parameters."""
    sample: np.ndarray
    controller: list[str]
    phase: list[str]
    J: dict[str, np.ndarray]
    clipped: np.ndarray
    params: dict[str, np.ndarray]

    @property
    def columns(self) -> tuple[str, ...]:
        return ("sample", "controller", "phase", *J_NAMES, "clipped", *self.params)

    def select(self, controller: str, phase: str) -> np.ndarray:
        return np.array([c == controller and p == phase
                         for c, p in zip(self.controller, self.phase)])


def make_table(results: Sequence[SampleResult], values: np.ndarray, names: Sequence[str],
               plan: Plan) -> Table:
    """Rows in (sample, controller as reported, phase) order; `values[i]` are sample i's draws."""
    rows = [(r, c, p) for r in results for c in plan.reported for p in plan.phases]
    return Table(np.array([r.index for r, _, _ in rows], dtype=np.int64),
                 [c for _, c, _ in rows], [p for _, _, p in rows],
                 {n: np.array([r.J[(c, p)][k] for r, c, p in rows])
                  for k, n in enumerate(J_NAMES)},
                 np.array([r.clipped for r, _, _ in rows], dtype=np.int64),
                 {n: np.array([values[r.index, j] for r, _, _ in rows])
                  for j, n in enumerate(names)})


def parquet_problem(fmt: str) -> str | None:
    """Why `--format fmt` cannot be written here, or None."""
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            return "--format parquet needs pyarrow (pip install pyarrow); csv needs nothing"
    return None


def write_samples(out: Path, table: Table, fmt: str = "csv") -> Path:
    """samples.csv, or samples.parquet (pyarrow), written atomically."""
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq
        data = {"sample": table.sample, "controller": table.controller, "phase": table.phase,
                **table.J, "clipped": table.clipped, **table.params}
        path = out / "samples.parquet"
        tmp = out / ".samples.parquet.tmp"
        pq.write_table(pa.table(data), tmp)
        tmp.replace(path)
        return path
    if fmt != "csv":
        raise CommandError(f"unknown format {fmt!r}; choose from {', '.join(FORMATS)}")
    cols = [table.J[n] for n in J_NAMES] + list(table.params.values())
    rows = [[str(int(table.sample[i])), table.controller[i], table.phase[i],
             *(repr(float(c[i])) for c in cols[:len(J_NAMES)]), str(int(table.clipped[i])),
             *(repr(float(c[i])) for c in cols[len(J_NAMES):])]
            for i in range(len(table.sample))]
    return _atomic_write_text(out / "samples.csv", _csv_text(table.columns, rows))


def percentile_rows(table: Table, plan: Plan) -> list[list[object]]:
    rows: list[list[object]] = []
    for c in plan.reported:
        for p in plan.phases:
            sel = table.select(c, p)
            for n in J_NAMES:
                x = table.J[n][sel]
                rows.append([c, p, n, int(x.size), float(np.mean(x)), float(np.std(x)),
                             *(float(v) for v in np.percentile(x, PERCENTILES))])
    return rows


def sensitivity_rows(table: Table, plan: Plan) -> list[list[object]]:
    from scipy.stats import spearmanr
    rows: list[list[object]] = []
    for c in plan.reported:
        for p in plan.phases:
            sel = table.select(c, p)
            for n in J_NAMES:
                y = table.J[n][sel]
                for name, x in table.params.items():
                    rho = pval = math.nan
                    if y.size > 2 and np.ptp(y) > 0 and np.ptp(x[sel]) > 0:
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            res = spearmanr(x[sel], y)
                        rho, pval = float(res.statistic), float(res.pvalue)
                    rows.append([c, p, n, name, rho, pval])
    return rows


def _cell(v: object) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def write_rows(path: Path, columns: Sequence[str], rows: Sequence[Sequence[object]]) -> Path:
    return _atomic_write_text(path, _csv_text(columns, [[_cell(v) for v in r] for r in rows]))


def format_percentiles(rows: Sequence[Sequence[object]]) -> str:
    """The headline indices (heave J_vs, J_as in phase; pitch J_ws, J_es in antiphase) as a
    Markdown table: median and the 5-95 % band."""
    head = "| controller | phase | index | p5 | p50 | p95 | mean |"
    lines = [head, "|---|---|---|--:|--:|--:|--:|"]
    for r in rows:
        c, p, n = r[0], r[1], r[2]
        if (p == "in" and n in ("J_vs", "J_as")) or (p == "anti" and n in ("J_ws", "J_es")):
            v = dict(zip(P_COLUMNS, r))
            lines.append(f"| {c} | {p} | {n} | {v['p5']:.3f} | {v['p50']:.3f} | "
                         f"{v['p95']:.3f} | {v['mean']:.3f} |")
    return "\n".join(lines)
