"""Writing a report: transmissibility.csv and indices.csv (the columns of ``mr-halfcar-sweep``),
the same PNG plots, and summary.md. Everything is written into a temporary directory beside the
output directory and then moved into it (results.publish_dir), so that a failure leaves
nothing half written and the directory holds only this analysis's results."""
from __future__ import annotations

from pathlib import Path

from mr_halfcar_ros.offline.analyze.report import Report
from mr_halfcar_ros.offline.analyze.summary import summary_markdown
from mr_halfcar_ros.offline.results import (
    publish_dir,
    write_indices_csv,
    write_text_file,
    write_transmissibility_csv,
)

# the files an analysis writes into --out (those of an earlier run that this one does not
# write are removed)
ANALYZE_OUTPUTS = ("transmissibility.csv", "indices.csv", "transmissibility_*.png",
                   "indices.png", "summary.md")


def publish(out: Path, report: Report) -> list[Path]:
    """Write everything into a temporary directory beside `out`, then move it into `out`; the
    paths written."""
    def write(tmp: Path) -> list[Path]:
        # imported here: matplotlib takes about a second, and only writing needs it
        from mr_halfcar_ros.offline.plots import plot_indices, plot_transmissibilities
        files = [write_transmissibility_csv(tmp / "transmissibility.csv", report.table),
                 write_indices_csv(tmp / "indices.csv", report.indices)]
        files += plot_transmissibilities(report.table, tmp)
        files.append(plot_indices(report.indices, tmp))
        files.append(write_text_file(tmp / "summary.md", summary_markdown(report)))
        return files
    return publish_dir(out, write, ANALYZE_OUTPUTS)
