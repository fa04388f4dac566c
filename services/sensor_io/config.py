"""Settings of sensor_io's logic: the filter, the contact thresholds, the tool description."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from comanip.tool import ToolDescription


class SensorIOConfig(BaseModel):
    """Settings of the sensor_io logic."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    tool: ToolDescription = Field(default_factory=ToolDescription.default)
    sensor_rate_hz: float = Field(200.0, gt=0.0, description="Raw sample rate [Hz].")
    filter_cutoff_hz: float = Field(
        5.0, gt=0.0, description="Low-pass cut-off (§3.2) [Hz]; see docs/choices.md."
    )
    normal_cutoff_hz: float = Field(
        1.0,
        gt=0.0,
        description="Low-pass cut-off of the force whose direction is the normal n (Eq. 28) "
        "[Hz]; see docs/choices.md.",
    )
    clock: Literal["realtime", "lockstep"] = Field(
        "realtime",
        description="realtime: a sensor whose newest reading is older (receive clock) than "
        "raw_timeout_periods robot periods, or 3 of its own sample periods if longer, is not "
        "published, so the controller holds; lockstep: readings come with their tick.",
    )
    raw_timeout_periods: float = Field(
        3.0, gt=0.0, description="Largest age of a sensor's newest reading, in robot periods."
    )
    sliding_normal: bool = Field(
        True,
        description="While the tip slides, take out of the force whose direction is the normal "
        "its component along the tip's travel, the kinetic friction (not in the paper; "
        "docs/choices.md).",
    )
    sliding_window_s: float = Field(
        0.5, gt=0.0, description="Time over which the tip's travel gives its direction [s]."
    )
    sliding_distance_m: float = Field(
        0.001,
        gt=0.0,
        description="Travel within sliding_window_s above which the tip counts as sliding [m].",
    )
    sliding_speed_m_s: float = Field(
        0.002,
        gt=0.0,
        description="And its speed over the last 0.05 s, above which it is sliding now [m/s].",
    )
    sliding_lever_tolerance_m: float = Field(
        0.005,
        ge=0.0,
        description="The nominal tip's travel that a turn of the tool by θ causes without any "
        "sliding, this lever error times θ, is not counted as sliding [m] (docs/choices.md).",
    )
    sliding_slope: bool = Field(
        False,
        description="The direction of travel is the tip's least-squares velocity over "
        "sliding_window_s where it is within 15 degrees of the chord (comanip.path_tangent."
        "WindowSlope; docs/choices.md); False: the chord.",
    )
    sliding_fit: bool = Field(
        False,
        description="The direction of travel is the slope of a quadratic fit to the tip's path "
        "over sliding_window_s (comanip.path_tangent; docs/choices.md); False: the chord.",
    )
    sliding_fit_age_s: float = Field(
        0.125, ge=0.0, description="The fit's slope is taken this long before its end [s]."
    )
    stroke_normal: bool = Field(
        True,
        description="Where the tip stops after sliding out and back along one line, hold the "
        "normal fitted to both legs' force directions, u = a + b s + c σ: the friction c flips "
        "sign with the travel, the normal does not (comanip.stroke_normal; docs/choices.md); "
        "False: the sliding normal of the last leg.",
    )
    stroke_length_m: float = Field(
        0.0005,
        gt=0.0,
        description="Length along the line that each leg's settled sliding samples must cover [m].",
    )
    stroke_torque: bool = Field(
        True,
        description="The stroke normal's part across the tool axis from the torque, (τ × z) / "
        "(L − r − δx): a ball tip is pushed through its centre on the axis, and the torque "
        "channels' coupling from the push is far smaller than the force channels' "
        "(comanip.stroke_normal); False for a tool that touches with a face.",
    )
    hold_radius_m: float = Field(
        0.003,
        gt=0.0,
        description="When the tip stops sliding, the normal measured while it slid is kept "
        "while the tip stays this close to where it was measured [m].",
    )
    friction_cone_deg: float = Field(
        10.0,
        ge=0.0,
        lt=90.0,
        description="The normal is kept within this angle of the filtered force, atan of the "
        "largest friction expected (comanip.friction_cone; not in the paper); 0: not kept.",
    )
    contact_on_N: float = Field(1.0, gt=0.0, description="|f| above which contact begins [N].")
    contact_off_N: float = Field(0.5, gt=0.0, description="|f| below which contact ends [N].")
    fault_fraction: float = Field(
        0.9, gt=0.0, le=1.0, description="Fraction of the sensor range that faults [-]."
    )
