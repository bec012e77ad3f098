"""Sweeps: many ``mecanum-bringup sim`` runs as Ray tasks, locally or on a cluster.

A sweep runs grids of ``sim`` options, seeds, robot and node parameters and writes one results
table.

Modules: :mod:`~.spec` (grids -> runs, pure), :mod:`~.domain` (a ROS domain per run on a host),
:mod:`~.task` (one run in a worker), :mod:`~.engine` (Ray: submission, time-outs, retries),
:mod:`~.results` (journal, CSV/Parquet, summary), :mod:`~.figures`, :mod:`~.cli` (the command).
"""
