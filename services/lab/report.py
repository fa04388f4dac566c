"""Our numbers beside the paper's (§6), and the bars the issue judges them by.

:data:`PAPER_FIGURES` holds each number the paper gives for an experiment with the sentence it
comes from (the original and a translation). :func:`check_bars` turns an experiment's
``metrics.json`` into pass/fail lines, :func:`format_table` prints ours, the paper's and the bar
side by side.

The bars (the issue's, stricter than the paper's where the sim has no excuse):

* compensation: per-axis RMS ≤ the paper's at the paper's noise level (sensor II at
  :data:`~comanip.services.lab.scenario_io.PAPER_TOOL_NOISE_FORCE_N` and
  :data:`~comanip.services.lab.scenario_io.PAPER_TOOL_NOISE_TORQUE_NM` or less), and ≤ 1.5 σ of the
  sensor's noise at any noise; while the arm moves, per-axis RMS and the largest error ≤ the
  paper's at its noise level (the paper's figures are of readings taken as the posture changes;
  1.5 σ does not apply there: the tool's inertial forces are not noise, and Eq. 27 has no term
  for them);
* contact: contact made, from ≥ 18.5° (the paper's 19°), settled within 4 s of contact, steady
  force error ≤ 0.1 N (paper 0.2 N) and steady angle ≤ 0.3° over [contact + 4 s, end], the
  peak at first contact and the peak normal force below the contact-force ceiling
  max(2 f_d, f_d + 10 N) of design.md, above which the controller must stop and latch;
* guiding: largest deviation ≤ 5 mm on the circle and on the line, in the plane, in 3-D and off
  the plane; the tool's lag behind the hand ≤ 1 s (the delay the deviation window assumes);
  every run (issue 12): no configuration flip, height change ≤ 5 mm, joint speeds ≤ 1 rad/s,
  at rest ≤ 0.5 s once the person stops; where the workspace's edge was felt, the deviation
  and lag are taken until then, and the handle force must rise by ≥ 5 N after it;
* multi: region violated by ≤ 5 mm, at least one boundary approach and a handle-force peak in
  every one, no handle-force peak away from every approach, contact never lost while sliding,
  tool angle ≤ 2°.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any, Literal, NamedTuple

from comanip.errors import ParameterError

from .metrics import DEFAULT_GUIDING_SETTLE_S
from .paper_figures import PAPER_FIGURES
from .scenario_io import (
    EXPERIMENTS,
    PAPER_TOOL_NOISE_FORCE_N,
    PAPER_TOOL_NOISE_TORQUE_NM,
    ExperimentName,
)

Relation = Literal["<=", ">="]


class BarCheck(NamedTuple):
    """One line of :func:`check_bars`: unpack as ``name, value, bar, passed``."""

    name: str
    value: float
    bar: float
    passed: bool


class _Bar(NamedTuple):
    name: str
    metric: str | None  # the metric it reads, None for a derived value (finds the paper's)
    value: float
    limit: float
    relation: Relation
    why: str


#: Compensation bar: RMS ≤ this multiple of the sensor's noise σ.
NOISE_RMS_FACTOR = 1.5

#: Floor of the noise bar when σ = 0: round-off of the compensation [N], [N·m].
NOISE_FLOOR_FORCE_N = 1e-9
NOISE_FLOOR_TORQUE_NM = 1e-10

#: Contact bars.
CONTACT_SETTLE_S = 4.0
CONTACT_FORCE_ERROR_N = 0.1
CONTACT_ANGLE_DEG = 0.3
CONTACT_MIN_INITIAL_ANGLE_DEG = 18.5

#: The contact-force ceiling of design.md, max(CEILING_FACTOR f_d, f_d + CEILING_MARGIN_N):
#: above it the controller must stop pushing at once and latch.
CONTACT_CEILING_FACTOR = 2.0
CONTACT_CEILING_MARGIN_N = 10.0

#: Guiding bars: deviation [m] and the tool's lag behind the hand [s] (the deviation window
#: starts this long after the hand is on the path, on the assumption that the tool follows).
GUIDING_DEVIATION_M = 0.005
GUIDING_LAG_S = DEFAULT_GUIDING_SETTLE_S
GUIDING_PATHS = ("circle", "line")
#: Issue 12, at the workspace's edges: unasked height change [m], the design's joint speed
#: limit [rad/s], time to rest once the person stops [s], and the rise of the handle force
#: after the edge is felt [N] (2.5 times the 2 N deadband: a wall, not the hand's tremor).
EDGE_HEIGHT_CHANGE_M = 0.005
JOINT_SPEED_LIMIT_RAD_S = 1.0
EDGE_REST_S = 0.5
EDGE_FORCE_RISE_N = 5.0

#: Multi bars.
MULTI_REGION_VIOLATION_M = 0.005
MULTI_ANGLE_DEG = 2.0

_INDEX = re.compile(r"^(?P<key>[^\[\]]+)\[(?P<axis>[xyz0-9]+)\]$")
_AXES = {"x": 0, "y": 1, "z": 2}
_SLACK = 1e-12  # relative: a σ written to TOML and read back is still "the paper's"


def metric_value(metrics: Mapping[str, Any], metric: str) -> float:
    """Look up a dotted metric (``"circle.max_deviation_m"``, ``"rms_force_N[x]"``) as a float.

    None (a null of ``metrics.json``) reads as NaN; bools as 0/1.

    Raises:
        ParameterError: If a key is missing.
    """
    node: Any = metrics
    for part in metric.split("."):
        match = _INDEX.match(part)
        key = match["key"] if match else part
        if not isinstance(node, Mapping) or key not in node:
            raise ParameterError(f"metrics: no {metric!r} (missing {key!r})")
        node = node[key]
        if match:
            axis = match["axis"]
            node = node[_AXES[axis] if axis in _AXES else int(axis)]
    return math.nan if node is None else float(node)


def _check_experiment(experiment: str) -> ExperimentName:
    for name in EXPERIMENTS:
        if experiment == name:
            return name
    raise ParameterError(f"unknown experiment {experiment!r}; known: {', '.join(EXPERIMENTS)}")


def _compensation_bars(metrics: Mapping[str, Any]) -> list[_Bar]:
    sigma_f = metric_value(metrics, "noise_force_N")
    sigma_t = metric_value(metrics, "noise_torque_Nm")
    at_paper_noise = sigma_f <= PAPER_TOOL_NOISE_FORCE_N * (
        1 + _SLACK
    ) and sigma_t <= PAPER_TOOL_NOISE_TORQUE_NM * (1 + _SLACK)
    bars: list[_Bar] = []
    paper = {figure.metric: figure.value for figure in PAPER_FIGURES["compensation"]}

    def paper_bar(metric: str, why: str) -> None:
        paper_value = paper[metric]
        if at_paper_noise and paper_value is not None:
            value = metric_value(metrics, metric)
            bars.append(_Bar(f"{metric} ≤ paper", metric, value, paper_value, "<=", why))

    for key, sigma, floor in (
        ("rms_force_N", sigma_f, NOISE_FLOOR_FORCE_N),
        ("rms_torque_Nm", sigma_t, NOISE_FLOOR_TORQUE_NM),
    ):
        for axis in "xyz":
            metric = f"{key}[{axis}]"
            paper_bar(metric, "paper, §6")
            limit = max(NOISE_RMS_FACTOR * sigma, floor)
            value = metric_value(metrics, metric)
            bars.append(
                _Bar(f"{metric} ≤ 1.5σ", metric, value, limit, "<=", f"1.5 × σ = {sigma:.3g}")
            )
    for key in ("moving_rms_force_N", "moving_rms_torque_Nm"):
        for axis in "xyz":
            paper_bar(f"{key}[{axis}]", "paper, §6, while moving")
    paper_bar("moving_max_force_error_N", "paper, §6, while moving")
    paper_bar("moving_max_torque_error_Nm", "paper, §6, while moving")
    return bars


def contact_force_ceiling(setpoint: float) -> float:
    """design.md's contact-force ceiling for the setpoint f_d [N]: max(2 f_d, f_d + 10 N)."""
    return max(CONTACT_CEILING_FACTOR * setpoint, setpoint + CONTACT_CEILING_MARGIN_N)


def _contact_bars(metrics: Mapping[str, Any]) -> list[_Bar]:
    def bar(metric: str, limit: float, relation: Relation, why: str) -> _Bar:
        return _Bar(metric, metric, metric_value(metrics, metric), limit, relation, why)

    setpoint = metric_value(metrics, "setpoint_N")
    ceiling = contact_force_ceiling(setpoint)
    return [
        bar("contact_made", 1.0, ">=", "contact is made"),
        bar("initial_angle_deg", CONTACT_MIN_INITIAL_ANGLE_DEG, ">=", "starts ~19° off"),
        bar("settle_time_s", CONTACT_SETTLE_S, "<=", "settled within 4 s of contact"),
        bar("steady_force_error_N", CONTACT_FORCE_ERROR_N, "<=", "issue (paper 0.2 N)"),
        bar("steady_angle_deg", CONTACT_ANGLE_DEG, "<=", "paper, §6"),
        bar("first_contact_peak_force_N", ceiling, "<=", "below the force ceiling (design)"),
        bar("overshoot_N", ceiling - setpoint, "<=", "f_d + overshoot below the ceiling"),
    ]


def _guiding_bars(metrics: Mapping[str, Any]) -> list[_Bar]:
    bars: list[_Bar] = []
    runs = [key for key, value in metrics.items() if isinstance(value, Mapping) and "path" in value]
    for path in runs or GUIDING_PATHS:
        for key, limit, why in (
            ("max_deviation_m", GUIDING_DEVIATION_M, "paper: about 0.5 cm"),
            ("max_deviation_3d_m", GUIDING_DEVIATION_M, "the paper's 0.5 cm, in 3-D"),
            ("max_out_of_plane_m", GUIDING_DEVIATION_M, "the paper's 0.5 cm, off the plane"),
            ("max_lag_s", GUIDING_LAG_S, "the tool follows within the window's delay"),
        ):
            metric = f"{path}.{key}"
            bars.append(_Bar(metric, metric, metric_value(metrics, metric), limit, "<=", why))
        if "edge" in metrics[path]:
            bars.extend(_edge_bars(metrics, path))
    return bars


def _edge_bars(metrics: Mapping[str, Any], path: str) -> list[_Bar]:
    """Issue 12's bars on a guiding run (:mod:`comanip.services.lab.edge_metrics`): always the
    configuration, the height and the joint speeds; the rest once the person stops; the
    force's rise once the edge is felt (the deviation bars then end at the edge)."""
    edge = metrics[path]["edge"]

    def bar(key: str, limit: float, relation: Relation, why: str) -> _Bar:
        metric = f"{path}.edge.{key}"
        return _Bar(metric, metric, metric_value(metrics, metric), limit, relation, why)

    bars = [
        bar("configuration_flips", 0.0, "<=", "no elbow, wrist or shoulder flip"),
        bar("max_height_change_m", EDGE_HEIGHT_CHANGE_M, "<=", "no height change unasked"),
        bar("max_joint_speed_rad_s", JOINT_SPEED_LIMIT_RAD_S, "<=", "joint speed limit"),
    ]
    if edge.get("stop_time_s") is not None and math.isfinite(edge["stop_time_s"]):
        bars.append(bar("rest_time_s", EDGE_REST_S, "<=", "at rest once the person stops"))
    if edge.get("edge_felt"):
        bars.append(bar("force_rise_N", EDGE_FORCE_RISE_N, ">=", "the edge felt: force rises"))
    return bars


def _multi_bars(metrics: Mapping[str, Any]) -> list[_Bar]:
    def bar(metric: str, limit: float, relation: Relation, why: str) -> _Bar:
        return _Bar(metric, metric, metric_value(metrics, metric), limit, relation, why)

    return [
        bar("max_region_violation_m", MULTI_REGION_VIOLATION_M, "<=", "region held"),
        bar("boundary_approaches", 1.0, ">=", "the boundary is approached"),
        bar("approaches_without_peak", 0.0, "<=", "a handle-force peak in every approach"),
        bar("false_boundary_peaks", 0.0, "<=", "paper: f_h small inside the region"),
        bar("contact_lost", 0.0, "<=", "contact never lost (design: 30 % f_d, 50 ms)"),
        bar("contact_separations", 0.0, "<=", "never apart once pressed"),
        bar("max_angle_deg", MULTI_ANGLE_DEG, "<=", "paper: about 2°"),
    ]


def _bars(experiment: str, metrics: Mapping[str, Any]) -> list[_Bar]:
    name = _check_experiment(experiment)
    if name == "compensation":
        return _compensation_bars(metrics)
    if name == "contact":
        return _contact_bars(metrics)
    if name == "guiding":
        return _guiding_bars(metrics)
    return _multi_bars(metrics)


def _passes(value: float, limit: float, relation: Relation) -> bool:
    # NaN fails either way: a number that does not exist does not meet a bar.
    return value <= limit if relation == "<=" else value >= limit


def check_bars(experiment: str, metrics: Mapping[str, Any]) -> list[BarCheck]:
    """Each bar of ``experiment`` applied to its metrics.

    Args:
        experiment: One of ``compensation, contact, guiding, multi``.
        metrics: The experiment's metrics (for guiding: ``{"circle": …, "line": …}``); nulls
            of ``metrics.json`` are accepted and fail their bar.

    Returns:
        ``(name, value, bar, passed)`` per bar; a NaN value never passes.

    Raises:
        ParameterError: If the experiment is unknown or a metric a bar needs is missing.
    """
    return [
        BarCheck(bar.name, bar.value, bar.limit, _passes(bar.value, bar.limit, bar.relation))
        for bar in _bars(experiment, metrics)
    ]


class MetricBar(NamedTuple):
    """A bar on one metric: ``metric`` must be ``relation`` ``limit`` (``"<="``: lower is
    better)."""

    metric: str
    limit: float
    relation: Relation


def metric_bars(experiment: str, metrics: Mapping[str, Any]) -> list[MetricBar]:
    """The bars of ``experiment`` that read one metric each, with their direction.

    Derived bars (multi's "approaches without a force peak") are left out; a metric with two
    bars (compensation's paper RMS and 1.5 σ) appears twice. The limits may depend on the run
    (compensation's 1.5 σ); the relations do not.

    Raises:
        ParameterError: As :func:`check_bars`.
    """
    return [
        MetricBar(bar.metric, bar.limit, bar.relation)
        for bar in _bars(experiment, metrics)
        if bar.metric is not None
    ]


def _fmt(value: float | None) -> str:
    if value is None:
        return "(in words)"
    if math.isnan(value):
        return "n/a"
    return f"{value:.4g}"


def format_table(experiment: str, metrics: Mapping[str, Any]) -> str:
    """A text table: each bar with our value, the paper's and PASS/FAIL; then the paper's other
    numbers beside ours.

    Raises:
        ParameterError: As :func:`check_bars`.
    """
    bars = _bars(experiment, metrics)
    figures = {figure.metric: figure for figure in PAPER_FIGURES[experiment]}
    rows = [("quantity", "ours", "paper", "bar", "result", "note")]
    for bar in bars:
        figure = figures.get(bar.metric) if bar.metric else None
        paper = _fmt(figure.value) if figure else ""
        result = "PASS" if _passes(bar.value, bar.limit, bar.relation) else "FAIL"
        limit = f"{bar.relation} {_fmt(bar.limit)}"
        rows.append((bar.name, _fmt(bar.value), paper, limit, result, bar.why))
    barred = {bar.metric for bar in bars}
    for metric, figure in figures.items():
        if metric in barred:
            continue
        if "." in metric and metric.split(".")[0] not in metrics:
            continue  # a run this report does not have (a guiding run of one line)
        try:
            ours = _fmt(metric_value(metrics, metric))
        except ParameterError:
            ours = "missing"
        rows.append((metric, ours, _fmt(figure.value), "", "", "paper's figure, no bar"))
    if experiment == "guiding":
        rows.extend(_edge_rows(metrics))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = [f"Experiment {EXPERIMENTS.index(_check_experiment(experiment)) + 1}: {experiment}"]
    for k, row in enumerate(rows):
        lines.append("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)))
        if k == 0:
            lines.append("  ".join("-" * width for width in widths))
    passed = sum(_passes(bar.value, bar.limit, bar.relation) for bar in bars)
    lines.append(f"{passed}/{len(bars)} bars passed")
    return "\n".join(line.rstrip() for line in lines) + "\n"


def _edge_rows(metrics: Mapping[str, Any]) -> list[tuple[str, str, str, str, str, str]]:
    """When and at what handle force each guiding run felt the workspace's edge (no bar)."""
    rows = []
    for path, run in metrics.items():
        edge = run.get("edge") if isinstance(run, Mapping) else None
        if not isinstance(edge, Mapping) or not edge.get("edge_felt"):
            continue
        for key, why in (
            ("edge_time_s", "when the edge was felt (w_edge < 0.5)"),
            ("edge_handle_force_N", "the hand's force then"),
            ("peak_handle_force_N", "the hand's largest force after it"),
        ):
            value = metric_value(metrics, f"{path}.edge.{key}")
            rows.append((f"{path}.edge.{key}", _fmt(value), "", "", "", why))
    return rows


def format_report(results: Mapping[str, Mapping[str, Any]]) -> str:
    """:func:`format_table` of each experiment in ``results`` (experiment → metrics), in order."""
    return "\n".join(
        format_table(experiment, results[experiment])
        for experiment in EXPERIMENTS
        if experiment in results
    )
