"""Robustness over many worlds: each metric's distribution, its worst world, and the judgement.

``comanip experiment NAME --worlds N`` runs one experiment in N worlds drawn by
:func:`comanip.services.lab.worlds.draw_world`; this module turns the worlds' metrics into
``robustness.json`` and the printed table, with no I/O but the figures.

The statistics of a metric are taken **in its bad direction**, the direction of its bar in
:mod:`comanip.services.lab.report` (``<=``: large is bad; ``>=``: small is bad; no bar: large is
bad):

* ``p95``: the value that at least 95 % of the worlds meet or do better than (the empirical
  quantile, no interpolation: of 20 worlds, the second worst); ``p50`` likewise the median;
* ``worst`` and ``worst_world``: the worst value and the index of the first world that has it.

A world that failed (its calibration was refused, or its run did not finish), or a metric that
does not exist in a world (never settled: NaN), counts as the worst possible value, ±inf,
written to JSON as null: a number that does not exist does not meet a bar, and a failed world
is not left out of the statistics.

:data:`JUDGEMENTS` is the issue's judgement of a study, the one place it is written: which
statistic of which metric must meet which limit. Compensation is judged on the residual RMS
in units of each world's own sensor noise σ (``rms_force_per_sigma``, ``rms_torque_per_sigma``,
added by :func:`with_derived`), since σ differs from world to world.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np

from comanip.errors import ParameterError
from comanip.scenario import Scenario, world_deviation

from . import plots
from .report import (
    CONTACT_ANGLE_DEG,
    CONTACT_FORCE_ERROR_N,
    CONTACT_SETTLE_S,
    GUIDING_DEVIATION_M,
    GUIDING_PATHS,
    MULTI_ANGLE_DEG,
    MULTI_REGION_VIOLATION_M,
    PAPER_FIGURES,
    MetricBar,
    Relation,
    metric_bars,
    metric_value,
)
from .scenario_io import EXPERIMENTS
from .worlds import WORLD_SEED_STRIDE, WorldTolerances, world_summary

Statistic = Literal["p95", "worst"]

#: Compensation over worlds: residual RMS ≤ this multiple of that world's σ, per axis (the
#: issue's; a single run's bar is 1.5 σ).
ROBUST_NOISE_RMS_FACTOR = 2.0

#: The file a study writes into its folder.
ROBUSTNESS_FILE = "robustness.json"

#: How world k of a study seeded S is seeded (:func:`comanip.services.lab.worlds.world_seed`).
SEED_SCHEME = f"seed * {WORLD_SEED_STRIDE} + index"

_P50, _P95 = 0.5, 0.95


class Judgement(NamedTuple):
    """One line of the issue's judgement of a study: ``statistic`` of ``metric`` must be
    ``relation`` ``limit``."""

    metric: str
    statistic: Statistic
    limit: float
    relation: Relation
    why: str


def _per_axis(key: str, why: str) -> tuple[Judgement, ...]:
    return tuple(
        Judgement(f"{key}[{axis}]", "p95", ROBUST_NOISE_RMS_FACTOR, "<=", why) for axis in "xyz"
    )


#: The issue's judgement of each experiment over its worlds (issue 10, item 6).
JUDGEMENTS: dict[str, tuple[Judgement, ...]] = {
    "compensation": (
        *_per_axis("rms_force_per_sigma", "residual RMS over the world's σ [-]"),
        *_per_axis("rms_torque_per_sigma", "residual RMS over the world's σ [-]"),
    ),
    "contact": (
        Judgement(
            "steady_force_error_N",
            "p95",
            CONTACT_FORCE_ERROR_N,
            "<=",
            "steady force error [N] (paper 0.2 N)",
        ),
        Judgement(
            "steady_angle_deg",
            "p95",
            CONTACT_ANGLE_DEG,
            "<=",
            "steady tool angle [deg] (paper 0.3°)",
        ),
        Judgement("settle_time_s", "p95", CONTACT_SETTLE_S, "<=", "contact to settled [s]"),
    ),
    "guiding": tuple(
        Judgement(
            f"{path}.max_deviation_3d_m",
            "p95",
            GUIDING_DEVIATION_M,
            "<=",
            f"largest {path} deviation in 3-D [m] (paper ≈ 5 mm)",
        )
        for path in GUIDING_PATHS
    ),
    "multi": (
        Judgement(
            "max_region_violation_m",
            "worst",
            MULTI_REGION_VIOLATION_M,
            "<=",
            "tip outside the region [m], every world",
        ),
        Judgement("contact_lost", "worst", 0.0, "<=", "contact never lost, in any world"),
        Judgement(
            "max_angle_deg",
            "p95",
            MULTI_ANGLE_DEG,
            "<=",
            "tool angle while sliding [deg] (paper ≈ 2°)",
        ),
    ),
}


def judgements_markdown() -> str:
    """The judgement table of ``docs/scenarios.md``, from :data:`JUDGEMENTS`."""
    lines = ["| experiment | metric | statistic | must be | why |", "|---|---|---|---|---|"]
    for experiment, judgements in JUDGEMENTS.items():
        for j in judgements:
            lines.append(
                f"| {experiment} | `{j.metric}` | {j.statistic} | {j.relation} {j.limit:g} "
                f"| {j.why} |"
            )
    return "\n".join(lines) + "\n"


def _check_experiment(experiment: str) -> None:
    if experiment not in EXPERIMENTS:
        raise ParameterError(f"unknown experiment {experiment!r}; known: {', '.join(EXPERIMENTS)}")


def with_derived(experiment: str, metrics: Mapping[str, Any]) -> dict[str, Any]:
    """``metrics`` with the metrics only a study needs: for compensation, the residual RMS per
    axis over the world's own σ (``rms_force_per_sigma``, ``rms_torque_per_sigma`` [-]; NaN
    where σ = 0)."""
    derived = dict(metrics)
    if experiment == "compensation":
        for key, sigma_key, out in (
            ("rms_force_N", "noise_force_N", "rms_force_per_sigma"),
            ("rms_torque_Nm", "noise_torque_Nm", "rms_torque_per_sigma"),
        ):
            if key in metrics and sigma_key in metrics:
                sigma = metric_value(metrics, sigma_key)
                derived[out] = [
                    float(value) / sigma if sigma > 0.0 and value is not None else math.nan
                    for value in metrics[key]
                ]
    return derived


class MetricStats(NamedTuple):
    """A metric over the worlds, in its bad direction (see the module's docstring).

    ``worst_world`` is an index into the values given; ``n_finite`` counts the worlds where the
    metric exists.
    """

    p50: float
    p95: float
    worst: float
    worst_world: int
    relation: Relation
    n_finite: int


def summarise(values: Sequence[float], relation: Relation) -> MetricStats:
    """p50, p95 and the worst of one metric over the worlds, in its bad direction.

    Args:
        values: The metric in each world; NaN where a world has none (failed, never settled).
        relation: ``"<="`` if large values are bad, ``">="`` if small ones are.

    Returns:
        The statistics; a missing value counts as the worst possible (±inf).

    Raises:
        ParameterError: If there are no values.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        raise ParameterError("summarise: no worlds, no statistics")
    sign = 1.0 if relation == "<=" else -1.0
    badness = np.where(np.isfinite(v), sign * v, np.inf)
    p50 = sign * float(np.quantile(badness, _P50, method="inverted_cdf"))
    p95 = sign * float(np.quantile(badness, _P95, method="inverted_cdf"))
    worst_world = int(np.argmax(badness))
    worst = sign * float(badness[worst_world])
    return MetricStats(p50, p95, worst, worst_world, relation, int(np.isfinite(v).sum()))


def _passes(value: float, limit: float, relation: Relation) -> bool:
    # NaN and the ±inf of a missing value fail: they are on the bad side of any limit.
    return value <= limit if relation == "<=" else value >= limit


@dataclass(frozen=True)
class WorldOutcome:
    """One world of a study, finished or failed.

    Attributes:
        index: k, the world's place in the study (its folder ``world_KK``).
        seed: The world's seed (:func:`~comanip.services.lab.worlds.world_seed`).
        scenarios: The world's scenario(s), as drawn.
        metrics: Its ``metrics.json``; None if it failed.
        error: Why it failed, None if it did not.
        wall_time_s: Wall time of its calibration and run [s].
        directory: Its folder, relative to the study's.
    """

    index: int
    seed: int
    scenarios: tuple[Scenario, ...]
    metrics: Mapping[str, Any] | None
    error: str | None
    wall_time_s: float = math.nan
    directory: str = ""


def metric_names(experiment: str, outcomes: Sequence[WorldOutcome] = ()) -> list[str]:
    """The metrics a study of ``experiment`` reports, in order: the judged ones, those a bar of
    :mod:`~comanip.services.lab.report` reads (seen in any finished world), the paper's."""
    _check_experiment(experiment)
    names = [judgement.metric for judgement in JUDGEMENTS[experiment]]
    for outcome in outcomes:
        if outcome.metrics is not None:
            names += [bar.metric for bar in _bars(experiment, outcome.metrics)]
    names += [figure.metric for figure in PAPER_FIGURES[experiment]]
    return list(dict.fromkeys(names))


def _bars(experiment: str, metrics: Mapping[str, Any]) -> list[MetricBar]:
    try:
        return list(metric_bars(experiment, with_derived(experiment, metrics)))
    except ParameterError:  # a world whose metrics lack what a bar reads: no bars from it
        return []


def world_values(
    experiment: str, metrics: Mapping[str, Any] | None, names: Sequence[str]
) -> dict[str, float]:
    """Each named metric of one world as a float; NaN if the world failed or lacks it."""
    if metrics is None:
        return {name: math.nan for name in names}
    derived = with_derived(experiment, metrics)
    values: dict[str, float] = {}
    for name in names:
        try:
            values[name] = metric_value(derived, name)
        except (ParameterError, IndexError, TypeError, ValueError):
            values[name] = math.nan
    return values


def _relations_and_limits(
    experiment: str, outcomes: Sequence[WorldOutcome]
) -> tuple[dict[str, Relation], dict[str, set[float]]]:
    relations: dict[str, Relation] = {}
    limits: dict[str, set[float]] = {}
    for outcome in outcomes:
        if outcome.metrics is None:
            continue
        for bar in _bars(experiment, outcome.metrics):
            relations.setdefault(bar.metric, bar.relation)
            limits.setdefault(bar.metric, set()).add(bar.limit)
    return relations, limits


def robustness_report(
    experiment: str,
    seed: int,
    tolerances: WorldTolerances,
    outcomes: Sequence[WorldOutcome],
) -> dict[str, Any]:
    """The content of ``robustness.json``.

    Layout: ``experiment``, ``n_worlds``, ``seed``, ``seed_scheme``, ``tolerances``,
    ``passed`` (every judgement holds), ``judgements`` (one per line of :data:`JUDGEMENTS`:
    metric, statistic, relation, limit, value, passed, why), ``metrics`` (per metric: ``p50``,
    ``p95``, ``worst``, ``worst_world`` (a world's index), ``relation``, ``n_finite``,
    ``bar`` (the judged limit, else a per-run bar's if the same in every world),
    ``paper``), ``worlds`` (per world: ``index``, ``seed``, ``directory``,
    ``world_vs_nominal``, ``world`` (surface material, noise σ, spring damping),
    ``params_source``, ``metrics`` (the reported metrics, NaN where none), ``error``,
    ``wall_time_s``). Missing values are NaN/±inf here; :func:`~comanip.services.lab.recording.
    write_json` writes them as null.

    Raises:
        ParameterError: If the experiment is unknown or there are no worlds.
    """
    _check_experiment(experiment)
    if not outcomes:
        raise ParameterError("robustness_report: no worlds")
    names = metric_names(experiment, outcomes)
    relations, limits = _relations_and_limits(experiment, outcomes)
    judged = {judgement.metric: judgement for judgement in JUDGEMENTS[experiment]}
    paper = {figure.metric: figure.value for figure in PAPER_FIGURES[experiment]}
    per_world = [world_values(experiment, outcome.metrics, names) for outcome in outcomes]
    metrics: dict[str, Any] = {}
    for name in names:
        relation: Relation = judged[name].relation if name in judged else relations.get(name, "<=")
        stats = summarise([values[name] for values in per_world], relation)
        bar_limits = limits.get(name, set())
        if name in judged:
            bar: float | None = judged[name].limit
        elif len(bar_limits) == 1:
            bar = next(iter(bar_limits))
        else:
            bar = None
        metrics[name] = {
            "p50": stats.p50,
            "p95": stats.p95,
            "worst": stats.worst,
            "worst_world": outcomes[stats.worst_world].index,
            "relation": relation,
            "n_finite": stats.n_finite,
            "bar": bar,
            "paper": paper.get(name),
        }
    judgements = []
    for judgement in JUDGEMENTS[experiment]:
        value = metrics[judgement.metric][judgement.statistic]
        judgements.append(
            {
                "metric": judgement.metric,
                "statistic": judgement.statistic,
                "relation": judgement.relation,
                "limit": judgement.limit,
                "value": value,
                "passed": _passes(value, judgement.limit, judgement.relation),
                "why": judgement.why,
            }
        )
    worlds = []
    for outcome, values in zip(outcomes, per_world, strict=True):
        first = outcome.scenarios[0]
        worlds.append(
            {
                "index": outcome.index,
                "seed": outcome.seed,
                "directory": outcome.directory,
                "world_vs_nominal": world_deviation(first),
                "world": world_summary(first),
                "params_source": (outcome.metrics or {}).get("params_source"),
                "metrics": values,
                "error": outcome.error,
                "wall_time_s": outcome.wall_time_s,
            }
        )
    return {
        "experiment": experiment,
        "n_worlds": len(outcomes),
        "seed": seed,
        "seed_scheme": SEED_SCHEME,
        "tolerances": tolerances.model_dump(mode="json"),
        "passed": all(line["passed"] for line in judgements),
        "failed_worlds": sum(outcome.error is not None for outcome in outcomes),
        "judgements": judgements,
        "metrics": metrics,
        "worlds": worlds,
    }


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


def _main() -> None:
    parser = argparse.ArgumentParser(description="The README's results table from studies.")
    parser.add_argument("reports", nargs="+", type=pathlib.Path, help="robustness.json files")
    args = parser.parse_args()
    reports = [json.loads(path.read_text(encoding="utf-8")) for path in args.reports]
    print(results_markdown(reports), end="")


if __name__ == "__main__":
    _main()
