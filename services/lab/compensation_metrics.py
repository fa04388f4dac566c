"""Experiment 1's numbers: the residuals of gravity and zero-drift compensation of sensor II
(definitions: :mod:`.metrics`).
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array
from comanip.errors import ParameterError
from comanip.tool_params import ToolParams

from .metrics_base import _NAN, _max_or_nan

# ---------------------------------------------------------------------------------------------
# Experiment 1: gravity and zero-drift compensation of sensor II


class CompensationMetrics(TypedDict):
    """Experiment 1; residual = compensated reading − true contact wrench (sensor frame).

    ``rms_*`` and ``max_*`` are over the readings at rest on the validation poses; ``moving_*``
    over the readings taken while the arm moves between them (the paper's Fig. 6 is taken while
    the posture changes), which hold the tool's inertial forces that Eq. (27) does not model.
    """

    n_samples: int
    rms_force_N: list[float]  # per axis x, y, z
    rms_torque_Nm: list[float]  # per axis x, y, z
    max_force_error_N: float  # largest |component| of a force residual
    max_torque_error_Nm: float  # largest |component| of a torque residual
    moving_measured: bool  # False: no reading while moving, every moving_* is NaN
    moving_n_samples: int
    moving_rms_force_N: list[float]  # per axis, over the readings while moving
    moving_rms_torque_Nm: list[float]
    moving_max_force_error_N: float
    moving_max_torque_error_Nm: float
    noise_force_N: float  # σ of the sensor's force noise per axis (the scenario's)
    noise_torque_Nm: float  # σ of the sensor's torque noise per axis
    identified: dict[str, float | list[float] | list[list[float]]]  # G, r, f0, tau0, coupling
    true: dict[str, float | list[float] | list[list[float]]]
    G_error_N: float  # identified − true
    r_error_m: list[float]
    f0_error_N: list[float]
    tau0_error_Nm: list[float]


def _residual(comp: npt.ArrayLike, true_contact: npt.ArrayLike | None, name: str) -> FloatArray:
    measured = as_array(comp, (-1, 6), name)
    if true_contact is None:
        return measured
    truth = as_array(true_contact, (measured.shape[0], 6), f"{name} true_contact")
    residual: FloatArray = measured - truth
    return residual


def compensation_metrics(
    comp: npt.ArrayLike,
    true_contact: npt.ArrayLike,
    noise_force: float,
    noise_torque: float,
    identified: ToolParams,
    true: ToolParams,
    *,
    moving_comp: npt.ArrayLike | None = None,
    moving_true_contact: npt.ArrayLike | None = None,
) -> CompensationMetrics:
    """Residuals of gravity and zero-drift compensation, Eq. (22)–(27), §6 experiment 1.

    Args:
        comp: Compensated readings of sensor II at rest on the validation poses, [f; τ] in the
            sensor frame [N, N·m], shape (N, 6).
        true_contact: The true contact wrench at the same samples, shape (N, 6) (zeros: no
            contact during calibration).
        noise_force: σ of the white force noise the sensor was given [N].
        noise_torque: σ of the white torque noise [N·m].
        identified: Parameters identified from the readings.
        true: The sim's truth (its offsets at the time that matters to the caller).
        moving_comp: Compensated readings taken while the arm moves between the poses, shape
            (M, 6); None or M = 0: none (``moving_measured`` False, ``moving_*`` NaN).
        moving_true_contact: Their true contact wrench, shape (M, 6); None: zeros.

    Returns:
        Per-axis RMS and largest residuals at rest and while moving, the noise, and identified
        vs true parameters.

    Raises:
        ParameterError: If there are no samples at rest or the noise is negative.
        ShapeError: If an array is not (N, 6) or not finite.
    """
    residual = _residual(comp, true_contact, "comp")
    if not residual.shape[0]:
        raise ParameterError("compensation_metrics: no samples, nothing to measure")
    if not (noise_force >= 0.0 and noise_torque >= 0.0):
        raise ParameterError(
            f"noise must be >= 0, got noise_force={noise_force}, noise_torque={noise_torque}"
        )
    moving = (
        np.zeros((0, 6))
        if moving_comp is None
        else _residual(moving_comp, moving_true_contact, "moving_comp")
    )
    rms = np.sqrt(np.mean(residual**2, axis=0))
    moving_rms = np.sqrt(np.mean(moving**2, axis=0)) if moving.size else np.full(6, _NAN)
    return CompensationMetrics(
        n_samples=int(residual.shape[0]),
        rms_force_N=rms[:3].tolist(),
        rms_torque_Nm=rms[3:].tolist(),
        max_force_error_N=float(np.max(np.abs(residual[:, :3]))),
        max_torque_error_Nm=float(np.max(np.abs(residual[:, 3:]))),
        moving_measured=bool(moving.size),
        moving_n_samples=int(moving.shape[0]),
        moving_rms_force_N=moving_rms[:3].tolist(),
        moving_rms_torque_Nm=moving_rms[3:].tolist(),
        moving_max_force_error_N=_max_or_nan(np.abs(moving[:, :3]).ravel()),
        moving_max_torque_error_Nm=_max_or_nan(np.abs(moving[:, 3:]).ravel()),
        noise_force_N=float(noise_force),
        noise_torque_Nm=float(noise_torque),
        identified=identified.to_dict(),
        true=true.to_dict(),
        G_error_N=identified.G - true.G,
        r_error_m=(identified.r - true.r).tolist(),
        f0_error_N=(identified.f0 - true.f0).tolist(),
        tau0_error_Nm=(identified.tau0 - true.tau0).tolist(),
    )
