"""Ground truth of the sim at one robot tick, for the experiments' metrics.

None of it reaches the controller: the sim publishes it (if at all) on its own key for the
experiment runner. It is a :class:`~comanip.messages.Message`, so :mod:`comanip.codec` encodes
it like any other message.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np
from pydantic import Field

from comanip._typing import FloatArray
from comanip.message_fields import FiniteFloat, Vec3, Vec6
from comanip.messages import Message

from .surface import surface_distance
from .world import World, tip_radius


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
    The frame's rows are the contact axes (normal first), so the world force is frameᵀ f.
    """
    fx, fy, fz, touching = contact_force_floats(world, data, np.zeros(6))
    return np.array([fx, fy, fz]), touching


def contact_force_floats(
    world: World, data: mujoco.MjData, local: FloatArray
) -> tuple[float, float, float, bool]:
    """:func:`contact_force` as floats, with ``local`` a (6,) scratch array: the sim calls this
    every physics step (the tick's mean force)."""
    ncon = data.ncon
    if ncon == 0:
        return 0.0, 0.0, 0.0, False
    contacts, tip = data.contact, world.geom_tip
    geom = contacts.geom.tolist()
    frames: list[list[float]] | None = None
    fx = fy = fz = 0.0
    touching = False
    for i in range(ncon):
        g1, g2 = geom[i]
        if tip != g1 and tip != g2:
            continue
        if frames is None:
            frames = contacts.frame.tolist()
        mujoco.mj_contactForce(world.model, data, i, local)
        a, b, c, _, _, _ = local.tolist()
        r = frames[i]
        sign = 1.0 if g2 == tip else -1.0
        fx += sign * (r[0] * a + r[3] * b + r[6] * c)
        fy += sign * (r[1] * a + r[4] * b + r[7] * c)
        fz += sign * (r[2] * a + r[5] * b + r[8] * c)
        touching = touching or a > 0.0
    return fx, fy, fz, touching


@dataclass
class TickContact:
    """The tip's contact over one tick's physics steps: what :func:`sim_truth` takes as
    ``tick_contact`` (``SimCore`` adds each step's)."""

    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    steps: int = 0
    touched: bool = False
    _local: FloatArray = field(default_factory=lambda: np.zeros(6), repr=False)

    def reset(self) -> None:
        """A new tick: no step taken yet."""
        f = self.force
        f[0] = f[1] = f[2] = 0.0
        self.steps = 0
        self.touched = False

    def add(self, world: World, data: mujoco.MjData) -> None:
        """Take this physics step's contact."""
        self.steps += 1
        if data.ncon:
            a, b, c, touching = contact_force_floats(world, data, self._local)
            f = self.force
            f[0], f[1], f[2] = f[0] + a, f[1] + b, f[2] + c
            self.touched = self.touched or touching

    def mean(self) -> tuple[FloatArray, bool] | None:
        """The mean force and whether the tip touched at all; None before any step."""
        if self.steps == 0:
            return None
        n = self.steps
        fx, fy, fz = self.force
        return np.array([fx / n, fy / n, fz / n]), self.touched


def sim_truth(
    world: World,
    data: mujoco.MjData,
    *,
    stamp: float,
    seq: int,
    tip: list[float],
    R_world_S2: list[float],
    grip: list[float],
    S1: list[float],
    watched_target: list[float] | None,
    watch_tip: bool,
    grip_offset: list[float] | None,
    hand_force: tuple[float, float, float],
    q_ref: list[float],
    tick_contact: tuple[FloatArray, bool] | None = None,
) -> SimTruth:
    """The ground truth of one instant from the sim's state.

    Args:
        world, data: The model and its state.
        stamp, seq: Sim time [s] and tick.
        tip, grip, S1: The tip, the grip and sensor I's origin, world [m].
        R_world_S2: Sensor II's orientation, row-major 3×3.
        watched_target: The hand's target for the point it watches (the tip, or the grip),
            world [m]; None without a hand.
        watch_tip: The hand watches the tip (else the grip).
        grip_offset: The grip's start offset from the tip, world [m] (with a target).
        hand_force: The hand's force at the grip, world [N].
        q_ref: The servo's reference [rad].
        tick_contact: The contact force averaged over the tick's physics steps, world [N],
            and whether the tip touched in any of them; None: this instant's
            (:func:`contact_force`). Why the tick's: the tip pressed on a stiff plate sits
            within a micrometre of MuJoCo's contact threshold, and one step of a tick's 4–16
            can fall out of contact while the spring, the sensor and the tip do not move
            (``docs/sim.md``); sampled at that step, the truth read zero force for a whole
            tick, and in one world of experiment 4 for 22 ticks running.
    """
    axis = [R_world_S2[2], R_world_S2[5], R_world_S2[8]]
    force, touching = contact_force(world, data) if tick_contact is None else tick_contact
    radius = tip_radius(world.tool)
    centre = np.array([p - radius * a for p, a in zip(tip, axis, strict=True)])
    nearest = surface_distance(world.surface, centre, world.R_world_surface)
    normal, gap = (None, None) if nearest is None else (nearest[0].tolist(), nearest[1])
    if gap is not None:
        gap -= radius
    grip_target = target = None
    if watched_target is not None and grip_offset is not None:
        # The watched point's target: the path point itself (tip) or the path carried by the
        # start grip offset (grip).
        if watch_tip:
            target = watched_target
            grip_target = [p + o for p, o in zip(target, grip_offset, strict=True)]
        else:
            grip_target = watched_target
            target = [g - o for g, o in zip(grip_target, grip_offset, strict=True)]
    # The hand force was computed at the grip of this instant; its torque about S1's origin.
    fx, fy, fz = hand_force
    sx, sy, sz = S1
    lx, ly, lz = grip[0] - sx, grip[1] - sy, grip[2] - sz
    hand_wrench = [fx, fy, fz, ly * fz - lz * fy, lz * fx - lx * fz, lx * fy - ly * fx]
    return SimTruth(
        stamp=stamp,
        seq=seq,
        tip=tip,
        axis=axis,
        delta_x=-float(data.qpos[world.spring_qpos]),
        contact_force=force.tolist(),
        in_contact=touching,
        normal=normal,
        gap=gap,
        target=target,
        grip_target=grip_target,
        hand_wrench=hand_wrench,
        grip=grip,
        q_ref=q_ref,
    )
