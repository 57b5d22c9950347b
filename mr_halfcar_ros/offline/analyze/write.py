"""Writing a report: transmissibility.csv and indices.csv (the columns of ``mr-halfcar-sweep``),
the same PNG plots, and summary.md; for road segments metrics.csv, summary.csv and the plots of
``mr-halfcar-sweep --road`` (but the PSD, which needs every sample of every run). Everything is
written into a temporary directory beside the output directory and then moved into place, so
that a failure leaves nothing half written."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from mr_halfcar_ros.offline.analyze.report import Report
from mr_halfcar_ros.offline.analyze.summary import summary_markdown
from mr_halfcar_ros.offline.results import write_indices_csv, write_transmissibility_csv


def publish(out: Path, report: Report) -> list[Path]:
    """Write everything into a temporary directory beside `out`, then move it into place; the
    paths written."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        # imported here: matplotlib takes about a second, and only writing needs it
        from mr_halfcar_ros.offline.plots import plot_indices, plot_transmissibilities
        files = []
        if report.table:
            files += [write_transmissibility_csv(tmp / "transmissibility.csv", report.table),
                      write_indices_csv(tmp / "indices.csv", report.indices)]
            files += plot_transmissibilities(report.table, tmp)
            files.append(plot_indices(report.indices, tmp))
        if report.roads:                  # road segments: the files of mr-halfcar-sweep --road
            from mr_halfcar_ros.offline.roadsweep.plots import plot_all
            from mr_halfcar_ros.offline.roadsweep.tables import (
                write_metrics_csv,
                write_summary_csv,
            )
            files += [write_metrics_csv(tmp / "metrics.csv", report.roads),
                      write_summary_csv(tmp / "summary.csv", report.roads)]
            files += plot_all(report.roads, None, None, tmp)
        (tmp / "summary.md").write_text(summary_markdown(report))
        files.append(tmp / "summary.md")
        names = [f.name for f in files]
        if not out.exists():
            os.rename(tmp, out)
        else:
            for name in names:
                os.replace(tmp / name, out / name)
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / n for n in names]
