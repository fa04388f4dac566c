"""A robustness study's report for people: its table, one figure a metric, and the markdown of
several studies (README's table).
"""

from __future__ import annotations

import math
import pathlib
import re
from collections.abc import Mapping, Sequence
from typing import Any

from . import plots


def _fmt(value: float | None) -> str:
    if value is None or math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "no value"  # a missing value in the statistics: see the module's docstring
    return f"{value:.4g}"


def format_robustness_table(report: Mapping[str, Any]) -> str:
    """The printed table: per metric p50, p95, worst (its world), the bar, which statistic is
    judged and PASS/FAIL; then the failed worlds and the verdict.

    ``no value`` in a statistic: at least that share of the worlds has no value (failed, or
    e.g. never settled).
    """
    judged = {line["metric"]: line for line in report["judgements"]}
    rows = [("metric", "p50", "p95", "worst (world)", "bar", "judged on", "result")]
    for name, stats in report["metrics"].items():
        bar = "" if stats["bar"] is None else f"{stats['relation']} {_fmt(stats['bar'])}"
        line = judged.get(name)
        rows.append(
            (
                name,
                _fmt(stats["p50"]),
                _fmt(stats["p95"]),
                f"{_fmt(stats['worst'])} ({stats['worst_world']})",
                bar,
                line["statistic"] if line else "",
                ("PASS" if line["passed"] else "FAIL") if line else "",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = [
        f"Robustness of {report['experiment']}: {report['n_worlds']} worlds, seed "
        f"{report['seed']} (world k: {report['seed_scheme']})"
    ]
    for k, row in enumerate(rows):
        lines.append("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)))
        if k == 0:
            lines.append("  ".join("-" * width for width in widths))
    for world in report["worlds"]:
        if world["error"] is not None:
            lines.append(f"world {world['index']} (seed {world['seed']}) failed: {world['error']}")
    passed = sum(line["passed"] for line in report["judgements"])
    lines.append(
        f"{passed}/{len(report['judgements'])} judgements passed; "
        f"{report['failed_worlds']}/{report['n_worlds']} worlds failed"
    )
    return "\n".join(line.rstrip() for line in lines) + "\n"


_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def figure_name(metric: str) -> str:
    """The PNG of a metric: ``robustness_<metric>.png``, brackets and odd characters as ``_``
    (``rms_force_N[x]`` → ``robustness_rms_force_N_x.png``)."""
    return f"robustness_{_UNSAFE.sub('_', metric).strip('_')}.png"


def plot_report(report: Mapping[str, Any], directory: str | pathlib.Path) -> list[pathlib.Path]:
    """One strip plot per metric of the report, into ``directory``; returns the files."""
    folder = pathlib.Path(directory)
    paths = []
    for name, stats in report["metrics"].items():
        values = [world["metrics"][name] for world in report["worlds"]]
        indices = [world["index"] for world in report["worlds"]]
        paths.append(
            plots.plot_world_distribution(
                values,
                indices,
                name,
                folder / figure_name(name),
                p50=stats["p50"],
                p95=stats["p95"],
                bar=stats["bar"],
                paper=stats["paper"],
                title=f"{report['experiment']}: {name} over {report['n_worlds']} worlds",
            )
        )
    return paths


def results_markdown(reports: Sequence[Mapping[str, Any]]) -> str:
    """The README's results table from studies' reports: one row per judged metric with its
    p50, p95 and worst (world), the judgement and whether it holds, and the study's size and
    failed worlds (``python -m comanip.services.lab.robustness runs/rob_*/robustness.json``)."""
    lines = [
        "| experiment | metric | p50 | p95 | worst (world) | must be | holds |",
        "|---|---|---|---|---|---|---|",
    ]
    for report in reports:
        name = f"{report['experiment']} ({report['n_worlds']} worlds, seed {report['seed']}"
        name += f", {report['failed_worlds']} failed)" if report["failed_worlds"] else ")"
        for line in report["judgements"]:
            stats = report["metrics"].get(line["metric"], {})
            worst = f"{_fmt(stats.get('worst'))} ({stats.get('worst_world')})"
            lines.append(
                f"| {name} | `{line['metric']}` | {_fmt(stats.get('p50'))} | "
                f"{_fmt(stats.get('p95'))} | {worst} | {line['statistic']} "
                f"{line['relation']} {line['limit']:g} | {'yes' if line['passed'] else '**no**'} |"
            )
            name = ""
    return "\n".join(lines) + "\n"
