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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from comanip.errors import ParameterError
from comanip.scenario import Scenario, world_deviation

from .judgements import JUDGEMENTS
from .paper_figures import PAPER_FIGURES
from .report import (
    MetricBar,
    Relation,
    metric_bars,
    metric_value,
)
from .robustness_tables import results_markdown
from .scenario_io import EXPERIMENTS
from .world_tolerances import WorldTolerances
from .worlds import WORLD_SEED_STRIDE, world_summary

#: The file a study writes into its folder.
ROBUSTNESS_FILE = "robustness.json"

#: How world k of a study seeded S is seeded (:func:`comanip.services.lab.worlds.world_seed`).
SEED_SCHEME = f"seed * {WORLD_SEED_STRIDE} + index"

_P50, _P95 = 0.5, 0.95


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


def _main() -> None:
    parser = argparse.ArgumentParser(description="The README's results table from studies.")
    parser.add_argument("reports", nargs="+", type=pathlib.Path, help="robustness.json files")
    args = parser.parse_args()
    reports = [json.loads(path.read_text(encoding="utf-8")) for path in args.reports]
    print(results_markdown(reports), end="")


if __name__ == "__main__":
    _main()
