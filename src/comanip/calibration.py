"""Accepting a calibration of the two F/T sensors, Eq. (22)–(27): the fits and the refusals.

Sensor II (tool) is fitted in full, G, r, f0 and tau0 by :func:`comanip.identification.identify`,
with the spring compliance 1/k_s of the tool description (the tool sags on its spring).

Sensor I (handle) needs its offsets only (the paper, §4). "Offsets only" here means the handle's
weight and centre of mass are known (the tool description: by design or by weighing) and only
f0, tau0 are identified: the mean of the readings after their known gravity wrench is removed
(:func:`~comanip.identification.identify_offsets` on the corrected readings). That is exact in every
pose, where a plain mean reading would carry the handle's weight as an offset valid in one pose
only. A wrong handle description shows as residuals far above the noise, and is refused;
``method="full"`` identifies the handle's G and r as well.

A fit is refused (nothing is to be written) when

* the poses do not determine the parameters: :class:`~comanip.errors.NotIdentifiableError` from
  ``identify``, whose message says what is undetermined and which poses to add. The condition
  number bound is :data:`DEFAULT_MAX_CONDITION` = 10 here, stricter than the library's 100: for
  gravity directions on a cone of half-angle α the force regressor's condition is cot(α/2), so 10
  asks for α ≥ 11.4°; the default plan (45° cone) gives 2.4, and a fit near the bound has standard
  errors about four times those of the default plan's;
* the residual RMS of any axis exceeds :data:`DEFAULT_MAX_RESIDUAL_RATIO` = 3 times the noise σ
  the user declares for that sensor: a correct model leaves residuals of RMS σ (to within a few
  per cent with hundreds of readings), so 3 σ leaves room for coloured noise, quantisation and a
  slow drift during the run, while a touch on the tool, a loose cable, a wrong handle mass or
  rotations of the wrong frame give residuals of tens of σ.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from comanip._typing import FloatArray, as_array
from comanip.compensation import gravity_wrench
from comanip.errors import ComanipError, NotIdentifiableError
from comanip.identification import Identification, Residuals, identify, identify_offsets
from comanip.tool_params import ToolParams

#: Largest condition number of either regressor accepted by a calibration (see module docstring).
DEFAULT_MAX_CONDITION = 10.0
#: Largest residual RMS of an axis, in units of the declared noise σ (see module docstring).
DEFAULT_MAX_RESIDUAL_RATIO = 3.0

FitMethod = Literal["full", "offsets"]
AXES = ("fx", "fy", "fz", "tx", "ty", "tz")


class CalibrationRejectedError(ComanipError):
    """A fit exists but is not trusted: its residuals are far above the declared noise."""


class SensorNoise(BaseModel):
    """The noise a user declares for one sensor: σ of one reading's component."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    force: float = Field(gt=0.0, description="σ of one force component [N].")
    torque: float = Field(gt=0.0, description="σ of one torque component [N·m].")


class FitThresholds(BaseModel):
    """When a calibration is refused."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    max_condition: float = Field(
        DEFAULT_MAX_CONDITION, gt=1.0, description="Largest regressor condition number [-]."
    )
    max_residual_ratio: float = Field(
        DEFAULT_MAX_RESIDUAL_RATIO, gt=1.0, description="Largest residual RMS / declared σ [-]."
    )
    estimate_mount: bool = Field(
        True,
        description="Full fits also identify the sensor's mounting rotation (Wahba; "
        "docs/choices.md); False: the sensor sits exactly as the tool description says.",
    )
    estimate_coupling: bool = Field(
        False,
        description="Full fits also identify how the sensor's gains and cross-talk act on its "
        "load's weight (comanip.coupling). It needs gravity directions at two tilts: the "
        "8-pose cone of comanip calibrate --sim has one (refused, condition 17 > "
        "max_condition); experiment 1's path has 15-56 degrees. False: -G [I; [r]x] alone.",
    )


@dataclass(frozen=True)
class SensorFit:
    """One sensor's accepted or candidate fit.

    Attributes:
        sensor: ``"tool"`` or ``"handle"``.
        method: ``full`` (G, r, f0, tau0) or ``offsets`` (f0, tau0 with G, r known).
        identification: Parameters, residuals, standard errors.
        noise: The declared noise the residuals are judged against.
    """

    sensor: str
    method: FitMethod
    identification: Identification
    noise: SensorNoise

    @property
    def params(self) -> ToolParams:
        return self.identification.params

    @property
    def residuals(self) -> Residuals:
        return self.identification.residuals

    @property
    def rms(self) -> FloatArray:
        """Residual RMS per axis fx..tz [N, N·m], shape (6,)."""
        return np.concatenate([self.residuals.rms_force, self.residuals.rms_torque])

    @property
    def residual_ratios(self) -> FloatArray:
        """Residual RMS per axis over the declared σ [-], shape (6,)."""
        sigma = np.array([self.noise.force] * 3 + [self.noise.torque] * 3)
        ratios: FloatArray = self.rms / sigma
        return ratios


def _renamed(sensor: str, exc: NotIdentifiableError) -> NotIdentifiableError:
    return NotIdentifiableError(f"{sensor} sensor: {exc}")


def fit_full(
    sensor: str,
    rotations: npt.ArrayLike,
    raw: npt.ArrayLike,
    noise: SensorNoise,
    thresholds: FitThresholds,
    spring_compliance: float = 0.0,
) -> SensorFit:
    """G, r, f0, tau0 of one sensor from readings at rest (Eq. 27 by least squares).

    Args:
        sensor: Its name, for messages.
        rotations: R_world_sensor of each reading, (N, 3, 3).
        raw: The readings [N, N·m], (N, 6).
        noise: Declared noise.
        thresholds: Condition bound (the residual bound is :func:`check_fit`'s).
        spring_compliance: 1/k_s of the load's spring [m/N] (0: rigid).

    Raises:
        NotIdentifiableError: The poses do not determine the parameters (message names the
            sensor and what to add).
    """
    try:
        result = identify(
            rotations,
            raw,
            max_condition=thresholds.max_condition,
            spring_compliance=spring_compliance,
            estimate_mount=thresholds.estimate_mount,
            estimate_coupling=thresholds.estimate_coupling,
        )
    except NotIdentifiableError as exc:
        raise _renamed(sensor, exc) from exc
    return SensorFit(sensor, "full", result, noise)


def fit_offsets(
    sensor: str,
    rotations: npt.ArrayLike,
    raw: npt.ArrayLike,
    load: ToolParams,
    noise: SensorNoise,
) -> SensorFit:
    """f0, tau0 of one sensor whose load (G, r) is known: mean reading less its gravity wrench.

    Args:
        sensor: Its name, for messages.
        rotations: R_world_sensor of each reading, (N, 3, 3).
        raw: The readings [N, N·m], (N, 6).
        load: The known load; its f0, tau0 are ignored.
        noise: Declared noise.

    Raises:
        NotIdentifiableError: With fewer than 2 readings.
    """
    W = as_array(raw, (-1, 6), "raw")
    known = ToolParams(G=load.G, r=load.r, f0=np.zeros(3), tau0=np.zeros(3))
    corrected = W - gravity_wrench(as_array(rotations, (len(W), 3, 3), "rotations"), known)
    try:
        offsets = identify_offsets(corrected)
    except NotIdentifiableError as exc:
        raise _renamed(sensor, exc) from exc
    params = ToolParams(
        G=load.G,
        r=load.r,
        f0=offsets.params.f0,
        tau0=offsets.params.tau0,
        spring_compliance=load.spring_compliance,
    )
    return SensorFit(sensor, "offsets", Identification(params, offsets.residuals), noise)


def check_fit(fit: SensorFit, thresholds: FitThresholds) -> None:
    """Raise :class:`CalibrationRejectedError` if any axis's residual RMS is too far above σ."""
    ratios = fit.residual_ratios
    bad = [
        f"{axis} {rms:.4g} ({ratio:.1f} σ)"
        for axis, rms, ratio in zip(AXES, fit.rms, ratios, strict=True)
        if ratio > thresholds.max_residual_ratio
    ]
    if not bad:
        return
    hint = (
        " The known handle load may be wrong: measure it, or fit it with the full method."
        if fit.method == "offsets"
        else ""
    )
    raise CalibrationRejectedError(
        f"{fit.sensor} sensor: residual RMS above {thresholds.max_residual_ratio:g} × the declared "
        f"noise (σ = {fit.noise.force:g} N, {fit.noise.torque:g} N·m) on {', '.join(bad)}: the "
        f"readings do not fit the model f = f0 + f_g. Was something touching the tool or handle, "
        f"a cable pulling, the arm not at rest, or the declared noise too low?{hint}"
    )


def params_document(fits: Mapping[str, SensorFit]) -> dict[str, Any]:
    """The parameter file sensor_io loads: ``{sensor: ToolParams.to_dict()}``."""
    return {sensor: fit.params.to_dict() for sensor, fit in fits.items()}
