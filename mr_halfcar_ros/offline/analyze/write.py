"""Writing a report: transmissibility.csv and indices.csv (the columns of ``mr-halfcar-sweep``),
the same PNG plots, and summary.md; for road segments metrics.csv, summary.csv and the plots of
``mr-halfcar-sweep --road`` (but the PSD, which needs every sample of every run). Everything is
written into a temporary directory beside the output directory and then moved into it
(results.publish_dir), so that a failure leaves nothing half written and the directory holds
only this analysis's results."""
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
from mr_halfcar_ros.offline.roadsweep.tables import ROAD_OUTPUTS

# the files an analysis writes into --out (those of an earlier run that this one does not
# write are removed)
ANALYZE_OUTPUTS = ("transmissibility.csv", "indices.csv", "transmissibility_*.png",
                   "indices.png", "summary.md", *ROAD_OUTPUTS)


def publish(out: Path, report: Report) -> list[Path]:
    """Write everything into a temporary directory beside `out`, then move it into `out`; the
    paths written."""
    def write(tmp: Path) -> list[Path]:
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
        files.append(write_text_file(tmp / "summary.md", summary_markdown(report)))
        return files
    return publish_dir(out, write, ANALYZE_OUTPUTS)
