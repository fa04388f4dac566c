"""Tests of the recording files, metrics.json, the figures and the report against the paper."""

from __future__ import annotations

import json
import math
import pathlib
import struct

import numpy as np
import pytest
from comanip.services.lab import paper_marks, plots
from comanip.services.lab.json_files import METRICS_FILE, NONFINITE_KEY, read_metrics, write_metrics
from comanip.services.lab.metrics import CirclePath, LinePath, contact_metrics, multi_metrics
from comanip.services.lab.paper_figures import PAPER_FIGURES
from comanip.services.lab.recording import (
    COMPENSATION_SIGNALS,
    ROBOT_SIGNALS,
    SIGNALS_FILE,
    Recording,
)
from comanip.services.lab.report import check_bars, format_report, format_table, metric_value
from comanip.services.lab.scenario_io import PAPER_TOOL_NOISE_FORCE_N, PAPER_TOOL_NOISE_TORQUE_NM
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from comanip.errors import ParameterError, ShapeError
from comanip.regions import Annulus

RNG_SEED = 20170449
PAPER = pathlib.Path("/work/shared/paper.md")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------------------------
# Recording


def _robot_tick(rng: np.random.Generator, k: int) -> dict[str, object]:
    """One tick with every column the runner records, random values, NaN where allowed."""
    tick: dict[str, object] = {}
    for spec in ROBOT_SIGNALS:
        if spec.name == "t":
            continue
        value = rng.normal(size=spec.width) if spec.width else float(rng.normal())
        tick[spec.name] = value
    tick["in_contact"] = bool(k % 2)
    tick["normal_est"] = np.full(3, np.nan) if k % 3 == 0 else rng.normal(size=3)
    tick["signed_distance"] = math.nan
    return tick


def test_append_gives_columns_of_the_right_shapes() -> None:
    rng = np.random.default_rng(RNG_SEED)
    rec = Recording()
    ticks = [_robot_tick(rng, k) for k in range(5)]
    for k, tick in enumerate(ticks):
        rec.append(t=0.008 * k, **tick)  # type: ignore[arg-type]
    assert len(rec) == 5
    assert rec.names == tuple(spec.name for spec in ROBOT_SIGNALS)
    for spec in ROBOT_SIGNALS:
        expected = (5, spec.width) if spec.width else (5,)
        assert rec.column(spec.name).shape == expected, spec.name
    np.testing.assert_array_equal(rec.column("in_contact"), [0, 1, 0, 1, 0])
    np.testing.assert_array_equal(rec.column("W")[3], ticks[3]["W"])
    assert not rec.column("q").flags.writeable


def test_append_rejects_inconsistent_ticks() -> None:
    rec = Recording()
    rec.append(t=0.0, q=np.zeros(6), flag=True)
    with pytest.raises(ParameterError, match=r"missing \['flag'\]"):
        rec.append(t=0.1, q=np.zeros(6))
    with pytest.raises(ParameterError, match=r"unknown \['extra'\]"):
        rec.append(t=0.1, q=np.zeros(6), flag=True, extra=1.0)
    with pytest.raises(ShapeError, match="width 6"):
        rec.append(t=0.1, q=np.zeros(5), flag=True)
    with pytest.raises(ShapeError, match="scalar or vector"):
        rec.append(t=0.1, q=np.zeros((2, 3)), flag=True)
    assert len(rec) == 1  # the rejected ticks left nothing behind
    with pytest.raises(ParameterError, match="no column 'qd'"):
        rec.column("qd")
    for bad in ("p_x", "w_3", "2nd"):
        with pytest.raises(ParameterError, match=bad):
            Recording().append(t=0.0, **{bad: 1.0})


def test_save_load_round_trip(tmp_path: pathlib.Path) -> None:
    rng = np.random.default_rng(RNG_SEED)
    rec = Recording()
    for k in range(20):
        rec.append(t=0.008 * k, **_robot_tick(rng, k))  # type: ignore[arg-type]
    target = rec.save(tmp_path / "run")
    assert target == tmp_path / "run" / SIGNALS_FILE
    header = target.read_text().splitlines()[0].split(",")
    assert header[:7] == ["t", "q_0", "q_1", "q_2", "q_3", "q_4", "q_5"]
    assert "p_contact_x" in header and "p_contact_z" in header and "f_handle_est_5" in header
    assert len(header) == sum(max(spec.width, 1) for spec in ROBOT_SIGNALS)
    back = Recording.load(tmp_path / "run")
    assert back.names == rec.names
    for name in rec.names:
        np.testing.assert_allclose(
            back.column(name), rec.column(name), rtol=1e-11, equal_nan=True, err_msg=name
        )


def test_compensation_columns_round_trip(tmp_path: pathlib.Path) -> None:
    rng = np.random.default_rng(RNG_SEED)
    columns = {
        spec.name: rng.normal(size=(7, spec.width) if spec.width else 7)
        for spec in COMPENSATION_SIGNALS
    }
    rec = Recording.from_columns(columns)
    back = Recording.load(rec.save(tmp_path).parent)
    assert back.width("R_world_tool_sensor") == 9
    for name, value in columns.items():
        np.testing.assert_allclose(back.column(name), value, rtol=1e-11)


def test_from_columns_and_save_reject_bad_input(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ShapeError, match="'q'"):
        Recording.from_columns({"t": np.zeros(3), "q": np.zeros((4, 6))})
    with pytest.raises(ParameterError, match="time column"):
        Recording.from_columns({"q": np.zeros((4, 6))})
    with pytest.raises(ValueError, match="empty"):
        Recording().save(tmp_path)
    (tmp_path / SIGNALS_FILE).write_text("t,a_y,a_z\n0,1,2\n")
    with pytest.raises(ShapeError, match="first component"):
        Recording.load(tmp_path)


def test_write_metrics_replaces_nonfinite_by_null_and_says_so(tmp_path: pathlib.Path) -> None:
    metrics = {
        "settle_time_s": math.nan,
        "rms_force_N": np.array([0.01, np.inf, 0.03]),
        "nested": {"count": np.int64(3), "ok": np.bool_(True), "value": np.float32(0.5)},
        "label": "contact",
    }
    replaced = write_metrics(tmp_path, metrics)
    assert replaced == ["settle_time_s", "rms_force_N[1]"]

    def reject(constant: str) -> None:
        raise AssertionError(f"non-standard JSON constant {constant}")

    data = json.loads((tmp_path / METRICS_FILE).read_text(), parse_constant=reject)
    assert data["settle_time_s"] is None
    assert data["rms_force_N"] == [0.01, None, 0.03]
    assert data["nested"] == {"count": 3, "ok": True, "value": 0.5}
    assert data[NONFINITE_KEY] == replaced
    back = read_metrics(tmp_path)
    assert math.isnan(back["settle_time_s"]) and math.isnan(back["rms_force_N"][1])
    assert NONFINITE_KEY not in back
    with pytest.raises(ParameterError, match="cannot write"):
        write_metrics(tmp_path, {"bad": object()})


# ---------------------------------------------------------------------------------------------
# Figures


def _png_size(path: pathlib.Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def _check_png(path: pathlib.Path, width_in: float, height_in: float) -> None:
    assert path.is_file()
    assert path.stat().st_size > 20_000  # axes, lines and text, not a blank canvas
    assert _png_size(path) == (round(width_in * plots.DPI), round(height_in * plots.DPI))


def _multi_recording() -> tuple[Recording, Annulus]:
    t = np.arange(0.0, 20.0, 0.008)
    rho = 0.06 + 0.028 * np.sin(2.0 * np.pi * t / 8.0)
    phi = 0.3 * np.sin(2.0 * np.pi * t / 13.0)
    p = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), 0.01 * rho])
    normal = np.tile([math.sin(0.26), 0.0, math.cos(0.26)], (t.size, 1))
    f_h = np.zeros((t.size, 6))
    f_h[:, 0] = 1.0 + 5.0 * np.abs(np.sin(2.0 * np.pi * t / 8.0)) ** 8
    columns = {
        "t": t,
        "p_contact": p,
        "f_contact": 6.0 * normal,
        "surface_normal": normal,
        "tool_axis": -normal + [0.0, 0.02, 0.0],
        "in_contact": np.ones_like(t),
        "f_handle_est": f_h,
        "f_handle_true": f_h * 1.02,
        "f_tool_est": 6.05 * normal,
    }
    region = Annulus(
        axis_point=(0.0, 0.0, 0.0), axis_direction=(0.0, 0.0, 1.0), r_in=0.03, r_out=0.09
    )
    return Recording.from_columns(columns), region


def test_figures_are_written_as_valid_pngs(tmp_path: pathlib.Path) -> None:
    rng = np.random.default_rng(RNG_SEED)
    # Fig. 6: a pose sequence, raw = offset + gravity, compensated = noise.
    t = np.arange(0.0, 10.0, 0.005)
    pose = np.floor(t).astype(int)
    raw = np.column_stack(
        [
            np.sin(pose),
            np.cos(pose),
            3.9 * np.cos(0.3 * pose),
            0.1 * np.sin(pose),
            0.05 * np.cos(pose),
            0.01 * pose,
        ]
    )
    comp = rng.normal(0.0, 0.015, raw.shape)
    rec6 = Recording.from_columns({"t": t, "raw_tool": raw + 0.01 * comp, "comp_tool": comp})
    _check_png(plots.plot_compensation(rec6, tmp_path / "fig6.png"), 10.0, 6.0)

    # Fig. 7: a first-order rise.
    t = np.arange(0.0, 10.0, 0.008)
    f_n = np.where(t > 2.0, 6.0 * (1.0 - np.exp(-(t - 2.0) / 0.5)), 0.0)
    theta = np.radians(19.0) * np.where(t > 2.0, np.exp(-(t - 2.0) / 0.8), 1.0)
    axis = np.column_stack([np.sin(theta), np.zeros_like(t), -np.cos(theta)])
    rec7 = Recording.from_columns(
        {
            "t": t,
            "f_contact": np.outer(f_n, [0.0, 0.0, 1.0]),
            "surface_normal": np.tile([0.0, 0.0, 1.0], (t.size, 1)),
            "tool_axis": axis,
            "in_contact": (t > 2.0).astype(float),
            "f_tool_est": np.outer(f_n + rng.normal(0.0, 0.02, t.size), [0.0, 0.0, 1.0]),
            "tool_angle_est": theta,
        }
    )
    _check_png(plots.plot_contact(rec7, 6.0, tmp_path / "fig7.png"), 8.0, 6.0)

    # Fig. 8: a circle and a line.
    centre = np.array([0.437, 0.109, 0.242])
    phi = np.linspace(0.0, 2.0 * np.pi, 2000)
    p_c = centre + np.column_stack(
        [
            (0.05 + 0.002 * np.sin(5 * phi)) * np.cos(phi),
            (0.05 + 0.002 * np.sin(5 * phi)) * np.sin(phi),
            0 * phi,
        ]
    )
    circle = Recording.from_columns({"t": phi, "p_contact": p_c})
    s = np.linspace(0.0, 0.1, 500)
    p_l = np.column_stack([0.487 + s, 0.109 + 0.003 * np.sin(40 * s), 0.242 + 0 * s])
    line = Recording.from_columns(
        {"t": s, "p_contact": p_l, "target": p_l - np.array([0.0, 0.001, 0.0])}
    )
    fig8 = plots.plot_guiding(
        circle,
        CirclePath(centre, 0.05),
        line,
        LinePath(np.array([0.487, 0.109, 0.242]), np.array([1.0, 0.0, 0.0]), 0.1),
        tmp_path / "fig8.png",
    )
    _check_png(fig8, 10.0, 5.0)

    # Fig. 9 and 10: the annulus.
    rec, region = _multi_recording()
    _check_png(plots.plot_multi_trajectory(rec, region, tmp_path / "fig9.png"), 6.0, 6.0)
    _check_png(plots.plot_multi_forces(rec, region, 6.0, tmp_path / "sub" / "fig10.png"), 9.0, 8.0)


def _axes(count: int) -> list[Axes]:
    fig = Figure()
    return [fig.add_subplot(count, 1, k + 1) for k in range(count)]


def _paper_labels(ax: Axes) -> list[str]:
    return [label for label in ax.get_legend_handles_labels()[1] if label.startswith("paper")]


def test_the_contact_figure_carries_the_papers_times_band_and_angles() -> None:
    ax_f, ax_a = _axes(2)
    paper_marks.mark_contact(ax_f, ax_a, setpoint=8.0)
    assert _paper_labels(ax_f) == [
        "paper: contact at 2.3 s",
        "paper: held to ±0.2 N",
        "paper: 6 N at 6 s",
    ]
    assert _paper_labels(ax_a) == ["paper: contact at 2.3 s", "paper: 19°", "paper: 0.3°"]
    contact_line = ax_f.get_lines()[0]
    assert contact_line.get_xdata()[0] == pytest.approx(2.3)
    (band,) = ax_f.patches  # f_d ± the paper's 0.2 N, about our setpoint
    to_data = band.get_transform() - ax_f.transData
    ys = to_data.transform(band.get_path().vertices)[:, 1]
    assert (ys.min(), ys.max()) == pytest.approx((7.8, 8.2))


def test_the_guiding_band_is_the_papers_half_centimetre_either_side() -> None:
    (ax,) = _axes(1)
    centre = np.array([0.4, 0.1, 0.2])
    paper_marks.mark_guiding(ax, CirclePath(centre, 0.05), plots.CURVE_POINTS)
    radii = []
    for line in ax.get_lines():
        rho = np.hypot(line.get_xdata() - centre[0], line.get_ydata() - centre[1])
        np.testing.assert_allclose(rho, rho[1], atol=1e-6)  # a circle (ends: one-sided tangent)
        radii.append(rho[1])
    assert sorted(radii) == pytest.approx([0.045, 0.055], abs=1e-9)
    assert _paper_labels(ax) == ["paper: ±0.5 cm"]


def test_the_compensation_figure_shows_the_papers_rms_beside_the_curves() -> None:
    ax_f, ax_t = _axes(2)
    compensated = np.tile([0.01, -0.01, 0.02, 0.001, 0.0, 0.0], (50, 1))
    paper_marks.mark_compensation(ax_f, ax_t, compensated)
    assert _paper_labels(ax_f) == ["paper: max error 0.15 N"]
    assert _paper_labels(ax_t) == ["paper: max error 0.01 N·m"]
    (note,) = ax_f.texts
    assert "paper RMS x y z: 0.02 0.03 0.08 N" in note.get_text()
    assert "RMS of these curves: 0.01 0.01 0.02 N" in note.get_text()


def test_the_multi_figures_count_the_papers_approaches_beside_ours() -> None:
    ax_h, ax_a = _axes(2)
    rec, region = _multi_recording()
    metrics = multi_metrics(rec, region, 6.0)
    paper_marks.mark_multi_forces(ax_h, ax_a, metrics)
    title = ax_h.get_title(loc="left")
    assert "paper: 6 approaches to the boundary, 6 f_h peaks" in title
    assert f"this run: {metrics['boundary_approaches']} approaches" in title
    assert _paper_labels(ax_a) == ["paper: about 2°"]


def test_annulus_plot_needs_a_vertical_axis(tmp_path: pathlib.Path) -> None:
    rec, _ = _multi_recording()
    tilted = Annulus(
        axis_point=(0.0, 0.0, 0.0), axis_direction=(0.0, 1.0, 1.0), r_in=0.03, r_out=0.09
    )
    with pytest.raises(ParameterError, match="axis along world z"):
        plots.plot_multi_trajectory(rec, tilted, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


# ---------------------------------------------------------------------------------------------
# Report


def _compensation_metrics(
    rms_f: list[float],
    rms_t: list[float],
    sigma_f: float,
    sigma_t: float,
    moving_f: list[float] | None = None,
    moving_max_f: float = 0.1,
) -> dict[str, object]:
    return {
        "rms_force_N": rms_f,
        "rms_torque_Nm": rms_t,
        "max_force_error_N": 0.06,
        "max_torque_error_Nm": 0.002,
        "moving_rms_force_N": moving_f or [0.018, 0.025, 0.07],
        "moving_rms_torque_Nm": [0.002, 0.0008, 0.0009],
        "moving_max_force_error_N": moving_max_f,
        "moving_max_torque_error_Nm": 0.008,
        "noise_force_N": sigma_f,
        "noise_torque_Nm": sigma_t,
    }


def test_compensation_bars_at_and_above_the_paper_noise() -> None:
    sigma_f, sigma_t = PAPER_TOOL_NOISE_FORCE_N, PAPER_TOOL_NOISE_TORQUE_NM
    good = _compensation_metrics([0.015, 0.016, 0.015], [0.0006, 0.0006, 0.00062], sigma_f, sigma_t)
    checks = check_bars("compensation", good)
    assert len(checks) == 20  # 6 axes × (paper, 1.5σ) at rest, 6 axes and 2 maxima moving
    assert all(check.passed for check in checks)
    by_name = {check.name: check for check in checks}
    assert by_name["rms_force_N[z] ≤ paper"].bar == 0.08
    assert by_name["rms_torque_Nm[x] ≤ 1.5σ"].bar == pytest.approx(1.5 * sigma_t)
    # y of the force just above 1.5 σ: that line fails, the paper's 0.03 N still passes.
    bad = _compensation_metrics([0.015, 1.51 * sigma_f, 0.015], [0.0006] * 3, sigma_f, sigma_t)
    failed = [c.name for c in check_bars("compensation", bad) if not c.passed]
    assert failed == ["rms_force_N[y] ≤ 1.5σ"]
    # While moving the paper's figures are the bar (not 1.5 σ: inertial forces are not noise).
    assert by_name["moving_rms_force_N[z] ≤ paper"].bar == 0.08
    assert by_name["moving_max_force_error_N ≤ paper"].bar == 0.15
    shaky = _compensation_metrics(
        [0.015] * 3, [0.0006] * 3, sigma_f, sigma_t, [0.018, 0.031, 0.07], 0.16
    )
    failed = [c.name for c in check_bars("compensation", shaky) if not c.passed]
    assert failed == ["moving_rms_force_N[y] ≤ paper", "moving_max_force_error_N ≤ paper"]
    no_moving = dict(good, moving_rms_force_N=[None] * 3, moving_max_force_error_N=None)
    failed = [c.name for c in check_bars("compensation", no_moving) if not c.passed]
    assert len(failed) == 4  # a residual that was never measured does not pass
    # Ten times the paper's noise: only the 1.5 σ bars apply.
    loud = _compensation_metrics([0.15] * 3, [0.006] * 3, 10 * sigma_f, 10 * sigma_t)
    names = [c.name for c in check_bars("compensation", loud)]
    assert len(names) == 6 and all(name.endswith("1.5σ") for name in names)
    assert all(c.passed for c in check_bars("compensation", loud))


def test_contact_bars_fail_on_nan_and_null() -> None:
    metrics = {
        "setpoint_N": 6.0,
        "contact_made": True,
        "initial_angle_deg": 19.0,
        "settle_time_s": 3.2,
        "steady_force_error_N": 0.05,
        "steady_angle_deg": 0.1,
        "contact_time_s": 1.4,
        "setpoint_reached_s": 3.0,
        "first_contact_peak_force_N": 7.0,
        "overshoot_N": 1.0,
    }
    assert all(c.passed for c in check_bars("contact", metrics))
    never = dict(metrics, settle_time_s=math.nan, steady_force_error_N=None)
    failed = {c.name for c in check_bars("contact", never) if not c.passed}
    assert failed == {"settle_time_s", "steady_force_error_N"}
    assert not next(c for c in check_bars("contact", dict(metrics, contact_made=False))).passed
    table = format_table("contact", never)
    assert "FAIL" in table and "n/a" in table and "5/7 bars passed" in table


def test_contact_peaks_are_barred_by_the_force_ceiling() -> None:
    """design.md: above max(2 f_d, f_d + 10 N) the controller must stop and latch."""
    metrics = {
        "setpoint_N": 6.0,
        "contact_made": True,
        "initial_angle_deg": 19.0,
        "settle_time_s": 3.2,
        "steady_force_error_N": 0.05,
        "steady_angle_deg": 0.1,
        "first_contact_peak_force_N": 16.0,
        "overshoot_N": 10.0,
    }
    checks = {c.name: c for c in check_bars("contact", metrics)}
    assert checks["first_contact_peak_force_N"].bar == 16.0 and checks["overshoot_N"].bar == 10.0
    assert all(c.passed for c in checks.values())
    over = dict(metrics, first_contact_peak_force_N=16.1, overshoot_N=10.1)
    assert {c.name for c in check_bars("contact", over) if not c.passed} == {
        "first_contact_peak_force_N",
        "overshoot_N",
    }
    high = {c.name: c for c in check_bars("contact", dict(metrics, setpoint_N=15.0))}
    assert high["first_contact_peak_force_N"].bar == 30.0  # 2 f_d above 10 N


def _guiding_path(**overrides: float) -> dict[str, float]:
    path = {
        "max_deviation_m": 0.004,
        "max_deviation_3d_m": 0.0045,
        "max_out_of_plane_m": 0.002,
        "max_lag_s": 0.6,
    }
    return {**path, **overrides}


def test_guiding_and_multi_bars() -> None:
    guiding = {"circle": _guiding_path(), "line": _guiding_path(max_deviation_m=0.0051)}
    checks = check_bars("guiding", guiding)
    assert [(c.name, c.passed) for c in checks] == [
        ("circle.max_deviation_m", True),
        ("circle.max_deviation_3d_m", True),
        ("circle.max_out_of_plane_m", True),
        ("circle.max_lag_s", True),
        ("line.max_deviation_m", False),
        ("line.max_deviation_3d_m", True),
        ("line.max_out_of_plane_m", True),
        ("line.max_lag_s", True),
    ]
    # In the plane within 5 mm, but 6 mm above it and a second and a half behind the hand.
    drifting = {
        "circle": _guiding_path(max_deviation_3d_m=0.0072, max_out_of_plane_m=0.006, max_lag_s=1.5),
        "line": _guiding_path(),
    }
    assert [c.name for c in check_bars("guiding", drifting) if not c.passed] == [
        "circle.max_deviation_3d_m",
        "circle.max_out_of_plane_m",
        "circle.max_lag_s",
    ]
    with pytest.raises(ParameterError, match="line"):
        check_bars("guiding", {"circle": guiding["circle"]})
    multi = {
        "max_region_violation_m": 0.0,
        "boundary_approaches": 6,
        "boundary_force_peaks": 5,
        "approaches_without_peak": 1,
        "false_boundary_peaks": 0,
        "contact_lost": False,
        "contact_separations": 0,
        "max_angle_deg": 1.7,
        "cruise_max_angle_deg": 1.2,
        "force_rms_error_N": 0.12,
    }
    result = {c.name: (c.value, c.passed) for c in check_bars("multi", multi)}
    assert result["approaches_without_peak"] == (1.0, False)
    assert result["false_boundary_peaks"] == (0.0, True)
    assert result["contact_lost"] == (0.0, True)
    assert result["boundary_approaches"] == (6.0, True)
    assert not dict(
        (c.name, c.passed)
        for c in check_bars(
            "multi",
            dict(multi, boundary_approaches=0, boundary_force_peaks=0, approaches_without_peak=0),
        )
    )["boundary_approaches"]
    false = {c.name: c.passed for c in check_bars("multi", dict(multi, false_boundary_peaks=1))}
    assert not false["false_boundary_peaks"]
    with pytest.raises(ParameterError, match="unknown experiment"):
        check_bars("exp5", multi)
    report = format_report({"guiding": guiding, "multi": multi})
    assert report.index("Experiment 3") < report.index("Experiment 4")
    assert "force_rms_error_N" in report  # the paper's words-only figure is listed with ours


def test_metric_value_paths() -> None:
    metrics = {"rms_force_N": [0.1, 0.2, 0.3], "circle": {"max_deviation_m": 0.004}, "flag": True}
    assert metric_value(metrics, "rms_force_N[y]") == 0.2
    assert metric_value(metrics, "rms_force_N[2]") == 0.3
    assert metric_value(metrics, "circle.max_deviation_m") == 0.004
    assert metric_value(metrics, "flag") == 1.0
    with pytest.raises(ParameterError, match="missing 'line'"):
        metric_value(metrics, "line.max_deviation_m")


def test_paper_figures_match_their_sentences() -> None:
    # The quotes are verbatim (up to line breaks) when the paper's text is at hand.
    paper_text = "".join(PAPER.read_text(encoding="utf-8").split()) if PAPER.is_file() else None
    for experiment, figures in PAPER_FIGURES.items():
        for figure in figures:
            if paper_text is not None:
                assert "".join(figure.source.split()) in paper_text, (experiment, figure.metric)
            if not figure.value:
                continue
            shown = f"{figure.value * 100:g} cm" if figure.unit == "m" else f"{figure.value:g}"
            assert shown in figure.source, (experiment, figure.metric, shown)
            assert shown in figure.translation, (experiment, figure.metric, shown)


def _first_order_contact(tau_angle: float) -> Recording:
    """Contact at 2 s; the force rises with τ = 0.5 s, the angle falls from 19° with tau_angle."""
    t = np.arange(0.0, 10.0 + 1e-9, 0.008)
    s = np.clip(t - 2.0, 0.0, None)
    f_n = np.where(t >= 2.0, 6.0 * (1.0 - np.exp(-s / 0.5)), 0.0)
    theta = np.radians(19.0) * np.exp(-s / tau_angle)
    return Recording.from_columns(
        {
            "t": t,
            "f_contact": np.outer(f_n, [0.0, 0.0, 1.0]),
            "surface_normal": np.tile([0.0, 0.0, 1.0], (t.size, 1)),
            "tool_axis": np.column_stack([np.sin(theta), 0.0 * t, -np.cos(theta)]),
            "in_contact": (t >= 2.0).astype(float),
        }
    )


def test_contact_pipeline_through_files_meets_or_misses_the_bars(tmp_path: pathlib.Path) -> None:
    # τ_angle = 0.8 s: within 1° at 2.36 s after contact, 19° e^{−4/0.8} = 0.13° 4 s after
    # contact. τ_angle = 1.2 s: settled at 3.53 s, but 0.68° at 4 s: the angle bar fails.
    for tau_angle, angle_passes in ((0.8, True), (1.2, False)):
        run = tmp_path / f"tau_{tau_angle}"
        rec = Recording.load(_first_order_contact(tau_angle).save(run).parent)
        write_metrics(run, contact_metrics(rec, 6.0))
        checks = {c.name: c for c in check_bars("contact", read_metrics(run))}
        assert checks["settle_time_s"].passed
        assert checks["steady_force_error_N"].passed
        assert checks["steady_angle_deg"].passed is angle_passes
        # The window starts 4 s after contact (2.016 s: the first tick above 0.1 N).
        contact = metric_value(read_metrics(run), "contact_time_s")
        expected = 19.0 * math.exp(-(contact + 4.0 - 2.0) / tau_angle)
        assert checks["steady_angle_deg"].value == pytest.approx(expected, rel=0.02)
