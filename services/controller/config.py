"""The controller service's settings: the control law's gains, limits, the touch, the probe and
the lift-off, validated once at start (``docs/interfaces.md`` lists every field)."""

from __future__ import annotations

import math
from typing import Literal, Self

from pydantic import ConfigDict, Field, model_validator

from comanip import gains
from comanip.control_law import ControlLawParams
from comanip.force_ceiling import default_ceiling
from comanip.force_control import ForceGains
from comanip.guiding_settings import HandGuidingSettings
from comanip.probe import ProbeParams
from comanip.tool import ToolDescription
from comanip.touch import TouchParams

Vec6 = tuple[float, float, float, float, float, float]


class ControllerConfig(HandGuidingSettings):
    """Settings of the control law (units on every field)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    tool: ToolDescription = Field(default_factory=ToolDescription.default)
    clock: Literal["realtime", "lockstep"] = Field("realtime", description="Clock mode.")
    setpoint_N: float = Field(6.0, ge=0.0, le=20.0, description="Contact force f_d [N].")
    force_ceiling_N: float | None = Field(
        None,
        gt=0.0,
        description="Contact-force ceiling [N]: above it the controller stops, holds and "
        "latches contact_force_ceiling (docs/faults.md); None: max(2 f_d, f_d + 10 N).",
    )
    approach_speed: float = Field(
        0.0, ge=0.0, le=0.05, description="Speed along the tool axis out of contact [m/s]."
    )
    K_t: float = Field(
        gains.K_T,
        ge=0.0,
        le=0.01,
        description="Tangential contact admittance [m/(N·s)] (not in the paper; see "
        "docs/choices.md); 0 disables.",
    )
    stiffest_contact_N_m: float = Field(
        1e6,
        ge=0.0,
        le=1e8,
        description="The stiffest contact the force gain is scheduled for [N/m]: the gain "
        "scales with the compliance along n (comanip.control_law.compliance_schedule); 0: none.",
    )
    lift_off_N: float = Field(
        15.0,
        ge=0.0,
        description="A pull of the handle away from the surface, along n, above this lifts the "
        "tool off (comanip.lift_off; not in the paper) [N]; 0: never.",
    )
    lift_off_hold_s: float = Field(0.2, ge=0.0, description="For this long [s].")
    lift_off_speed: float = Field(
        0.01, gt=0.0, le=0.05, description="Retraction speed along n while lifting [m/s]."
    )
    K_q: Vec6 = Field((gains.K_Q,) * 6, description="Joint drive gains of Eq. 9 [N·m·s/rad].")
    K_p: float = Field(
        gains.K_P, ge=0.0, description="Force gain K_p of Eq. 17 on every axis [-] (C_y has units)."
    )
    K_d: float = Field(
        gains.K_D,
        ge=0.0,
        description="Force derivative gain K_d of Eq. 17 [s]; 0: P-only, measured in "
        "docs/choices.md.",
    )
    max_normal_speed: float = Field(
        gains.MAX_NORMAL_SPEED, gt=0.0, description="Speed along n in contact [m/s]."
    )
    max_tcp_speed: float = Field(
        gains.MAX_TCP_SPEED, gt=0.0, description="Contact point speed [m/s]."
    )
    qd_max: float = Field(gains.QD_MAX, gt=0.0, description="Joint speed limit [rad/s].")
    qdd_max: float = Field(gains.QDD_MAX, gt=0.0, description="Joint acceleration limit [rad/s²].")
    stale_periods: float = Field(
        3.0, gt=0.0, description="An input older than this many robot periods is stale."
    )
    measure_lever: bool = Field(
        True,
        description="Correct the lever to the contact point by the one the contact torque "
        "measures (not in the paper; docs/choices.md); False: L − δx of Eq. 3 alone.",
    )
    touch_fraction: float = Field(
        0.5,
        gt=0.0,
        le=1.0,
        description="A new contact is pressed at this fraction of setpoint_N until the tool is "
        "aligned with the normal, then ramped to it (comanip.touch; not in the paper; "
        "docs/choices.md); 1: setpoint_N from the first touch.",
    )
    touch_align_deg: float = Field(
        2.0, gt=0.0, lt=90.0, description="Aligned: within this angle of the normal [deg]."
    )
    touch_timeout_s: float = Field(
        3.0, gt=0.0, description="Pressed anyway this long after the touch [s]."
    )
    touch_press_rate_N_s: float = Field(
        10.0,
        gt=0.0,
        description="Ramp of the setpoint from the touch to setpoint_N [N/s] (docs/choices.md).",
    )
    probe_stroke_m: float = Field(
        0.003,
        ge=0.0,
        le=0.02,
        description="Once a new contact's force has settled on the touch, the tip slides this "
        "far out and back along probe_axis, orientation and setpoint held, so that sensor_io "
        "measures the normal free of static friction (comanip.probe; not in the paper; "
        "docs/choices.md); 0: no probe.",
    )
    probe_speed_m_s: float = Field(
        0.005, gt=0.0, le=0.05, description="The probe stroke's speed [m/s]."
    )
    probe_start_angle_deg: float = Field(
        3.0,
        gt=0.0,
        description="The stroke waits until the tool is within this of the estimated normal "
        "[deg] (inf: it does not), or probe_aligned_by_s after the touch: the torque's reading "
        "across the axis errs by the lever's tolerance times the tilt (docs/choices.md).",
    )
    probe_aligned_by_s: float = Field(
        1.5, ge=0.0, description="The longest the stroke waits for that alignment [s]."
    )
    probe_axis: tuple[float, float, float] = Field(
        (1.0, 0.0, 0.0),
        description="The probe stroke's direction, world axes, before its projection on the "
        "tangent plane (normalised; within 6 degrees of the normal: no probe).",
    )
    input_lag_periods: int = Field(
        0,
        ge=0,
        le=2,
        description="Realtime: answer a state with wrenches and safety command computed for a "
        "state up to this many periods older (0: wait for the state's own).",
    )

    def probe_params(self) -> ProbeParams:
        return ProbeParams(
            stroke=self.probe_stroke_m,
            speed=self.probe_speed_m_s,
            timeout=self.touch_timeout_s,
            start_angle=math.radians(self.probe_start_angle_deg),
            aligned_by=self.probe_aligned_by_s,
        )

    def touch_params(self) -> TouchParams:
        return TouchParams(
            touch_fraction=self.touch_fraction,
            align_deg=self.touch_align_deg,
            timeout_s=self.touch_timeout_s,
            press_rate=self.touch_press_rate_N_s,
        )

    @property
    def ceiling_N(self) -> float:
        """The contact-force ceiling in force [N]: ``force_ceiling_N`` or the default."""
        if self.force_ceiling_N is not None:
            return self.force_ceiling_N
        return default_ceiling(self.setpoint_N)

    @model_validator(mode="after")
    def _check_ceiling(self) -> Self:
        if self.force_ceiling_N is not None and self.force_ceiling_N <= self.setpoint_N:
            raise ValueError("force_ceiling_N: must be above the setpoint setpoint_N")
        return self

    @model_validator(mode="after")
    def _check_lag(self) -> Self:
        if self.input_lag_periods > 0 and self.clock == "lockstep":
            raise ValueError("input_lag_periods: lockstep answers each state with its own inputs")
        if self.input_lag_periods >= self.stale_periods:
            raise ValueError("input_lag_periods: must be below stale_periods")
        return self

    def law_params(self) -> ControlLawParams:
        return ControlLawParams(
            K_q=self.K_q,
            force_gains=ForceGains(K_p=(self.K_p,) * 6, K_d=(self.K_d,) * 6),
            guiding=self.guiding_params(),
            setpoint=self.setpoint_N,
            dls_m=self.dls_m,
            dls_lambda_max=self.dls_lambda_max,
            approach_speed=self.approach_speed,
            K_t=self.K_t,
            stiffest_contact=self.stiffest_contact_N_m,
            spring_stiffness=self.tool.spring_stiffness,
            max_normal_speed=self.max_normal_speed,
            max_tcp_speed=self.max_tcp_speed,
            qd_max=self.qd_max,
            qdd_max=self.qdd_max,
        )
