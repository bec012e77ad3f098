"""Offline analysis of run bags (no ROS needed), split as evo splits it.

- :mod:`~mecanum_bringup.analysis.result`: the result types and ``summary.json`` (pure data);
- :mod:`~mecanum_bringup.analysis.alignment`: decoded poses to aligned samples and metrics (pure);
- :mod:`~mecanum_bringup.analysis.bag_input`: :func:`analyze_bag`, bag to arrays (I/O);
- :mod:`~mecanum_bringup.analysis.outputs`: summary, CSV, TUM, figures (I/O);
- :mod:`~mecanum_bringup.analysis.report`: the text tables;
- :mod:`~mecanum_bringup.analysis.plots`: the figures (matplotlib);
- :mod:`~mecanum_bringup.analysis.cli`: ``mecanum-analyze``.
"""

from __future__ import annotations

from mecanum_bringup.analysis.bag_input import analyze_bag
from mecanum_bringup.analysis.outputs import AnalysisOutputs, write_comparison, write_outputs
from mecanum_bringup.analysis.report import format_table
from mecanum_bringup.analysis.result import (
    THESIS_ERRORS_CM,
    BagAnalysis,
    CommandSeries,
    LapResult,
)

__all__ = [
    "THESIS_ERRORS_CM",
    "AnalysisOutputs",
    "BagAnalysis",
    "CommandSeries",
    "LapResult",
    "analyze_bag",
    "format_table",
    "write_comparison",
    "write_outputs",
]
