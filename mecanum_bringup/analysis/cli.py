"""``mecanum-analyze``: the thin command line over :func:`analyze_bag` and the writers."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from mecanum_bringup.analysis.bag_input import analyze_bag
from mecanum_bringup.analysis.outputs import AnalysisOutputs, write_comparison, write_outputs
from mecanum_bringup.analysis.report import format_table
from mecanum_bringup.analysis.result import REFERENCE_TOPIC, BagAnalysis
from mecanum_description.errors import MecanumError


def build_parser() -> argparse.ArgumentParser:
    """The ``mecanum-analyze`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="mecanum-analyze",
        description=(
            "Tracking errors, tables and figures from rosbag2 bags of mecanum runs "
            "(no ROS needed). Exit status 1 and one line on stderr for a bag that cannot be "
            "analysed."
        ),
    )
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="rosbag2 directory")
    parser.add_argument(
        "--actual",
        default=None,
        metavar="TOPIC",
        help="actual pose topic (default: <namespace>/ground_truth/odom when present, else "
        "<namespace>/odom)",
    )
    parser.add_argument(
        "--reference",
        default=None,
        metavar="TOPIC",
        help=f"desired pose topic (default: <namespace>{REFERENCE_TOPIC})",
    )
    parser.add_argument(
        "--namespace",
        default=None,
        metavar="NS",
        help="the robot's namespace, e.g. /r1 (default: found from the bag's topics)",
    )
    parser.add_argument(
        "-o",
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: BAG_analysis beside each bag; with several bags, "
        "one sub-directory per bag)",
    )
    parser.add_argument("--thesis", action="store_true", help="add the thesis's Tables II-IV")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    return parser


def _out_dir(bag: Path, out: Path | None, several: bool) -> Path:
    if out is None:
        return bag.parent / f"{bag.name}_analysis"
    return out / bag.name if several else out


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``mecanum-analyze``."""
    args = build_parser().parse_args(argv)
    results: list[BagAnalysis] = []
    written: list[tuple[Path, AnalysisOutputs]] = []
    several = len(args.bags) > 1
    failed = False
    for bag in args.bags:
        try:
            result = analyze_bag(
                bag,
                actual_topic=args.actual,
                reference_topic=args.reference,
                namespace=args.namespace,
            )
            for warning in result.warnings:
                print(f"warning: {bag}: {warning}", file=sys.stderr)
            outputs = write_outputs(
                result, _out_dir(bag, args.out, several), figures=not args.no_figures
            )
        except MecanumError as err:
            print(f"error: {err}", file=sys.stderr)
            failed = True
            continue
        except Exception as err:  # a CLI prints one line, never a traceback
            print(f"error: {bag}: {type(err).__name__}: {err}", file=sys.stderr)
            failed = True
            continue
        results.append(result)
        written.append((bag, outputs))
    if results:
        print(format_table(results, thesis=args.thesis))
        for bag, outputs in written:
            print(f"{bag}: summary {outputs.summary}")
            for name, fig in outputs.figures.items():
                print(f"{bag}: figure {name} {fig}")
        if several and args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            write_comparison(results, args.out / "comparison.csv")
    return 1 if failed else 0
