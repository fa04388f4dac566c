"""The settings of hand guiding and of the DLS it goes through, as one pydantic model.

The controller is configured with them (:class:`ControllerConfig`), and the safety layer keeps
the same fields to predict the joint motion of the person's push at the workspace's edges
(:class:`SafetyConfig`); both settings classes inherit them from here, so the two have one
definition and one set of defaults (:mod:`comanip.gains`) and agree unless a lab sets one of
them on purpose.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from comanip import gains
from comanip.guiding import GuidingParams


class HandGuidingSettings(BaseModel):
    """Eq. (18)'s gains, deadbands and clamps, and Eq. (21)'s m and λ_max."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    K_h_force: float = Field(
        gains.K_H_FORCE, ge=0.0, description="Hand-guiding gain on force [m/(N·s)] (Eq. 18)."
    )
    K_h_torque: float = Field(
        gains.K_H_TORQUE, ge=0.0, description="Hand-guiding gain on torque [rad/(N·m·s)] (Eq. 18)."
    )
    force_deadband_N: float = Field(
        gains.FORCE_DEADBAND_N, ge=0.0, description="Handle force deadband [N]."
    )
    force_clamp_N: float = Field(gains.FORCE_CLAMP_N, gt=0.0, description="Handle force clamp [N].")
    torque_deadband_Nm: float = Field(
        gains.TORQUE_DEADBAND_NM, ge=0.0, description="Handle torque deadband [N·m]."
    )
    torque_clamp_Nm: float = Field(
        gains.TORQUE_CLAMP_NM, gt=0.0, description="Handle torque clamp [N·m]."
    )
    dls_m: float = Field(gains.DLS_M, gt=0.0, description="Manipulability threshold m (Eq. 21).")
    dls_lambda_max: float = Field(gains.DLS_LAMBDA_MAX, gt=0.0, description="λ_max of Eq. 21.")

    def guiding_params(self) -> GuidingParams:
        """The library's :class:`~comanip.guiding.GuidingParams` of these settings."""
        kf, kt = self.K_h_force, self.K_h_torque
        return GuidingParams(
            K_h=(kf, kf, kf, kt, kt, kt),
            force_deadband=self.force_deadband_N,
            force_clamp=self.force_clamp_N,
            torque_deadband=self.torque_deadband_Nm,
            torque_clamp=self.torque_clamp_Nm,
        )
