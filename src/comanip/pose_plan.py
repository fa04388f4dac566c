"""Pose plans for calibration: the poses, the smooth moves between them, and the checks that
refuse an unsafe plan before the arm moves.

A plan is a start configuration and joint waypoints [rad]. The arm moves from one waypoint to the
next along a straight line in joint space with a cosine velocity profile, then dwells, so that the
readings of the second part of the dwell are static (no inertial forces). A move of Δq lasting T
peaks at |Δq|·π/(2T) rad/s and |Δq|·π²/(2T²) rad/s²; :func:`move_duration` picks the shortest T
within the :class:`MotionLimits`.

:func:`check_plan` refuses, pose by pose, what a lab user would not run unattended: a joint beyond
its limit, an end-structure point below the floor, outside the allowed box or inside the column
about the base axis, the tool tip or handle next to the upper arm or forearm (a crude
self-collision test on the segments between the joint origins), or a move too long to trust the
checks sampled along it. Pure: kinematics from :class:`~comanip.model.RobotModel`, no I/O.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, model_validator

from comanip._typing import FloatArray, as_array
from comanip.model import RobotModel
from comanip.ur5 import NUM_JOINTS

_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
Vector3 = tuple[float, float, float]


class MotionLimits(BaseModel):
    """How fast a plan moves and how long it rests (design.md: joints ≤ 1 rad/s, ≤ 2 rad/s²)."""

    model_config = _STRICT

    max_joint_speed: float = Field(
        0.3, gt=0.0, le=1.0, description="Largest joint speed of a move [rad/s]."
    )
    max_joint_accel: float = Field(
        1.0, gt=0.0, le=2.0, description="Largest joint acceleration of a move [rad/s²]."
    )
    min_move_s: float = Field(2.0, gt=0.0, description="Shortest move between waypoints [s].")
    dwell_s: float = Field(1.0, gt=0.0, description="Rest on each waypoint [s].")
    settle_s: float = Field(
        0.5, ge=0.0, description="Time into the dwell before readings are kept [s]."
    )
    tracking_gain: float = Field(
        4.0, ge=0.0, le=20.0, description="Feedback pulling the arm onto the reference [1/s]."
    )
    rest_speed: float = Field(
        0.01, gt=0.0, description="Largest measured joint speed of a reading kept [rad/s]."
    )
    max_tracking_error: float = Field(
        0.15, gt=0.0, description="Largest |q − q_ref| before the run is aborted [rad]."
    )

    @model_validator(mode="after")
    def _settle_within_dwell(self) -> MotionLimits:
        if not self.settle_s < self.dwell_s:
            raise ValueError(f"settle_s ({self.settle_s}) must be below dwell_s ({self.dwell_s})")
        return self


class WorkspaceLimits(BaseModel):
    """Where the end structure may go during a plan (world frame: the robot base, Z up)."""

    model_config = _STRICT

    joint_margin: float = Field(
        0.05, ge=0.0, description="Distance kept from each URDF joint limit [rad]."
    )
    floor_z: float = Field(
        0.05, description="Lowest height of the flange, sensors, handle and tool tip [m]."
    )
    box_min: Vector3 = Field((-1.0, -1.0, -1.0), description="Allowed box, low corner [m].")
    box_max: Vector3 = Field((1.0, 1.0, 1.3), description="Allowed box, high corner [m].")
    base_column_radius: float = Field(
        0.15, ge=0.0, description="Points stay this far from the base's Z axis [m]."
    )
    link_clearance: float = Field(
        0.08,
        ge=0.0,
        description="Tool tip and handle stay this far from the upper arm and "
        "forearm segments [m] (link radius ~0.05 m plus the tool's).",
    )
    max_joint_step: float = Field(
        1.2, gt=0.0, description="Largest joint change of one move [rad]."
    )
    path_samples: int = Field(
        8, ge=1, le=100, description="Points checked along each move, besides its end."
    )


def move_duration(dq: npt.ArrayLike, limits: MotionLimits) -> float:
    """Shortest duration [s] of a cosine-profile move of Δq within speed and acceleration."""
    step = float(np.max(np.abs(np.asarray(dq, dtype=np.float64))))
    by_speed = math.pi * step / (2.0 * limits.max_joint_speed)
    by_accel = math.pi * math.sqrt(step / (2.0 * limits.max_joint_accel))
    return max(limits.min_move_s, by_speed, by_accel)


def calibration_poses(q_start: npt.ArrayLike, count: int, max_tilt_deg: float) -> FloatArray:
    """``count`` waypoints (count, 6) tilting the flange by ``max_tilt_deg`` around a cone.

    Wrist 1 and wrist 2 turn by θ cos φ_k and θ sin φ_k, φ_k = 2πk/count: near the start the two
    axes are perpendicular to each other and to the flange axis, so the gravity direction seen by
    each sensor sweeps a cone of half-angle θ about its start direction (force regressor condition
    number cot(θ/2): 2.4 at 45°), and consecutive waypoints are only 2θ sin(π/count) apart.
    """
    q0 = as_array(q_start, (NUM_JOINTS,), "q_start")
    if count < 3:
        raise ValueError(f"count: at least 3 poses determine the parameters, got {count}")
    tilt = math.radians(max_tilt_deg)
    poses = np.repeat(q0[None, :], count, axis=0)
    phi = 2.0 * math.pi * np.arange(count) / count
    poses[:, 3] += tilt * np.cos(phi)
    poses[:, 4] += tilt * np.sin(phi)
    return poses


class Reference:
    """Position, velocity and the waypoint dwelt on (None while moving or settling)."""

    __slots__ = ("dwell", "q", "qd")

    def __init__(self, q: FloatArray, qd: FloatArray, dwell: int | None) -> None:
        self.q, self.qd, self.dwell = q, qd, dwell


class PoseTrajectory:
    """Cosine-profile moves from ``start`` through ``waypoints`` (N, 6), each followed by a dwell.

    Attributes:
        starts: Start time of each move [s]; move k ends on waypoint k.
        moves: Duration of each move [s].
        duration: Time of the whole plan [s].
    """

    def __init__(self, start: npt.ArrayLike, waypoints: npt.ArrayLike, limits: MotionLimits):
        self.limits = limits
        self.start = as_array(start, (NUM_JOINTS,), "start")
        self.waypoints = as_array(waypoints, (-1, NUM_JOINTS), "waypoints")
        if len(self.waypoints) == 0:
            raise ValueError("waypoints: a plan needs at least one")
        previous = np.vstack([self.start, self.waypoints[:-1]])
        pairs = zip(previous, self.waypoints, strict=True)
        self.moves = [move_duration(b - a, limits) for a, b in pairs]
        self.starts = list(np.cumsum([0.0] + [m + limits.dwell_s for m in self.moves[:-1]]))
        self.duration = float(self.starts[-1] + self.moves[-1] + limits.dwell_s)
        self._previous = previous

    def segment(self, t: float) -> int:
        """The waypoint that plan time ``t`` [s] moves to or dwells on (its index)."""
        return max(0, bisect.bisect_right(self.starts, t) - 1)

    def reference(self, t: float) -> Reference:
        """The reference at plan time ``t`` [s] (held on the last waypoint after the end)."""
        k = self.segment(t)
        q_a, q_b, move = self._previous[k], self.waypoints[k], self.moves[k]
        tau = t - self.starts[k]
        if tau >= move:
            settled = move + self.limits.settle_s <= tau < move + self.limits.dwell_s
            return Reference(q_b, np.zeros(NUM_JOINTS), k if settled else None)
        phase = math.pi * max(tau, 0.0) / move
        q = q_a + (q_b - q_a) * 0.5 * (1.0 - math.cos(phase))
        qd = (q_b - q_a) * 0.5 * math.sin(phase) * math.pi / move
        return Reference(q, qd, None)


@dataclass(frozen=True)
class PoseProblem:
    """Why a plan is refused: ``where`` names the pose or the move, ``reason`` says what."""

    where: str
    reason: str

    def __str__(self) -> str:
        return f"{self.where}: {self.reason}"


def _segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> float:
    ab = b - a
    s = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


def _at(name: str, p: FloatArray) -> str:
    return f"{name} at (" + ", ".join(f"{v:+.3f}" for v in p) + ")"


def _check_configuration(robot: RobotModel, q: FloatArray, limits: WorkspaceLimits) -> list[str]:
    reasons = []
    low, high = robot.q_min + limits.joint_margin, robot.q_max - limits.joint_margin
    for j in np.flatnonzero((q < low) | (q > high)):
        reasons.append(
            f"joint {j + 1} at {q[j]:+.3f} rad is outside its limits [{low[j]:+.3f}, "
            f"{high[j]:+.3f}] rad (URDF limits less joint_margin)"
        )
    kin = robot.forward(q)
    points = {
        "flange": kin.T_world_tool0[:3, 3],
        "handle sensor": kin.T_world_S1[:3, 3],
        "handle": kin.T_world_C1[:3, 3],
        "tool sensor": kin.T_world_S2[:3, 3],
        "tool tip": kin.T_world_C2[:3, 3],
    }
    box_min, box_max = np.array(limits.box_min), np.array(limits.box_max)
    under = [f"{n} z = {p[2]:+.3f}" for n, p in points.items() if p[2] < limits.floor_z]
    if under:
        reasons.append(f"below the floor z = {limits.floor_z} m: " + ", ".join(under) + " m")
    out = [_at(n, p) for n, p in points.items() if np.any(p < box_min) or np.any(p > box_max)]
    if out:
        reasons.append(
            f"outside the allowed box {limits.box_min}..{limits.box_max} m: " + ", ".join(out)
        )
    near = [
        f"{n} at {float(np.hypot(p[0], p[1])):.3f} m"
        for n, p in points.items()
        if np.hypot(p[0], p[1]) < limits.base_column_radius
    ]
    if near:
        reasons.append(
            f"inside the column of radius {limits.base_column_radius} m about the base axis: "
            + ", ".join(near)
        )
    joints = [robot.data.oMi[robot.model.getJointId(n)].translation.copy() for n in _ARM_JOINTS]
    for name in ("tool tip", "handle"):
        for link, (a, b) in zip(("upper arm", "forearm"), itertools.pairwise(joints), strict=True):
            gap = _segment_distance(points[name], a, b)
            if gap < limits.link_clearance:
                reasons.append(
                    f"the {name} is {gap:.3f} m from the {link}, closer than "
                    f"link_clearance = {limits.link_clearance} m"
                )
    return reasons


#: Joint origins whose segments stand for the upper arm and the forearm.
_ARM_JOINTS = ("shoulder_lift_joint", "elbow_joint", "wrist_1_joint")


def check_plan(
    robot: RobotModel,
    start: npt.ArrayLike,
    waypoints: npt.ArrayLike,
    limits: WorkspaceLimits,
    labels: list[str] | None = None,
) -> list[PoseProblem]:
    """Every reason to refuse the plan ``start`` → ``waypoints``; empty if it may run.

    Each waypoint is checked, and ``limits.path_samples`` points along the move that reaches it.

    Args:
        robot: The arm and end structure (NOT thread-safe: its data is overwritten).
        start: The configuration the arm is in [rad], shape (6,).
        waypoints: The plan [rad], shape (N, 6).
        limits: The workspace and step limits.
        labels: A name per waypoint for the messages (default ``pose 1`` … ``pose N``).
    """
    q_from = as_array(start, (NUM_JOINTS,), "start")
    plan = as_array(waypoints, (-1, NUM_JOINTS), "waypoints")
    names = labels or [f"pose {k + 1}" for k in range(len(plan))]
    problems = [PoseProblem("start", r) for r in _check_configuration(robot, q_from, limits)]
    for name, q_to in zip(names, plan, strict=True):
        problems += [PoseProblem(name, r) for r in _check_configuration(robot, q_to, limits)]
        step = np.abs(q_to - q_from)
        if float(step.max()) > limits.max_joint_step:
            j = int(np.argmax(step))
            problems.append(
                PoseProblem(
                    f"move to {name}",
                    f"joint {j + 1} would turn by {step[j]:.3f} rad in one move, more than "
                    f"max_joint_step = {limits.max_joint_step} rad: add a waypoint between, or "
                    f"tilt less",
                )
            )
        for s in np.arange(1, limits.path_samples + 1) / (limits.path_samples + 1):
            reasons = _check_configuration(robot, q_from + s * (q_to - q_from), limits)
            where = f"move to {name} ({100 * s:.0f} % of the way)"
            problems += [PoseProblem(where, r) for r in reasons]
            if reasons:
                break  # the first unsafe point of a move says enough
        q_from = q_to
    return problems
