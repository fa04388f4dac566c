"""Scenarios: everything about a simulated run that the controller is not told.

A :class:`Scenario` describes the world of one simulated run: the surface (unknown to the
controller), the tool (the sim's truth, which identification must recover), the sensors' offsets,
drift and noise, the initial pose and misalignment, the simulated operator's path, and the
settings handed to the control services (force setpoint, safe region, θ_r). It is validated by
pydantic and read from TOML; every field is documented in ``docs/scenarios.md``.

Only pure data lives here: the sim builds MuJoCo from it, the experiment runner derives the
services' settings from it.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from comanip.tool import ToolDescription

Vector3 = tuple[float, float, float]
Vector6 = tuple[float, float, float, float, float, float]
_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

#: The UR5 joint angles [rad] where every default scenario starts: tool pointing straight down,
#: well away from singularities (comanip.model.Q_HOME).
Q_START: Vector6 = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)


class Surface(BaseModel):
    """The environment the tool touches; rigid, unknown to the controller.

    A ``plane`` passes through ``position`` with its normal tilted by ``angle_deg`` from world +z
    about world ``tilt_axis``. A ``cylinder`` (axis along world ``tilt_axis``) or a ``sphere`` of
    ``radius`` is centred at ``position``; the tool touches its outside. ``none`` is free space.
    """

    model_config = _STRICT

    type: Literal["plane", "cylinder", "sphere", "none"] = Field(
        "plane", description="Shape of the surface."
    )
    position: Vector3 = Field(
        (0.49, 0.11, 0.20),
        description="A point on the plane, or the centre of a cylinder/sphere, world frame [m].",
    )
    angle_deg: float = Field(
        0.0, ge=-60.0, le=60.0, description="Tilt of the plane's normal from world +z [deg]."
    )
    tilt_axis: Literal["x", "y"] = Field(
        "y", description="World axis the plane is tilted about; the cylinder's axis."
    )
    radius: float = Field(0.3, gt=0.0, description="Radius of a cylinder or sphere [m].")
    friction: float = Field(
        0.1, ge=0.0, le=2.0, description="Coulomb friction coefficient tool/surface [-]."
    )
    remove_at_s: float | None = Field(
        None,
        gt=0.0,
        description="Sim time at which the surface vanishes, as if pulled away mid-contact "
        "(the contact-loss test) [s]; None: never.",
    )


class SensorModel(BaseModel):
    """How one simulated F/T sensor departs from the truth (§4: f = f₀ + f_g + f_c)."""

    model_config = _STRICT

    offset: Vector6 = Field(
        (0.0,) * 6, description="Zero-drift offset [f₀; τ₀] at t = 0, sensor frame [N, N·m]."
    )
    drift_rate: Vector6 = Field(
        (0.0,) * 6,
        description="Slow linear drift of the offset, [N/s, N·m/s] (temperature, §4).",
    )
    noise_force: float = Field(
        0.05, ge=0.0, description="Standard deviation of white force noise per axis [N]."
    )
    noise_torque: float = Field(
        0.002, ge=0.0, description="Standard deviation of white torque noise per axis [N·m]."
    )
    rate_hz: float = Field(200.0, gt=0.0, le=10000.0, description="Sample rate [Hz] (paper: 200).")


#: Highest frequency of the person's tremor band [Hz]: physiological tremor is at 8–12 Hz and a
#: person's voluntary motion below ~10 Hz; 50 Hz keeps the band far below the physics step's
#: Nyquist frequency (250 Hz at the largest physics_dt).
MAX_TREMOR_HZ = 50.0
#: Highest frequency of the slow wander of the hand's impedance [Hz]: slow against the tremor
#: and the hand's own motion (co-contraction changes over seconds).
MAX_IMPEDANCE_WANDER_HZ = 2.0


def _band(value: tuple[float, float], name: str, high_limit: float, closed: bool) -> None:
    low, high = value
    top_ok = high <= high_limit if closed else high < high_limit
    if not (0.0 < low < high and top_ok):
        bound = "≤" if closed else "<"
        raise ValueError(
            f"{name}: must be (low, high) with 0 < low < high {bound} {high_limit:g} Hz, "
            f"got {value}"
        )


class Operator(BaseModel):
    """The simulated person: a hand pulling the handle grip so the watched point follows a path.

    The target moves along ``path`` at ``speed`` starting at ``start_s``; the hand holds the grip,
    a point ``grip_offset`` from the handle frame {C1}, so a pull also twists the handle about the
    sensor (the force/torque coupling of §6, experiment 3). The person corrects what they saw
    ``reaction_delay_s`` ago, trembles at 8–12 Hz, stiffens and relaxes the arm slowly, and
    cannot push harder than ``max_force_N``; they know nothing of the safe region or the
    robot's weights (``services/sim/operator.py``).
    """

    model_config = _STRICT

    path: Literal["none", "circle", "line", "back_and_forth"] = Field(
        "none", description="Path of the hand's target; none: the hand is off the handle."
    )
    centre: Vector3 | None = Field(
        None,
        description="Circle centre, line start, or back-and-forth midpoint, world [m]; "
        "None: the contact point at the start.",
    )
    radius: float = Field(0.05, gt=0.0, description="Circle radius [m].")
    direction: Vector3 = Field(
        (1.0, 0.0, 0.0), description="Line / back-and-forth direction, world (normalised)."
    )
    length: float = Field(
        0.1, gt=0.0, description="Line length, or half-amplitude of back-and-forth [m]."
    )
    speed: float = Field(0.02, gt=0.0, le=0.25, description="Target speed along the path [m/s].")
    start_s: float = Field(1.0, ge=0.0, description="When the hand starts moving [s].")
    stiffness: float = Field(
        400.0,
        gt=0.0,
        description="Hand stiffness toward the target, its mean over the run (it wanders by "
        "impedance_variation) [N/m] (arm-held grip).",
    )
    damping: float = Field(
        20.0,
        ge=0.0,
        description="Hand damping, its mean over the run (it wanders with the stiffness) [N·s/m].",
    )
    grip_offset: Vector3 = Field(
        (0.0, 0.0, 0.03),
        description="Where the hand holds, from the handle frame {C1}, in {C1} [m].",
    )
    watch: Literal["tip", "grip"] = Field(
        "tip",
        description="What the person steers by eye: tip: the spring pulls the grip by the tool "
        "tip's error to the path (the paper's visual feedback, §6 exp. 3); grip: toward the "
        "path carried by the start grip-to-tip offset, blind to the tool turning.",
    )
    reaction_delay_s: float = Field(
        0.2,
        ge=0.0,
        le=1.0,
        description="Reaction delay: the hand corrects the watched point's error to the path "
        "as the person saw the tool this long ago (the path, the intention, is not delayed); "
        "rounded to whole physics steps [s] (people: 0.15–0.25 s).",
    )
    tremor_N: float = Field(
        0.3,
        ge=0.0,
        le=5.0,
        description="Physiological tremor of the hand force: its RMS per world axis, on all "
        "three axes [N] (a few tenths of a newton).",
    )
    tremor_band_hz: tuple[float, float] = Field(
        (8.0, 12.0),
        description="Band (low, high) of the tremor, 0 < low < high < 50 Hz; physiological "
        "tremor is at 8–12 Hz [Hz].",
    )
    impedance_variation: float = Field(
        0.3,
        ge=0.0,
        lt=1.0,
        description="How far the hand's stiffness and damping wander from their means over "
        "the run, as a fraction: both scale by 1 + a·m(t), |m| ≤ 1, m slow (co-contraction) "
        "[-].",
    )
    impedance_band_hz: tuple[float, float] = Field(
        (0.1, 0.5),
        description="Band (low, high) of that slow wander, 0 < low < high ≤ 2 Hz [Hz].",
    )
    max_force_N: float = Field(
        60.0,
        gt=0.0,
        le=300.0,
        description="Largest hand force a person applies: |f| of spring and tremor together is "
        "scaled down to it, its direction kept [N] (a brief one-handed push: 50–100 N).",
    )

    @field_validator("tremor_band_hz")
    @classmethod
    def _tremor_band(cls, value: tuple[float, float]) -> tuple[float, float]:
        _band(value, "tremor_band_hz", MAX_TREMOR_HZ, closed=False)
        return value

    @field_validator("impedance_band_hz")
    @classmethod
    def _impedance_band(cls, value: tuple[float, float]) -> tuple[float, float]:
        _band(value, "impedance_band_hz", MAX_IMPEDANCE_WANDER_HZ, closed=True)
        return value


class Region(BaseModel):
    """The safe region handed to the safety service (experiment 4: an annulus)."""

    model_config = _STRICT

    type: Literal["annulus", "box", "sphere", "none"] = Field("none", description="Shape.")
    centre: Vector3 | None = Field(
        None, description="Axis point / centre, world [m]; None: the contact point at the start."
    )
    axis: Vector3 = Field((0.0, 0.0, 1.0), description="Annulus axis direction, world.")
    r_in: float = Field(0.03, ge=0.0, description="Annulus inner radius [m].")
    r_out: float = Field(0.09, gt=0.0, description="Annulus outer radius, or sphere radius [m].")
    half_extents: Vector3 = Field((0.1, 0.1, 0.1), description="Box half extents [m].")

    @model_validator(mode="after")
    def _radii(self) -> Region:
        if self.type == "annulus" and not self.r_out > self.r_in:
            raise ValueError(f"r_out ({self.r_out}) must exceed r_in ({self.r_in})")
        return self


class Task(BaseModel):
    """What the control services are told: the only part of a scenario they may know."""

    model_config = _STRICT

    force_setpoint: float = Field(
        6.0, ge=5.0, le=20.0, description="Contact force setpoint f_d [N] (design: 5–20 N)."
    )
    theta_r_deg: float = Field(
        0.0, ge=0.0, lt=90.0, description="Safe cone half-angle θ_r about the normal [deg]."
    )
    region: Region = Field(default_factory=Region, description="Safe region.")
    approach: bool = Field(
        False,
        description="Out of contact, move along the tool axis toward the (unknown) surface "
        "(experiment 2, no person).",
    )


class Scenario(BaseModel):
    """One simulated run."""

    model_config = _STRICT

    name: str = Field("custom", description="Label written into the report.")
    duration_s: float = Field(10.0, gt=0.0, le=600.0, description="Simulated time [s].")
    robot_rate_hz: Annotated[float, Field(gt=0.0, le=1000.0)] = Field(
        125.0, description="Robot control rate [Hz]: 125 CB3, 500 e-Series."
    )
    physics_dt: float = Field(
        0.001, gt=0.0, le=0.002, description="MuJoCo time step [s] (a divisor of the periods)."
    )
    seed: int = Field(
        0, ge=0, description="Seed of the sensors' noise and of the simulated person (own streams)."
    )
    q0: Vector6 = Field(Q_START, description="Initial joint angles [rad].")
    misalignment_deg: float = Field(
        0.0, ge=0.0, le=45.0, description="Initial tilt of the tool axis from straight down [deg]."
    )
    tool: ToolDescription = Field(
        default_factory=ToolDescription.default, description="The true end structure."
    )
    surface: Surface = Field(default_factory=Surface, description="The unknown environment.")
    handle_sensor: SensorModel = Field(
        default_factory=SensorModel, description="Sensor I (handle) imperfections."
    )
    tool_sensor: SensorModel = Field(
        default_factory=SensorModel, description="Sensor II (tool) imperfections."
    )
    operator: Operator = Field(default_factory=Operator, description="The simulated person.")
    task: Task = Field(default_factory=Task, description="What the controller is told.")

    @model_validator(mode="after")
    def _rates(self) -> Scenario:
        ticks = (1.0 / self.robot_rate_hz) / self.physics_dt
        if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
            raise ValueError(
                f"physics_dt ({self.physics_dt} s) must divide the robot period "
                f"({1.0 / self.robot_rate_hz} s)"
            )
        return self
