"""Accepting a calibration (comanip.calibration) and writing its file, on synthetic readings:
the handle's offsets with a known load are exact in every pose, fits that the poses do not
determine or whose residuals are far above the noise are refused, and the file is written
atomically and never replaced without force."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from comanip.services.experiments.calibration import write_atomically
from comanip.services.experiments.calibration_config import CalibrationConfig, declared_noise

from comanip.calibration import (
    CalibrationRejectedError,
    FitThresholds,
    SensorNoise,
    check_fit,
    fit_full,
    fit_offsets,
)
from comanip.compensation import gravity_wrench
from comanip.errors import ComanipError, NotIdentifiableError
from comanip.identification import identify_offsets
from comanip.model import RobotModel
from comanip.pose_plan import calibration_poses
from comanip.scenario import Scenario, SensorModel
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams
from comanip.ur5 import Q_HOME

NOISE = SensorNoise(force=0.05, torque=0.002)
HANDLE = ToolParams(G=1.96, r=[0.0, 0.0, 0.05], f0=[-0.6, 0.4, -0.9], tau0=[-0.01, 0.02, -0.008])


def readings(tilt_deg: float, count: int = 6, per_pose: int = 50, seed: int = 1) -> tuple:
    """Handle-sensor rotations and noisy raw readings on a cone of poses."""
    robot = RobotModel.from_urdf(ToolDescription.default())
    poses = calibration_poses(Q_HOME, count, tilt_deg)
    R = np.repeat([robot.forward(q).T_world_S1[:3, :3] for q in poses], per_pose, axis=0)
    rng = np.random.default_rng(seed)
    sigma = [NOISE.force] * 3 + [NOISE.torque] * 3
    raw = gravity_wrench(R, HANDLE) + HANDLE.offset_wrench + rng.normal(0, sigma, (len(R), 6))
    return R, raw


def test_offsets_with_the_known_load_are_right_where_the_plain_mean_is_not() -> None:
    R, raw = readings(45.0)
    fit = fit_offsets("handle", R, raw, HANDLE, NOISE)
    std = np.concatenate([fit.residuals.std_f0, fit.residuals.std_tau0])
    error = fit.params.offset_wrench - HANDLE.offset_wrench
    assert np.all(np.abs(error) < 3 * std)
    assert fit.params.G == HANDLE.G
    assert max(fit.residual_ratios) < 1.2
    check_fit(fit, FitThresholds())
    # The paper's "offsets only" as a plain mean carries the weight into the offset.
    plain = identify_offsets(raw).params.offset_wrench - HANDLE.offset_wrench
    assert np.max(np.abs(plain[:3])) > 0.5


def test_a_wrong_handle_mass_or_a_touch_is_refused() -> None:
    R, raw = readings(45.0)
    light = ToolParams(G=1.0, r=HANDLE.r, f0=np.zeros(3), tau0=np.zeros(3))
    with pytest.raises(CalibrationRejectedError, match="known handle load may be wrong"):
        check_fit(fit_offsets("handle", R, raw, light, NOISE), FitThresholds())
    touched = raw.copy()
    touched[::7, 0] += 2.0  # a hand on the handle in some readings: 2 N along x
    fit = fit_full("handle", R, touched, NOISE, FitThresholds())
    with pytest.raises(CalibrationRejectedError, match=r"handle sensor: .* on fx "):
        check_fit(fit, FitThresholds())


def test_poses_that_do_not_determine_the_load_are_refused_with_the_sensor_named() -> None:
    R, raw = readings(45.0)
    # One orientation repeated: only f0 − G u is seen.
    with pytest.raises(NotIdentifiableError, match=r"^tool sensor: cannot separate the weight"):
        fit_full("tool", R[:50], raw[:50], NOISE, FitThresholds())
    # A 5° cone: condition cot(2.5°) ≈ 23, above calibrate's 10 (the library's own bound of
    # 100 would accept it).
    R5, raw5 = readings(5.0)
    with pytest.raises(NotIdentifiableError, match=r"condition number 2[0-9.]* > 10"):
        fit_full("handle", R5, raw5, NOISE, FitThresholds())
    fit_full("handle", R5, raw5, NOISE, FitThresholds(max_condition=100.0))


def test_the_declared_noise_comes_from_the_config_or_the_scenario() -> None:
    scenario = Scenario()
    noise = declared_noise(scenario, CalibrationConfig())
    assert noise["tool"].force == scenario.tool_sensor.noise_force
    config = CalibrationConfig.model_validate({"noise": {"tool": {"force": 0.1, "torque": 0.01}}})
    assert declared_noise(scenario, config)["tool"].force == 0.1
    silent = scenario.model_copy(update={"handle_sensor": SensorModel(noise_force=0.0)})
    with pytest.raises(ComanipError, match="handle sensor: its noise must be declared"):
        declared_noise(silent, CalibrationConfig())


def test_the_file_is_written_atomically_and_kept_unless_forced(tmp_path: Path) -> None:
    out = tmp_path / "cfg" / "params.json"
    write_atomically(out, {"tool": {"G": 1.0}}, force=False)
    assert json.loads(out.read_text()) == {"tool": {"G": 1.0}}
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # as open() makes it, not 0600
    with pytest.raises(FileExistsError):
        write_atomically(out, {"tool": {"G": 2.0}}, force=False)
    assert json.loads(out.read_text()) == {"tool": {"G": 1.0}}
    write_atomically(out, {"tool": {"G": 3.0}}, force=True)
    assert json.loads(out.read_text()) == {"tool": {"G": 3.0}}
    assert sorted(p.name for p in out.parent.iterdir()) == ["params.json"]  # no temp left
