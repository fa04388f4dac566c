"""The paper's numbers drawn on our Fig. 6–10, so a reader compares at a glance.

Every value comes from :data:`comanip.services.lab.report.PAPER_FIGURES` (the paper's sentence
beside it), and every mark is labelled ``paper: …`` in grey, apart from our curves. Only what
the paper's text states as a number is drawn: its curves are not digitised (the figures are
images the text does not tabulate), so there is no "paper" curve, only its lines, bands, points
and counts:

* Fig. 6 (compensation): the band ±0.15 N (±0.01 N·m) of the paper's largest error on the
  compensated panels, and its per-axis RMS beside the RMS of the curves drawn;
* Fig. 7 (contact): contact at 2.3 s, 6 N at 6 s, f_d ± 0.2 N once settled, the tool 19° off at
  the start and within 0.3° at rest;
* Fig. 8 (guiding): the ideal path ± 0.5 cm, the paper's largest deviation;
* Fig. 9, 10 (multi-interaction): 6 approaches to the boundary with 6 handle-force peaks beside
  ours, and the tool angle's ≈ 2° (friction).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes

from comanip._typing import FloatArray

from .metrics import MultiMetrics, PlanarPath
from .paper_figures import PAPER_FIGURES

PAPER_COLOR = "0.45"
"""Grey: the paper's marks, apart from our coloured curves."""

BAND_ALPHA = 0.18

_AXES = ("x", "y", "z")


def paper_value(experiment: str, metric: str) -> float:
    """The paper's number for ``metric`` of ``experiment`` (``PAPER_FIGURES``).

    Raises:
        KeyError: If the paper gives no number for it.
    """
    for figure in PAPER_FIGURES[experiment]:
        if figure.metric == metric and figure.value is not None:
            return figure.value
    raise KeyError(f"the paper gives no number for {experiment} {metric}")


def _note(ax: Axes, text: str, where: str = "upper left") -> None:
    x, ha = (0.01, "left") if "left" in where else (0.99, "right")
    y, va = (0.98, "top") if "upper" in where else (0.02, "bottom")
    ax.text(
        x,
        y,
        text,
        transform=ax.transAxes,
        ha=ha,
        va=va,
        fontsize="x-small",
        color="0.2",
        bbox={"boxstyle": "round", "facecolor": "white", "edgecolor": PAPER_COLOR, "alpha": 0.85},
    )


def _rms_line(label: str, values: Sequence[float], unit: str, digits: int) -> str:
    return f"{label}: " + " ".join(f"{v:.{digits}f}" for v in values) + f" {unit}"


def mark_compensation(ax_force: Axes, ax_torque: Axes, compensated: FloatArray) -> None:
    """Fig. 6, the compensated panels: the paper's largest error as a band, its RMS per axis
    beside the RMS of the compensated curves (ideally 0), shape of ``compensated`` (N, 6)."""
    rms = np.sqrt(np.mean(np.square(compensated), axis=0))
    for ax, unit, part, digits, offset in (
        (ax_force, "N", "force", 2, 0),
        (ax_torque, "N·m", "torque", 3, 3),
    ):
        largest = paper_value("compensation", f"max_{part}_error_{unit.replace('·', '')}")
        ax.axhspan(
            -largest,
            largest,
            color=PAPER_COLOR,
            alpha=BAND_ALPHA,
            label=f"paper: max error {largest:g} {unit}",
        )
        paper_rms = [
            paper_value("compensation", f"rms_{part}_{unit.replace('·', '')}[{axis}]")
            for axis in _AXES
        ]
        ours = rms[offset : offset + 3]
        lines = [
            _rms_line("paper RMS x y z", paper_rms, unit, digits),
            _rms_line("RMS of these curves", ours, unit, digits),
        ]
        _note(ax, "\n".join(lines), "lower right")
    ax_force.legend(loc="upper right", fontsize="small")
    ax_torque.legend(loc="upper right", fontsize="small")


def mark_contact(ax_force: Axes, ax_angle: Axes, setpoint: float) -> None:
    """Fig. 7: the paper's contact time, time to 6 N, steady band, start and static angle."""
    contact = paper_value("contact", "contact_time_s")
    reached = paper_value("contact", "setpoint_reached_s")
    band = paper_value("contact", "steady_force_error_N")
    start = paper_value("contact", "initial_angle_deg")
    static = paper_value("contact", "steady_angle_deg")
    for ax in (ax_force, ax_angle):
        ax.axvline(
            contact,
            color=PAPER_COLOR,
            linestyle="-.",
            linewidth=1.0,
            label=f"paper: contact at {contact:g} s",
        )
    ax_force.axhspan(
        setpoint - band,
        setpoint + band,
        color=PAPER_COLOR,
        alpha=BAND_ALPHA,
        label=f"paper: held to ±{band:g} N",
    )
    # The paper's setpoint was 6 N: the point is where its force was, whatever ours is.
    ax_force.plot(
        [reached], [6.0], "D", color=PAPER_COLOR, markersize=5, label=f"paper: 6 N at {reached:g} s"
    )
    ax_angle.plot([0.0], [start], "D", color=PAPER_COLOR, markersize=5, label=f"paper: {start:g}°")
    ax_angle.axhspan(0.0, static, color=PAPER_COLOR, alpha=BAND_ALPHA, label=f"paper: {static:g}°")


def mark_guiding(ax: Axes, ideal: PlanarPath, points: int) -> None:
    """Fig. 8: the ideal path ± the paper's largest deviation (about 0.5 cm), in x–y."""
    deviation = paper_value("guiding", f"{ideal.kind}.max_deviation_m")
    curve = ideal.sample(points)[:, :2]
    tangent = np.gradient(curve, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    across = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    for sign in (1.0, -1.0):
        edge = curve + sign * deviation * across
        label = f"paper: ±{100 * deviation:g} cm" if sign > 0 else None
        ax.plot(edge[:, 0], edge[:, 1], ":", color=PAPER_COLOR, linewidth=1.0, label=label)


def _approaches_text(metrics: MultiMetrics | None) -> str:
    approaches = int(paper_value("multi", "boundary_approaches"))
    peaks = int(paper_value("multi", "boundary_force_peaks"))
    text = f"paper: {approaches} approaches to the boundary, {peaks} f_h peaks"
    if metrics is not None:
        text += (
            f"\nthis run: {metrics['boundary_approaches']} approaches, "
            f"{metrics['boundary_force_peaks']} with an f_h peak"
        )
    return text


def mark_multi_trajectory(ax: Axes) -> None:
    """Fig. 9: the paper's count of approaches to the boundary, as the panel's title."""
    ax.set_title(_approaches_text(None), loc="left", fontsize="small", color="0.2")


def mark_multi_forces(ax_handle: Axes, ax_angle: Axes, metrics: MultiMetrics) -> None:
    """Fig. 10: the paper's 6 approaches and f_h peaks beside ours, and its ≈ 2° angle error."""
    ax_handle.set_title(_approaches_text(metrics), loc="left", fontsize="small", color="0.2")
    angle = paper_value("multi", "max_angle_deg")
    ax_angle.axhspan(
        0.0, angle, color=PAPER_COLOR, alpha=BAND_ALPHA, label=f"paper: about {angle:g}°"
    )
