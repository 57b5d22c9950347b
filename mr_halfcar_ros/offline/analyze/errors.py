"""The one error of the analysis: input that cannot be analysed."""
from __future__ import annotations

from mr_halfcar_ros.offline.cli import CommandError


class AnalysisError(CommandError):
    """Input that cannot be analysed: reported as one `error: ...` line, exit 2."""
