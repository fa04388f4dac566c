"""How far a lab's set-up departs from the description the services are given: the bounds of
each kind of error (:class:`WorldTolerances`), each with its reason in its field's description,
and their table in ``docs/scenarios.md``. :mod:`.worlds` draws worlds within them.
"""

from __future__ import annotations

import annotated_types
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from comanip.scenario import (
    MAX_COM_OFFSET_M,
    MAX_MOUNT_OFFSET_M,
    MAX_MOUNT_ROTATION_DEG,
    MAX_RELATIVE_TOLERANCE,
    Arm,
    Rig,
)
from comanip.scenario_surface import Surface

Range = tuple[float, float]
"""A (low, high) bound pair."""


def _upper(model: type[BaseModel], field: str) -> float:
    """The ``le`` bound of a scenario field: one source of each limit."""
    for item in model.model_fields[field].metadata:
        if isinstance(item, annotated_types.Le) and isinstance(item.le, int | float):
            return float(item.le)
    raise TypeError(f"{model.__name__}.{field} has no upper bound")


#: Bounds the tolerances themselves must respect, from the scenario's own fields: beyond them
#: the drawn scenario would not be an error of the nominal rig.
_MAX_TOOL_LENGTH_MM = 1000.0 * _upper(Rig, "tool_length_offset")
_MAX_DELAY_MS = 1000.0 * _upper(Arm, "speedj_delay_s")
_MAX_LAG_MS = 1000.0 * _upper(Arm, "speedj_time_constant_s")
_MAX_SPRING_DAMPING_RATIO = _upper(Rig, "spring_damping_ratio")
_MAX_SURFACE_STIFFNESS_N_M = _upper(Surface, "stiffness")
_MAX_FRICTION = _upper(Surface, "friction")
_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def _relative(value: float, name: str) -> float:
    if not 0.0 <= value <= MAX_RELATIVE_TOLERANCE:
        raise ValueError(
            f"{name} = {value}: a tolerance must be in [0, {MAX_RELATIVE_TOLERANCE}]; over "
            f"{MAX_RELATIVE_TOLERANCE:.0%} the nominal description is not a description of "
            "that rig"
        )
    return value


def _within(value: float, bound: float, name: str, unit: str) -> float:
    if not 0.0 <= value <= bound:
        raise ValueError(
            f"{name} = {value} {unit}: a tolerance must be in [0, {bound}] {unit}; beyond it "
            "it is another rig, not an error of this one"
        )
    return value


#: Range tolerances: field → (lowest low, highest high, unit, why).
_RANGE_BOUNDS: dict[str, tuple[float, float, str, str]] = {
    "spring_damping_ratio": (0.0, _MAX_SPRING_DAMPING_RATIO, "", "a real spring is damped"),
    "noise_scale": (
        1.0 - MAX_RELATIVE_TOLERANCE,
        1.0 + MAX_RELATIVE_TOLERANCE,
        "",
        "over 50 % it is another sensor",
    ),
    "speedj_delay_ms": (0.0, _MAX_DELAY_MS, "ms", "the arm's dead time"),
    "speedj_lag_ms": (0.0, _MAX_LAG_MS, "ms", "the arm's lag"),
    "surface_stiffness_N_m": (0.0, _MAX_SURFACE_STIFFNESS_N_M, "N/m", "a solid surface"),
    "friction_kinetic": (0.0, _MAX_FRICTION, "", "a Coulomb coefficient"),
    "friction_static_ratio": (
        1.0,
        1.0 + MAX_RELATIVE_TOLERANCE,
        "",
        "μ_s ≥ μ_k, and over 50 % it is another material",
    ),
}
_POSITIVE_LOW = frozenset({"spring_damping_ratio", "surface_stiffness_N_m"})


class WorldTolerances(BaseModel):
    """How far a real set-up departs from its nominal description, one bound per kind of error.

    Symmetric tolerances (``±``) draw each component uniformly in [−bound, +bound]; ranges draw
    uniformly in [low, high]. A vector tolerance applies to each component (an offset of
    ±5 mm is ±5 mm on x, y and z). The sensor tolerances apply to both sensors, each drawn on
    its own. The defaults are what a lab with a machined rig, catalogue parts and two
    strain-gauge F/T sensors sees; each field's description gives its reason.

    Raises (on construction, as pydantic ``ValidationError`` naming the field):
        If a relative tolerance exceeds 50 %, a range is empty or reversed, or a bound lies
        beyond what :class:`~comanip.scenario.Scenario` accepts as an error of the rig.
    """

    model_config = _STRICT

    mass_rel: float = Field(
        0.10,
        description="Relative error of the tool's and the handle's mass, ± [-]: parts weighed "
        "without their cable and connector, or taken from CAD with catalogue densities, are "
        "off by up to 10 %.",
    )
    com_offset_mm: float = Field(
        5.0,
        description="Centre-of-mass offset of the tool and of the handle per axis, ± [mm]: "
        "CAD without cable, glue and screws, and a cable that hangs differently each day.",
    )
    tool_length_mm: float = Field(
        3.0,
        description="Tool length L, ± [mm]: a probe tip screwed in to a different depth, "
        "tip wear, and the stack of adapter plates measured with a calliper.",
    )
    spring_stiffness_rel: float = Field(
        0.20,
        description="Relative error of the spring stiffness k_s, ± [-]: catalogue compression "
        "springs quote their rate within ±10–15 %, and a spring that bends in its guide "
        "departs further.",
    )
    spring_damping_ratio: Range = Field(
        (0.1, 0.5),
        description="Damping ratio of the tool on its spring, range [-]: a guided probe is "
        "lightly damped by its bushing and grease, differently in each assembly.",
    )
    tool_sensor_mount_mm: float = Field(
        1.0,
        description="Sensor II's mounting offset per axis, ± [mm]: an adapter plate on the "
        "ISO 9409 flange with a centring spigot, stack heights from drawings.",
    )
    tool_sensor_mount_deg: float = Field(
        0.5,
        description="Sensor II's mounting rotation per roll-pitch-yaw angle, ± [deg]: the "
        "clocking set by one dowel pin in an oversize hole dominates.",
    )
    handle_sensor_mount_mm: float = Field(
        2.0,
        description="Sensor I's mounting offset per axis, ± [mm]: the handle sensor sits on a "
        "bolted side bracket, looser than the flange adapter.",
    )
    handle_sensor_mount_deg: float = Field(
        1.0,
        description="Sensor I's mounting rotation per angle, ± [deg]: the side bracket, "
        "aligned by eye before tightening.",
    )
    gain_error: float = Field(
        0.01,
        description="Relative gain error per channel, ± [-]: the 1 % of full scale that "
        "strain-gauge F/T datasheets give as measurement uncertainty.",
    )
    cross_talk: float = Field(
        0.005,
        description="Cross-axis coupling per off-diagonal entry, in fractions of full scale, "
        "± [-]: what remains of the coupling after the factory calibration matrix. The "
        "datasheets' 1 % of full scale bounds a channel's whole error, to which five other "
        "channels contribute: ±0.5 % each (uniform) gives a channel about 0.65 % RMS.",
    )
    noise_scale: Range = Field(
        (0.8, 1.5),
        description="Factor on the base scenario's noise σ of each sensor, range [-]: "
        "unit-to-unit spread below the datasheet's typical value, and up to 1.5 times it in "
        "a cell with motor drives and long sensor cables.",
    )
    offset_force_N: float = Field(
        2.0,
        description="Zero offset per force channel at t = 0, ± [N]: 1 % of a 200 N range, the "
        "preload of bolting the sensor on (calibration identifies it).",
    )
    offset_torque_Nm: float = Field(
        0.1,
        description="Zero offset per torque channel at t = 0, ± [N·m]: 1 % of a 10 N·m range.",
    )
    drift_force_N_s: float = Field(
        5e-4,
        description="Drift rate of each force channel's offset, ± [N/s]: 0.9 % of a 200 N "
        "range an hour, a strain-gauge sensor warming up in its first hour.",
    )
    drift_torque_Nm_s: float = Field(
        2.5e-5,
        description="Drift rate of each torque channel's offset, ± [N·m/s]: the same 0.9 % of "
        "a 10 N·m range an hour.",
    )
    speedj_delay_ms: Range = Field(
        (0.0, 8.0),
        description="Dead time of speedJ, range [ms]: a command waits for the UR's next "
        "control cycle, anywhere within one 125 Hz period.",
    )
    speedj_lag_ms: Range = Field(
        (5.0, 20.0),
        description="First-order lag of the joint velocity behind speedJ, range [ms]: what "
        "the acceleration limit and the joint servos give for small steps, arm to arm.",
    )
    surface_stiffness_N_m: Range = Field(
        (5e4, 2e5),
        description="Contact stiffness of the surface, range [N/m]: the same aluminium plate "
        "clamped on different fixtures and tables, a factor of two either side of 1e5 N/m.",
    )
    friction_kinetic: Range = Field(
        (0.04, 0.12),
        description="Kinetic friction μ_k of the PTFE-capped probe on the plate, range [-]: "
        "clean machined aluminium to a dusty or lightly oiled one.",
    )
    friction_static_ratio: Range = Field(
        (1.0, 1.5),
        description="Static over kinetic friction μ_s/μ_k, range [-]: PTFE barely sticks "
        "(1.0); a worn cap or a dusty plate sticks up to half again as hard.",
    )

    @field_validator("mass_rel", "spring_stiffness_rel", "gain_error", "cross_talk")
    @classmethod
    def _relative_bound(cls, value: float, info: ValidationInfo) -> float:
        return _relative(value, str(info.field_name))

    @field_validator("com_offset_mm")
    @classmethod
    def _com(cls, value: float) -> float:
        return _within(value, 1000.0 * MAX_COM_OFFSET_M, "com_offset_mm", "mm")

    @field_validator("tool_length_mm")
    @classmethod
    def _length(cls, value: float) -> float:
        return _within(value, _MAX_TOOL_LENGTH_MM, "tool_length_mm", "mm")

    @field_validator("tool_sensor_mount_mm", "handle_sensor_mount_mm")
    @classmethod
    def _mount_offset(cls, value: float, info: ValidationInfo) -> float:
        return _within(value, 1000.0 * MAX_MOUNT_OFFSET_M, str(info.field_name), "mm")

    @field_validator("tool_sensor_mount_deg", "handle_sensor_mount_deg")
    @classmethod
    def _mount_rotation(cls, value: float, info: ValidationInfo) -> float:
        return _within(value, MAX_MOUNT_ROTATION_DEG, str(info.field_name), "deg")

    @field_validator("offset_force_N", "offset_torque_Nm", "drift_force_N_s", "drift_torque_Nm_s")
    @classmethod
    def _non_negative(cls, value: float, info: ValidationInfo) -> float:
        if value < 0.0:
            raise ValueError(f"{info.field_name} = {value}: a tolerance is ≥ 0")
        return value

    @field_validator(*_RANGE_BOUNDS)
    @classmethod
    def _range_bound(cls, value: Range, info: ValidationInfo) -> Range:
        name = str(info.field_name)
        low, high, unit, why = _RANGE_BOUNDS[name]
        lo, hi = value
        unit = f" {unit}" if unit else ""
        if not (low <= lo <= hi <= high):
            raise ValueError(
                f"{name} = ({lo}, {hi}){unit}: need {low} ≤ low ≤ high ≤ {high}{unit} ({why})"
            )
        if name in _POSITIVE_LOW and lo <= 0.0:
            raise ValueError(f"{name} = ({lo}, {hi}){unit}: the low end must be > 0 ({why})")
        return value

    @model_validator(mode="after")
    def _friction(self) -> WorldTolerances:
        if self.friction_kinetic[1] * self.friction_static_ratio[1] > _MAX_FRICTION:
            raise ValueError(
                f"friction_kinetic × friction_static_ratio reaches over μ_s = {_MAX_FRICTION}"
            )
        return self


def tolerances_markdown() -> str:
    """The tolerances table of ``docs/scenarios.md``: each field, its default, its reason."""
    lines = ["| tolerance | default | what, unit and why |", "|---|---|---|"]
    defaults = WorldTolerances()
    for name, info in WorldTolerances.model_fields.items():
        value = getattr(defaults, name)
        ranged = isinstance(value, tuple)
        default = f"{value[0]:g} – {value[1]:g}" if ranged else f"± {value:g}"
        meaning = " ".join((info.description or "").replace("|", "\\|").split())
        lines.append(f"| `{name}` | {default} | {meaning} |")
    return "\n".join(lines) + "\n"
