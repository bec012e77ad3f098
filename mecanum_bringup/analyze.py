"""``mecanum-analyze`` and the analysis API under their historical import path.

The code lives in :mod:`mecanum_bringup.analysis`; this module keeps
``from mecanum_bringup.analyze import analyze_bag`` and ``python -m mecanum_bringup.analyze``
working.
"""

from __future__ import annotations

import sys

from mecanum_bringup.analysis import (
    THESIS_ERRORS_CM,
    AnalysisOutputs,
    BagAnalysis,
    CommandSeries,
    LapResult,
    analyze_bag,
    format_table,
    write_comparison,
    write_outputs,
)
from mecanum_bringup.analysis.cli import build_parser, main

__all__ = [
    "THESIS_ERRORS_CM",
    "AnalysisOutputs",
    "BagAnalysis",
    "CommandSeries",
    "LapResult",
    "analyze_bag",
    "build_parser",
    "format_table",
    "main",
    "write_comparison",
    "write_outputs",
]

if __name__ == "__main__":
    sys.exit(main())
