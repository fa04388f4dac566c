"""Where a run starts: the scenario's joint angles with the tool misaligned from the vertical by
its angle, found on the nominal chain of the sim's world.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from comanip._typing import FloatArray, as_array
from comanip.errors import ParameterError
from comanip.ur5 import NUM_JOINTS

from .sensors import static_compression
from .surface import surface_distance
from .world import World, tip_radius

#: Index of wrist 1 in q: the misalignment turns the tool about its axis (horizontal in the
#: default pose).
WRIST_1_INDEX = 3
#: Newton iterations and tolerance (on |position error| [m] and |rotation error| [rad]) of
#: :func:`misaligned_start`; it converges quadratically, in 3–4 iterations from the initial guess.
MISALIGNMENT_MAX_ITERATIONS = 50
MISALIGNMENT_TOLERANCE = 1e-13


def misaligned_start(world: World, q0: npt.ArrayLike, misalignment_deg: float) -> FloatArray:
    """Joint angles that tilt the tool by the misalignment about its own tip, [rad], shape (6,).

    The tool axis is turned by ``misalignment_deg`` about the axis of wrist 1 at q0 (horizontal in
    the default pose), through the unloaded tip {C2}: the tip stays where q0 puts it, so the
    scenario's surface and operator geometry, written for the start contact point, still hold.
    With the tool pointing straight down at q0 (the default q0 and tool) the tool axis is then
    exactly ``misalignment_deg`` from straight down. Solved by Newton's method on the full 6-D
    error of the tip frame, from q0 with wrist 1 turned by the angle.

    Args:
        world: The sim world (its kinematics).
        q0: The scenario's initial joint angles, [rad], shape (6,).
        misalignment_deg: The tilt, [deg].

    Returns:
        The start configuration; q0 itself for a zero misalignment.

    Raises:
        ParameterError: If no configuration reaches the tilted pose (out of reach, singular).
    """
    q_initial = as_array(q0, (NUM_JOINTS,), "q0")
    q = q_initial.copy()
    if misalignment_deg == 0.0:
        return q
    model = world.model
    data = mujoco.MjData(model)

    def place(q_arm: FloatArray) -> tuple[FloatArray, FloatArray]:
        data.qpos[world.arm_qpos] = q_arm
        data.qpos[world.spring_qpos] = 0.0
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        return (
            data.site_xpos[world.site_tip].copy(),
            data.site_xmat[world.site_tip].reshape(3, 3).copy(),
        )

    p_target, R_start = place(q)
    wrist_1 = int(model.dof_jntid[world.arm_dof[WRIST_1_INDEX]])
    axis = data.xaxis[wrist_1].copy()
    angle = math.radians(misalignment_deg)
    R_target = pin.exp3(axis * angle) @ R_start
    q[WRIST_1_INDEX] += angle
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(MISALIGNMENT_MAX_ITERATIONS):
        p, R = place(q)
        error = np.concatenate([p_target - p, pin.log3(R_target @ R.T)])
        if float(np.max(np.abs(error))) < MISALIGNMENT_TOLERANCE:
            return q
        mujoco.mj_jacSite(model, data, jacp, jacr, world.site_tip)
        J = np.vstack([jacp[:, world.arm_dof], jacr[:, world.arm_dof]])
        try:
            q = q + np.linalg.solve(J, error)
        except np.linalg.LinAlgError:
            break
    raise ParameterError(
        f"misalignment_deg = {misalignment_deg}: no joint angles tilt the tool by that much "
        f"about its tip from q0 = {np.round(q_initial, 4).tolist()} (singular or out of reach)"
    )


def place(world: World, data: mujoco.MjData, q_start: FloatArray, hold: list[float]) -> None:
    """Arm at ``q_start`` at rest, the spring at its static compression (more if the tip would
    start inside the surface: then pushed back onto it along the tool axis), the servos holding
    there (``hold``: their row); the caller evaluates the model."""
    tool = world.tool
    data.qpos[world.arm_qpos] = q_start
    data.qvel[:] = 0.0
    mujoco.mj_kinematics(world.model, data)
    R_world_S2 = data.site_xmat[world.site_S2].reshape(3, 3)
    axis = R_world_S2[:, 2]
    delta_x = static_compression(tool, R_world_S2)
    radius = tip_radius(tool)
    centre = data.site_xpos[world.site_S2] + (tool.tool_length - delta_x - radius) * axis
    nearest = surface_distance(world.surface, centre, world.R_world_surface)
    if nearest is not None:
        normal, distance = nearest
        approach = -float(normal @ axis)  # > 0 when the tool points into the surface
        penetration = radius - distance
        if penetration > 0.0 and approach > 0.0:
            delta_x = min(delta_x + penetration / approach, tool.spring_travel)
    data.qpos[world.spring_qpos] = -delta_x
    data.ctrl[:] = hold
