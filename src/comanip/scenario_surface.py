"""The surface of a simulated run, unknown to the controller: its geometry (a plane, a sphere,
a cylinder, a bowl, a heightfield, an edge, bumps) and its material (stiffness, damping,
static and kinetic friction). A field of :class:`~comanip.scenario.Scenario`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Vector3 = tuple[float, float, float]
_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Bump(BaseModel):
    """A small sphere on the surface, of its own material: a stiff obstacle in the tool's way
    (the contact-force ceiling's test)."""

    model_config = _STRICT

    position: Vector3 = Field(description="Centre of the bump's sphere, world frame [m].")
    radius: float = Field(0.005, gt=0.0, le=0.05, description="Radius of the bump [m].")
    stiffness: float = Field(
        1e5, gt=0.0, le=1e7, description="Contact stiffness of the bump's material [N/m]."
    )
    damping: float | None = Field(
        None, ge=0.0, le=1e5, description="Its damping [N·s/m]; None: critically damped."
    )


SurfaceType = Literal["plane", "cylinder", "sphere", "bowl", "trough", "waves", "none"]


class Surface(BaseModel):
    """The environment the tool touches; unknown to the controller.

    A ``plane`` passes through ``position`` with its normal tilted by ``angle_deg`` from world +z
    about world ``tilt_axis``; with ``extent`` it is a square plate of that half-width, whose
    edges the tool can slide off. A ``cylinder`` (axis along world ``tilt_axis``) or a
    ``sphere`` of ``radius`` is centred at ``position``; the tool touches its outside. A
    ``bowl`` is the inside of that sphere and a ``trough`` the inside of that cylinder (their
    bottom ``radius`` below ``position``); ``waves`` a free-form height field through
    ``position``, z = A (sin(2π x/λ) + ½ sin(2π (0.6 x + 0.8 y)/(0.7 λ) + 1)) of
    ``wave_amplitude`` A and ``wave_length`` λ in coordinates from ``position``. Bowl, trough
    and waves are MuJoCo height fields of half-width ``extent``. ``none`` is free space.
    """

    model_config = _STRICT

    type: SurfaceType = Field("plane", description="Shape of the surface.")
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
    radius: float = Field(
        0.3, gt=0.0, description="Radius of a cylinder, sphere, bowl or trough [m]."
    )
    extent: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="Half-width of a finite plane (a plate with edges), or of a height field "
        "(bowl, trough, waves; default 0.15 m, a bowl's at most 0.95 radius) [m]; None: an "
        "infinite plane.",
    )
    wave_amplitude: float = Field(
        0.01, gt=0.0, le=0.05, description="Amplitude A of the waves' height field [m]."
    )
    wave_length: float = Field(
        0.15, ge=0.02, le=1.0, description="Wavelength λ of the waves' height field [m]."
    )
    bumps: tuple[Bump, ...] = Field(
        (), description="Small stiff spheres on the surface ([[surface.bumps]] tables)."
    )
    friction: float = Field(
        0.1,
        ge=0.0,
        le=2.0,
        description="Kinetic (sliding) Coulomb friction coefficient tool/surface μ_k [-].",
    )
    friction_static: float | None = Field(
        None,
        ge=0.0,
        le=2.0,
        description="Static (sticking) friction coefficient μ_s ≥ μ_k [-]: the tip sticks "
        "until the tangential force exceeds μ_s times the normal force, then slides at μ_k "
        "(stick-slip); None: μ_s = μ_k.",
    )
    stiffness: float | None = Field(
        None,
        gt=0.0,
        le=1e7,
        description="Contact stiffness of the surface material [N/m]; None: the stiffest MuJoCo "
        "contact at this time step (about 8e4 N/m for the default tool, see docs/sim.md).",
    )
    damping: float | None = Field(
        None,
        ge=0.0,
        le=1e5,
        description="Contact damping of the surface material [N·s/m]; None: critically damped "
        "for the tool on the contact (with ``stiffness``) or MuJoCo's (without).",
    )
    remove_at_s: float | None = Field(
        None,
        gt=0.0,
        description="Sim time at which the surface vanishes, as if pulled away mid-contact "
        "(the contact-loss test) [s]; None: never.",
    )

    @model_validator(mode="after")
    def _static_friction(self) -> Surface:
        if self.friction_static is not None and self.friction_static < self.friction:
            raise ValueError(
                f"friction_static ({self.friction_static}) must be at least the kinetic "
                f"friction ({self.friction})"
            )
        return self

    @property
    def mu_static(self) -> float:
        """μ_s: ``friction_static``, or ``friction`` when it is None."""
        return self.friction if self.friction_static is None else self.friction_static
