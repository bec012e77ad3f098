"""The sweep's figures: the error against each swept parameter, and box plots over seeds."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mecanum_bringup.sweep.results import SEED


def _error_mm(row: Mapping[str, Any], key: str = "mean_error_m") -> float | None:
    value = row.get(key)
    if row.get("status") != "ok" or value is None or value == "":
        return None
    number = float(value) * 1e3
    return number if math.isfinite(number) else None


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def write_sweep_figures(
    rows: Sequence[Mapping[str, Any]], swept: Sequence[str], out_dir: Path
) -> dict[str, Path]:
    """Write ``error_vs_<parameter>.png`` per swept parameter and ``seeds_box.png``.

    Each ``error_vs`` figure shows, per value of the parameter, the runs' mean and max errors
    over every other swept parameter (box = their spread, dot = each run). ``seeds_box.png``
    (when seeds are swept) has one box per combination of the other parameters, over its seeds.

    Returns:
        Figure name -> path.
    """
    import matplotlib  # noqa: PLC0415 (slow import)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    out_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    for name in swept:
        values = list(dict.fromkeys(str(r.get(name)) for r in rows))
        fig, axes = plt.subplots(1, 2, figsize=(max(6.0, 1.2 * len(values) + 3), 3.6))
        for ax, key, title in zip(
            axes, ("mean_error_m", "max_error_m"), ("mean error", "max error"), strict=True
        ):
            data = [
                [e for r in rows if str(r.get(name)) == v and (e := _error_mm(r, key)) is not None]
                for v in values
            ]
            positions = list(range(1, len(values) + 1))
            if any(data):
                ax.boxplot([d if d else [math.nan] for d in data], positions=positions, widths=0.5)
                for pos, d in zip(positions, data, strict=True):
                    ax.plot([pos] * len(d), d, ".", color="tab:blue", alpha=0.6)
            ax.set_xticks(positions, values, rotation=30 if len(values) > 4 else 0)
            ax.set_xlabel(name)
            ax.set_ylabel(f"{title} [mm]")
            ax.set_title(f"{title} vs {name}")
            ax.grid(True, alpha=0.3)
        fig.tight_layout()
        path = out_dir / f"error_vs_{_safe(name)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths[f"error vs {name}"] = path
    if SEED in swept:
        others = [c for c in swept if c != SEED]
        groups: dict[str, list[float]] = {}
        for r in rows:
            label = ", ".join(str(r.get(c)) for c in others) or "all"
            e = _error_mm(r)
            groups.setdefault(label, [])
            if e is not None:
                groups[label].append(e)
        labels = list(groups)
        fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(labels) + 3), 4.0))
        ax.boxplot([groups[k] or [math.nan] for k in labels], widths=0.5)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right")
        ax.set_ylabel("mean error [mm]")
        ax.set_title("mean error over seeds")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        path = out_dir / "seeds_box.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths["over seeds"] = path
    return paths
