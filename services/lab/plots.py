"""The paper's Fig. 6–10 from recordings, as PNG files, with the paper's numbers drawn beside
ours in grey (:mod:`comanip.services.lab.paper_marks`).

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas: no pyplot, no
global backend switch, no screen needed. Each function takes the recording (and the geometry or
setpoint it needs), writes one PNG and returns its path. Times in [s], positions in [m], forces in
[N], angles in [deg] as in the paper.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from comanip._typing import FloatArray
from comanip.errors import ParameterError, ShapeError
from comanip.regions import Annulus

from . import paper_marks
from .metrics import (
    MultiMetrics,
    PlanarPath,
    contact_metrics,
    multi_metrics,
    tool_angle_deg,
)
from .recording import Recording

#: Resolution of the PNGs [dots per inch].
DPI = 120

#: Points drawn along an ideal path or a region circle.
CURVE_POINTS = 361

#: Largest angle between an annulus axis and world z for an x–y plot of it [rad].
_AXIS_VERTICAL_TOLERANCE = 1e-6

_AXES = ("x", "y", "z")


def _figure(rows: int, cols: int, width: float, height: float) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, [ax for row in axes for ax in row]


def _save(fig: Figure, path: str | pathlib.Path) -> pathlib.Path:
    target = pathlib.Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, format="png")
    return target


def _components(ax: Axes, t: FloatArray, values: FloatArray, label: str, unit: str) -> None:
    for k, axis in enumerate(_AXES):
        ax.plot(t, values[:, k], label=f"{label}{axis}", linewidth=1.0)
    ax.set_ylabel(f"{label} [{unit}]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def plot_compensation(rec: Recording, path: str | pathlib.Path) -> pathlib.Path:
    """Fig. 6: sensor II's readings before (left) and after (right) compensation.

    Args:
        rec: Columns ``t, raw_tool, comp_tool`` over the calibration pose sequence.
        path: PNG to write.
    """
    t = rec.t
    raw = rec.column("raw_tool")
    comp = rec.column("comp_tool")
    fig, (raw_f, comp_f, raw_t, comp_t) = _figure(2, 2, 10.0, 6.0)
    _components(raw_f, t, raw[:, :3], "f", "N")
    _components(comp_f, t, comp[:, :3], "f", "N")
    _components(raw_t, t, raw[:, 3:], "τ", "N·m")
    _components(comp_t, t, comp[:, 3:], "τ", "N·m")
    paper_marks.mark_compensation(comp_f, comp_t, comp)
    raw_f.set_title("before compensation")
    comp_f.set_title("after compensation")
    for ax in (raw_t, comp_t):
        ax.set_xlabel("t [s]")
    fig.suptitle("Experiment 1: gravity and zero-drift compensation of sensor II")
    return _save(fig, path)


def plot_contact(
    rec: Recording,
    setpoint: float,
    path: str | pathlib.Path,
    *,
    contact_time_s: float | None = None,
) -> pathlib.Path:
    """Fig. 7: contact force and tool angle against time.

    Args:
        rec: Columns of :func:`~comanip.services.lab.metrics.contact_metrics`.
        setpoint: Force setpoint f_d [N], drawn as a line.
        path: PNG to write.
        contact_time_s: Time of first contact, marked; default: from ``contact_metrics``.
    """
    if contact_time_s is None:
        contact_time_s = contact_metrics(rec, setpoint)["contact_time_s"]
    t = rec.t
    n = rec.column("surface_normal")
    f_normal = np.sum(rec.column("f_contact") * n, axis=1)
    angle = tool_angle_deg(rec.column("tool_axis"), n)
    fig, (ax_f, ax_a) = _figure(2, 1, 8.0, 6.0)
    ax_f.plot(t, f_normal, label="f·n (true)", linewidth=1.2)
    if rec.has("f_tool_est"):
        ax_f.plot(
            t, np.linalg.norm(rec.column("f_tool_est"), axis=1), label="|f| (sensor II)", lw=0.8
        )
    ax_f.axhline(setpoint, color="k", linestyle="--", linewidth=0.8, label=f"f_d = {setpoint} N")
    ax_f.set_ylabel("contact force [N]")
    ax_a.plot(t, angle, label="angle to the normal (true)", linewidth=1.2)
    if rec.has("tool_angle_est"):
        ax_a.plot(t, np.degrees(rec.column("tool_angle_est")), label="estimated", lw=0.8)
    ax_a.set_ylabel("tool angle [deg]")
    ax_a.set_xlabel("t [s]")
    paper_marks.mark_contact(ax_f, ax_a, setpoint)
    for ax in (ax_f, ax_a):
        if np.isfinite(contact_time_s):
            ax.axvline(contact_time_s, color="r", linestyle=":", linewidth=1.0, label="contact")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle("Experiment 2: contact force and tool angle")
    return _save(fig, path)


def _trajectory_panel(ax: Axes, rec: Recording, ideal: PlanarPath, title: str) -> None:
    p = rec.column("p_contact")
    curve = ideal.sample(CURVE_POINTS)
    ax.plot(curve[:, 0], curve[:, 1], "k--", linewidth=1.0, label=f"ideal {ideal.kind}")
    if rec.has("target"):
        target = rec.column("target")
        ax.plot(target[:, 0], target[:, 1], ":", linewidth=0.8, label="hand target")
    ax.plot(p[:, 0], p[:, 1], linewidth=1.2, label="tool tip")
    paper_marks.mark_guiding(ax, ideal, CURVE_POINTS)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(title)


def plot_guiding(
    circle: Recording,
    circle_path: PlanarPath,
    line: Recording,
    line_path: PlanarPath,
    path: str | pathlib.Path,
) -> pathlib.Path:
    """Fig. 8: the tool tip's trajectory (x–y) against the ideal circle and line.

    Args:
        circle, line: Recordings of the two runs (``p_contact``, optional ``target``).
        circle_path, line_path: The ideal paths.
        path: PNG to write.
    """
    fig, (ax_c, ax_l) = _figure(1, 2, 10.0, 5.0)
    _trajectory_panel(ax_c, circle, circle_path, "circle")
    _trajectory_panel(ax_l, line, line_path, "line")
    fig.suptitle("Experiment 3: the end point trajectory")
    return _save(fig, path)


def _check_vertical(region: Annulus) -> None:
    axis = np.asarray(region.axis_direction, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    if np.linalg.norm(axis[:2]) > _AXIS_VERTICAL_TOLERANCE:
        raise ParameterError(
            f"an x–y plot of the annulus needs its axis along world z, got {tuple(axis)}"
        )


def plot_multi_trajectory(
    rec: Recording, region: Annulus, path: str | pathlib.Path
) -> pathlib.Path:
    """Fig. 9: the contact point in x–y between the annulus' two circles.

    Args:
        rec: Column ``p_contact``.
        region: The safe annulus; its axis must be vertical.
        path: PNG to write.

    Raises:
        ParameterError: If the annulus' axis is not along world z.
    """
    _check_vertical(region)
    p = rec.column("p_contact")
    centre = np.asarray(region.axis_point, dtype=np.float64)
    phi = np.linspace(0.0, 2.0 * np.pi, CURVE_POINTS)
    fig, (ax,) = _figure(1, 1, 6.0, 6.0)
    for radius, label in ((region.r_in, "r_in"), (region.r_out, "r_out")):
        ax.plot(
            centre[0] + radius * np.cos(phi),
            centre[1] + radius * np.sin(phi),
            "k--",
            linewidth=1.0,
            label=f"{label} = {radius} m",
        )
    ax.plot(p[:, 0], p[:, 1], linewidth=1.2, label="contact point")
    ax.plot(p[0, 0], p[0, 1], "go", label="start")
    paper_marks.mark_multi_trajectory(ax)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.suptitle("Experiment 4: the contact point trajectory")
    return _save(fig, path)


def plot_multi_forces(
    rec: Recording,
    region: Annulus,
    setpoint: float,
    path: str | pathlib.Path,
    *,
    metrics: MultiMetrics | None = None,
) -> pathlib.Path:
    """Fig. 10: handle force |f_h|, contact force |f_c| and tool angle, boundary approaches shaded.

    Args:
        rec: Columns of :func:`~comanip.services.lab.metrics.multi_metrics`.
        region: The safe region.
        setpoint: Force setpoint f_d [N].
        path: PNG to write.
        metrics: Result of ``multi_metrics`` (for the shaded episodes); computed if None.
    """
    if metrics is None:
        metrics = multi_metrics(rec, region, setpoint)
    t = rec.t
    n = rec.column("surface_normal")
    fig, (ax_h, ax_c, ax_a) = _figure(3, 1, 9.0, 8.0)
    ax_h.plot(t, np.linalg.norm(rec.column("f_handle_est")[:, :3], axis=1), label="|f_h| (est.)")
    if rec.has("f_handle_true"):
        ax_h.plot(
            t, np.linalg.norm(rec.column("f_handle_true")[:, :3], axis=1), lw=0.8, label="true"
        )
    ax_h.set_ylabel("handle force [N]")
    ax_c.plot(t, np.linalg.norm(rec.column("f_contact"), axis=1), label="|f_c| (true)")
    if rec.has("f_tool_est"):
        ax_c.plot(t, np.linalg.norm(rec.column("f_tool_est"), axis=1), lw=0.8, label="sensor II")
    ax_c.axhline(setpoint, color="k", linestyle="--", linewidth=0.8, label=f"f_d = {setpoint} N")
    ax_c.set_ylabel("contact force [N]")
    ax_a.plot(t, tool_angle_deg(rec.column("tool_axis"), n), label="angle to the normal")
    ax_a.set_ylabel("tool angle [deg]")
    ax_a.set_xlabel("t [s]")
    paper_marks.mark_multi_forces(ax_h, ax_a, metrics)
    for ax in (ax_h, ax_c, ax_a):
        for k, (start, end) in enumerate(metrics["boundary_episodes_s"]):
            ax.axvspan(
                start, end, color="orange", alpha=0.2, label="near the boundary" if k == 0 else None
            )
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle("Experiment 4: interaction forces and tool angle")
    return _save(fig, path)


def plot_world_distribution(
    values: Sequence[float],
    worlds: Sequence[int],
    metric: str,
    path: str | pathlib.Path,
    *,
    p50: float | None = None,
    p95: float | None = None,
    bar: float | None = None,
    paper: float | None = None,
    title: str | None = None,
) -> pathlib.Path:
    """A metric over the worlds of a robustness study: one dot per world (value against the
    world's index), the bar and the paper's figure as vertical lines, p50 and p95 dotted.

    Worlds without a value (failed, or e.g. never settled) are marked × at the right edge.

    Args:
        values: The metric per world; NaN where a world has none.
        worlds: Each world's index, same length.
        metric: Its name (the x label).
        path: PNG to write.
        p50, p95: The study's statistics (not drawn if None or not finite).
        bar: The bar's limit (red), None: no bar.
        paper: The paper's figure (black dashed), None: none.
        title: The figure's title; default: the metric.

    Raises:
        ShapeError: If ``values`` and ``worlds`` differ in length.
    """
    v = np.asarray(values, dtype=np.float64)
    k = np.asarray(worlds, dtype=np.float64)
    if v.shape != k.shape or v.ndim != 1:
        raise ShapeError(f"values {v.shape} and worlds {k.shape} must be equal 1-D shapes")
    finite = np.isfinite(v)
    fig, (ax,) = _figure(1, 1, 7.0, 4.5)
    ax.plot(v[finite], k[finite], "o", color="C0", label="world")
    for value, color, linestyle, label in (
        (bar, "r", "-", "bar"),
        (paper, "k", "--", "paper"),
        (p50, "0.4", ":", "p50"),
        (p95, "0.2", "-.", "p95"),
    ):
        if value is not None and math.isfinite(value):
            ax.axvline(
                value,
                color=color,
                linestyle=linestyle,
                linewidth=1.0,
                label=f"{label} = {value:.4g}",
            )
    if not finite.all():
        right = ax.get_xlim()[1]
        ax.plot(
            np.full(int((~finite).sum()), right),
            k[~finite],
            "x",
            color="r",
            label=f"no value ({int((~finite).sum())} worlds)",
        )
    ax.set_xlabel(metric)
    ax.set_ylabel("world")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.suptitle(title or metric)
    return _save(fig, path)
