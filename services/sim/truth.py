"""Ground truth of the sim at one robot tick, for the experiments' metrics.

None of it reaches the controller: the sim publishes it (if at all) on its own key for the
experiment runner. It is a :class:`~comanip.messages.Message`, so :mod:`comanip.codec` encodes
it like any other message.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import mujoco
import numpy as np
from pydantic import Field

from comanip._typing import FloatArray
from comanip.message_fields import FiniteFloat, Vec3, Vec6
from comanip.messages import Message

if TYPE_CHECKING:
    from .world import World


class SimTruth(Message):
    """What really happened at the tick ``seq`` (sim time ``stamp``), world frame, SI units."""

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset(
        {
            "tip",
            "axis",
            "contact_force",
            "normal",
            "target",
            "grip_target",
            "hand_wrench",
            "grip",
            "q_ref",
        }
    )

    tip: Vec3 = Field(
        description="Contact point {C2}: the tool tip, L − δx along the tool axis from {S2}, [m]."
    )
    axis: Vec3 = Field(description="Tool axis, the unit Z axis of {S2}.")
    delta_x: FiniteFloat = Field(
        description="Spring compression δx, [m] (≈ 0 hanging straight down, grows in contact)."
    )
    contact_force: Vec3 = Field(
        description="Force of the surface on the tool, from MuJoCo's contacts, [N]; 0 if none."
    )
    in_contact: bool = Field(strict=True, description="The tip touches the surface.")
    normal: Vec3 | None = Field(
        default=None,
        description="Unit normal of the surface point nearest to the tip, out of the surface; "
        "None when there is no surface.",
    )
    gap: FiniteFloat | None = Field(
        default=None,
        description="Signed clearance of the tip sphere from the surface, [m] (negative: "
        "penetrating); None when there is no surface.",
    )
    target: Vec3 | None = Field(
        default=None,
        description="The operator's path point: where the person wants the tool tip, [m]; "
        "None with no hand.",
    )
    grip_target: Vec3 | None = Field(
        default=None,
        description="The path carried by the start grip offset, target + (grip₀ − tip₀), [m]: "
        "where a grip-watching hand pulls the grip (a tip-watching hand steers by the tip "
        "instead); None with no hand.",
    )
    hand_wrench: Vec6 = Field(
        description="Wrench of the hand on the handle [f; τ], about the origin of {S1}, world "
        "axes, [N, N·m] (the last one applied in the tick)."
    )
    grip: Vec3 = Field(description="The grip point on the handle, [m].")
    q_ref: Vec6 = Field(description="The servo's reference joint angles (speedJ integral), [rad].")


def contact_force(world: World, data: mujoco.MjData) -> tuple[FloatArray, bool]:
    """Force of the surface on the tool from MuJoCo's contacts, world [N], and whether any.

    MuJoCo's contact frame has its normal pointing from geom1 to geom2 and
    ``mj_contactForce`` gives the force on geom2, so the sign flips when the tip is geom1.
    """
    total = np.zeros(3)
    touching = False
    ncon = data.ncon
    if ncon == 0:
        return total, touching
    local = np.zeros(6)
    contacts = data.contact
    geom1, geom2, frames = contacts.geom1, contacts.geom2, contacts.frame
    for i in range(ncon):
        if world.geom_tip not in (geom1[i], geom2[i]):
            continue
        mujoco.mj_contactForce(world.model, data, i, local)
        force = frames[i].reshape(3, 3).T @ local[:3]
        total += force if geom2[i] == world.geom_tip else -force
        touching = touching or bool(local[0] > 0.0)
    return total, touching
