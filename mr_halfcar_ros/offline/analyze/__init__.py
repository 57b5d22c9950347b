"""`mr-halfcar-analyze`: the paper's comfort figures from recorded bags.

    mr-halfcar-analyze BAG [BAG ...] --out DIR [--reference BAG] [--slow] [--recover] [--quiet]

Per bag (bag_analysis.py): the run parameters stored with it say which controller ran when
(runinfo.py); the segment topic splits the truth stream into excitation segments, each
evaluated over the last ``eval_s`` seconds of its dwell (eq. 20-23; segments.py); faults seen in
/diagnostics and in the command stream are attributed to the segments they touch (faults.py;
timeline.py places messages in sample time). Over all bags: the J indices (eq. 24-27) relative
to the passive 0 A reference (reference.py: ``--reference BAG``, else the bags' own passive 0 A
segments, else the batch engine), assembled in report.py; written by write.py as
transmissibility.csv and indices.csv (the columns of ``mr-halfcar-sweep``), the same PNG plots,
and summary.md (summary.py). Every input is read and checked before anything is written; the
files are written into a temporary directory next to DIR and then moved into place.

Exit status (cli.py): 0 done (faults, if any, are reported in summary.md and on stdout), 2 bad
input (one ``error: ...`` line on stderr, nothing written), 130 interrupted.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from mr_halfcar_ros.offline.analyze.cli import build_parser, main

if TYPE_CHECKING:
    from mr_halfcar_ros.offline.analyze.bag_analysis import BagAnalysis, analyze_bag
    from mr_halfcar_ros.offline.analyze.errors import AnalysisError
    from mr_halfcar_ros.offline.analyze.faults import Fault
    from mr_halfcar_ros.offline.analyze.reference import MEASURED_REFERENCE_LABEL, Reference
    from mr_halfcar_ros.offline.analyze.report import Report, assemble, fault_lines
    from mr_halfcar_ros.offline.analyze.runinfo import (
        CUSTOM_RUN_PARAMS,
        ControllerSetting,
        RunInfo,
        load_run_info,
    )
    from mr_halfcar_ros.offline.analyze.segments import Segment
    from mr_halfcar_ros.offline.analyze.summary import summary_markdown
    from mr_halfcar_ros.offline.analyze.write import publish

# The rest is imported on first use (PEP 562): `mr-halfcar-analyze --help` (this package's
# main) need not load the bag reader, scipy and matplotlib.
_WHERE = {"AnalysisError": "errors", "BagAnalysis": "bag_analysis", "analyze_bag": "bag_analysis",
          "CUSTOM_RUN_PARAMS": "runinfo", "ControllerSetting": "runinfo", "RunInfo": "runinfo",
          "load_run_info": "runinfo", "Fault": "faults", "MEASURED_REFERENCE_LABEL": "reference",
          "Reference": "reference", "Report": "report", "assemble": "report",
          "fault_lines": "report", "Segment": "segments", "summary_markdown": "summary",
          "publish": "write"}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["AnalysisError", "BagAnalysis", "CUSTOM_RUN_PARAMS", "ControllerSetting", "Fault",
           "MEASURED_REFERENCE_LABEL", "Reference", "Report", "RunInfo", "Segment",
           "analyze_bag", "assemble", "build_parser", "fault_lines", "load_run_info", "main",
           "publish", "summary_markdown"]
