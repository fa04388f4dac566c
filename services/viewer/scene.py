"""comanip messages as rerun entities, for ``comanip view``.

Entities (timeline ``stamp``: the message's stamp, [s]):

* ``world/arm/joint_<i>`` (i = 1…6): ``Transform3D`` of each UR5 joint in the base frame, from
  the services' Pinocchio model (:class:`~comanip.model.RobotModel`) at the state's ``q``;
  ``world/arm/links``: ``LineStrips3D`` through the joint origins, the flange, the sensors and
  the tool tip {C2};
* ``world/force/estimated``, ``world/force/handle``: ``Arrows3D`` of sensor_io's tool and handle
  force (world axes) at {S2} and {S1}, ``FORCE_SCALE`` m a newton; ``world/normal/estimated``:
  its contact normal at {C2} (``NORMAL_LENGTH`` m); in the sim ``world/force/true`` and
  ``world/normal/true`` from ``sim/truth``;
* ``plots/f_c``, ``plots/f_h`` [N]; ``plots/W/<i>``; ``plots/signed_distance`` [m];
  ``plots/tool_angle_deg``: ``Scalars``;
* ``plots/timing/latency_ms``, ``plots/timing/state_spacing_ms``: the loop's timing
  (:mod:`.timing`), the largest of each decimation window, at each logged command.

With the stack's setup (:mod:`.setup`, :meth:`Scene.show_setup`): ``world/region`` (static
``LineStrips3D`` of the safe region, :mod:`.geometry`), ``world/surface/<i>`` (static
``Mesh3D`` of the sim's surface and its bumps), ``world/cone`` (``LineStrips3D`` of the cone of
half-angle θ_r about the estimated normal at {C2}, cleared when there is no normal) and
``plots/f_d`` (the setpoint, logged with each ``plots/f_c``).

Every key is decimated to at most ``max_rate_hz`` messages a second of stamps; the loop's
timing observes every message before that.
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np

from comanip.codec import DecodeError, decode
from comanip.keys import Keys, Sensor
from comanip.messages import (
    CompensatedWrench,
    JointVelocityCommand,
    Message,
    RobotState,
    SafetyCommand,
)
from comanip.model import RobotModel

from ..recorder.catalogue import model_for_key
from ..sim.truth import SimTruth
from .geometry import cone_outline, region_outline, surface_mesh
from .setup import StackSetup
from .timing import LoopTiming

FORCE_SCALE: Final = 0.02
"""Arrow length a newton [m/N]: 6 N is 12 cm."""

NORMAL_LENGTH: Final = 0.1
"""Length of a normal arrow [m]."""

AXIS_LENGTH: Final = 0.08
"""Length of the axes drawn at each joint [m]."""

DEFAULT_RATE_HZ: Final = 30.0
"""Messages logged a second of stamps, per key."""

TIMELINE: Final = "stamp"

ARM_COLOR: Final = (255, 140, 0)
"""The arm's links: orange (the screenshot test looks for it)."""

ESTIMATED_COLOR: Final = (230, 40, 40)
TRUE_COLOR: Final = (40, 200, 60)
NORMAL_COLOR: Final = (60, 110, 255)
REGION_COLOR: Final = (230, 200, 40)
CONE_COLOR: Final = (170, 80, 220)
SURFACE_COLOR: Final = (150, 150, 160, 160)


class Scene:
    """Logs comanip messages to a rerun recording stream.

    Args:
        rr: The ``rerun`` module (imported by the caller, so this module imports without it).
        robot: The kinematic model the services use.
        keys: The robot's keys.
        max_rate_hz: Most messages logged a second (of stamps) per key.
    """

    def __init__(
        self, rr: Any, robot: RobotModel, keys: Keys, max_rate_hz: float = DEFAULT_RATE_HZ
    ) -> None:
        self.rr = rr
        self.robot = robot
        self.keys = keys
        self.min_gap = 1.0 / max_rate_hz
        self.logged: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._frames: dict[str, np.ndarray] = {}
        self.setup = StackSetup()
        self.timing = LoopTiming()
        self._axes_shown: set[int] = set()

    def show_setup(self, setup: StackSetup) -> None:
        """Draw the region and the surface (static) and keep θ_r and f_d for what follows."""
        rr = self.rr
        self.setup = setup
        if setup.region is not None:
            strips = region_outline(setup.region)
            if strips:
                outline = rr.LineStrips3D(strips, radii=0.002, colors=[REGION_COLOR])
                rr.log("world/region", outline, static=True)
        if setup.surface is not None:
            for i, (vertices, triangles) in enumerate(surface_mesh(setup.surface)):
                mesh = rr.Mesh3D(
                    vertex_positions=vertices,
                    triangle_indices=triangles,
                    albedo_factor=SURFACE_COLOR,
                )
                rr.log(f"world/surface/{i}", mesh, static=True)

    def log(self, key: str, payload: bytes, received: float | None = None) -> bool:
        """Log one message heard on ``key``; False if skipped (decimated, unknown, bad).

        Args:
            key: The key it was heard on.
            payload: The message as sent.
            received: When the view (or the recorder) received it [s], for the loop's timing.
        """
        model = model_for_key(key)
        if model is None:
            return False
        try:
            msg = decode(payload, model)
        except DecodeError:
            return False
        if received is not None:
            self._observe_timing(key, msg, received)
        last = self._last.get(key)
        if last is not None and last <= msg.stamp < last + self.min_gap:
            return False
        self._last[key] = msg.stamp
        self.rr.set_time(TIMELINE, duration=msg.stamp)
        shown = self._dispatch(key, msg)
        if shown:
            self.logged[key] = self.logged.get(key, 0) + 1
        return shown

    def _dispatch(self, key: str, msg: Message) -> bool:
        if isinstance(msg, RobotState):
            self._state(msg)
        elif isinstance(msg, CompensatedWrench):
            self._wrench(msg)
        elif isinstance(msg, SafetyCommand):
            self._safety(msg)
        elif isinstance(msg, SimTruth):
            self._truth(msg)
        elif isinstance(msg, JointVelocityCommand) and key == self.keys.joint_velocity_cmd:
            self._timing()
        else:
            return False
        return True

    def _state(self, state: RobotState) -> None:
        import pinocchio as pin

        rr, robot = self.rr, self.robot
        q = np.asarray(state.q)
        pin.forwardKinematics(robot.model, robot.data, q)
        points = []
        for i in range(1, robot.model.njoints):
            placement = robot.data.oMi[i]
            translation = np.asarray(placement.translation, dtype=np.float64)
            rotation = np.asarray(placement.rotation, dtype=np.float64)
            rr.log(f"world/arm/joint_{i}", self._joint_transform(i, translation, rotation))
            points.append(translation)
        kin = robot.forward(q)
        frames = {"S1": kin.T_world_S1, "S2": kin.T_world_S2, "C2": kin.T_world_C2}
        self._frames = {name: T[:3, 3].copy() for name, T in frames.items()}
        points += [kin.T_world_tool0[:3, 3], kin.T_world_S2[:3, 3], kin.T_world_C2[:3, 3]]
        links = rr.LineStrips3D([np.array(points)], radii=0.02, colors=[ARM_COLOR])
        rr.log("world/arm/links", links)

    def _joint_transform(self, i: int, translation: np.ndarray, rotation: np.ndarray) -> Any:
        rr = self.rr
        if not hasattr(rr, "TransformAxes3D"):  # rerun-sdk before 0.47: axes on the transform
            return rr.Transform3D(translation=translation, mat3x3=rotation, axis_length=AXIS_LENGTH)
        if i not in self._axes_shown:
            rr.log(f"world/arm/joint_{i}", rr.TransformAxes3D(AXIS_LENGTH), static=True)
            self._axes_shown.add(i)
        return rr.Transform3D(translation=translation, mat3x3=rotation)

    def _wrench(self, wrench: CompensatedWrench) -> None:
        rr = self.rr
        force = np.asarray(wrench.wrench_world[:3])
        tool = wrench.sensor == Sensor.TOOL
        origin = self._frames.get("S2" if tool else "S1", np.zeros(3))
        name = "estimated" if tool else "handle"
        vector = force * FORCE_SCALE
        arrow = rr.Arrows3D(origins=[origin], vectors=[vector], colors=[ESTIMATED_COLOR])
        rr.log(f"world/force/{name}", arrow)
        rr.log(f"plots/{'f_c' if tool else 'f_h'}", rr.Scalars(float(np.linalg.norm(force))))
        if tool:
            if self.setup.setpoint_N is not None:
                rr.log("plots/f_d", rr.Scalars(self.setup.setpoint_N))
            tip = self._frames.get("C2", origin)
            normal = np.asarray(wrench.normal) if wrench.normal is not None else np.zeros(3)
            rr.log(
                "world/normal/estimated",
                rr.Arrows3D(origins=[tip], vectors=[normal * NORMAL_LENGTH], colors=[NORMAL_COLOR]),
            )
            self._cone(tip, wrench.normal)

    def _cone(self, tip: np.ndarray, normal: tuple[float, float, float] | None) -> None:
        rr, theta_r = self.rr, self.setup.theta_r
        if theta_r is None:
            return
        if normal is None:
            rr.log("world/cone", rr.Clear(recursive=False))
            return
        strips = cone_outline(tip, np.asarray(normal, dtype=np.float64), theta_r)
        rr.log("world/cone", rr.LineStrips3D(strips, radii=0.0015, colors=[CONE_COLOR]))

    def _observe_timing(self, key: str, msg: Message, received: float) -> None:
        if isinstance(msg, RobotState) and key == self.keys.robot_state:
            self.timing.on_state(msg.stamp, received)
        elif isinstance(msg, JointVelocityCommand) and key == self.keys.joint_velocity_cmd:
            self.timing.on_command(msg.state_stamp, received)

    def _timing(self) -> None:
        rr = self.rr
        sample = self.timing.take()
        if sample.latency is not None:
            rr.log("plots/timing/latency_ms", rr.Scalars(1e3 * sample.latency))
        if sample.state_spacing is not None:
            rr.log("plots/timing/state_spacing_ms", rr.Scalars(1e3 * sample.state_spacing))

    def _safety(self, command: SafetyCommand) -> None:
        rr = self.rr
        for i, w in enumerate(command.W):
            rr.log(f"plots/W/{i}", rr.Scalars(w))
        if command.signed_distance is not None:
            rr.log("plots/signed_distance", rr.Scalars(command.signed_distance))
        if command.tool_angle is not None:
            rr.log("plots/tool_angle_deg", rr.Scalars(math.degrees(command.tool_angle)))

    def _truth(self, truth: SimTruth) -> None:
        rr = self.rr
        tip = np.asarray(truth.tip)
        force = np.asarray(truth.contact_force)
        true_force = rr.Arrows3D(origins=[tip], vectors=[force * FORCE_SCALE], colors=[TRUE_COLOR])
        rr.log("world/force/true", true_force)
        normal = np.asarray(truth.normal) if truth.normal is not None else np.zeros(3)
        true_normal = rr.Arrows3D(
            origins=[tip], vectors=[normal * NORMAL_LENGTH], colors=[TRUE_COLOR]
        )
        rr.log("world/normal/true", true_normal)


def blueprint(rrb: Any) -> Any:
    """The view's layout: the 3-D scene beside the time series, grouped as a reader compares
    them (|f_c| with f_d, the handle force, the tool angle, W, the signed distance, timing).

    Args:
        rrb: The ``rerun.blueprint`` module.
    """
    series = [
        rrb.TimeSeriesView(name="contact force [N]", contents=["/plots/f_c", "/plots/f_d"]),
        rrb.TimeSeriesView(name="handle force [N]", contents=["/plots/f_h"]),
        rrb.TimeSeriesView(name="tool angle [deg]", contents=["/plots/tool_angle_deg"]),
        rrb.TimeSeriesView(name="W", contents=["/plots/W/**"]),
        rrb.TimeSeriesView(name="signed distance [m]", contents=["/plots/signed_distance"]),
        rrb.TimeSeriesView(name="loop timing [ms]", contents=["/plots/timing/**"]),
    ]
    world = rrb.Spatial3DView(name="arm", origin="/world")
    return rrb.Blueprint(rrb.Horizontal(world, rrb.Vertical(*series), column_shares=[3, 2]))
