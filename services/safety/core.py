"""The safety service's logic: W and ẏ_r each robot tick (§5.2, Eq. 33), no I/O.

Each tick it needs the robot state and the tool sensor's compensated wrench computed for that
state (``state_stamp`` equal to the state's ``stamp``); when both are in, it evaluates the contact
point and tool axis by forward kinematics, the region and the cone, and returns the
:class:`~comanip.messages.SafetyCommand` for that tick. Saturated F/T readings raise a fault flag.

The workspace's edges (:mod:`comanip.edges`: reach, wrist, shoulder, joint limits, a
manipulability floor) scale W by w_edge, from the push the newest handle wrench asks: the
hand-guiding law of Eq. (18) and (31) with the controller's gains, set here to the same values.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import ConfigDict, Field

from comanip import chain, edges, regions
from comanip import safety_kernel as sk
from comanip.chain import Chain, tool_vector
from comanip.edge_kernel import LIMIT_NAMES
from comanip.errors import ParameterError
from comanip.guiding_settings import HandGuidingSettings
from comanip.keys import Sensor
from comanip.message_fields import FaultCode
from comanip.messages import CompensatedWrench, Message, RobotState, SafetyCommand
from comanip.model import RobotModel
from comanip.normal_tracking import NormalTracker, PathNormalTracker
from comanip.safety import SafetyParams
from comanip.scenario import Region as RegionSpec
from comanip.tool import ToolDescription


class SafetyConfig(HandGuidingSettings):
    """Settings of the safety logic (every field has a unit)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    tool: ToolDescription = Field(default_factory=ToolDescription.default)
    region: RegionSpec = Field(default_factory=RegionSpec, description="The safe region y_r.")
    theta_r_deg: float = Field(0.0, ge=0.0, lt=90.0, description="Safe cone half-angle [deg].")
    region_margin: float = Field(0.02, gt=0.0, description="Band where W falls [m].")
    k_region: float = Field(2.5, gt=0.0, description="Push-back gain [1/s].")
    v_region_max: float = Field(0.05, gt=0.0, description="Largest push-back speed [m/s].")
    angle_margin_deg: float = Field(5.0, gt=0.0, description="Band where w_rot falls [deg].")
    k_angle: float = Field(2.0, gt=0.0, description="Gain turning the tool to the cone [1/s].")
    k_angle_held: float = Field(
        4.0,
        gt=0.0,
        description="The gain while sensor_io holds the normal (normal_held: the tip is within "
        "its hold radius of where a normal was measured free of friction and not seen sliding, "
        "as after the probe's stroke) [1/s]; see docs/choices.md.",
    )
    angle_gain_blend_s: float = Field(
        0.2, gt=0.0, description="Time constant of the blend between the two gains [s]."
    )
    omega_max: float = Field(0.5, gt=0.0, description="Largest turning speed [rad/s].")
    follow_curvature: bool = Field(
        True,
        description="Feed the contact normal's rate of turn forward to the tool's turning and "
        "aim at the normal a lead ahead (comanip.normal_tracking; not in the paper).",
    )
    normal_lead_s: float = Field(
        0.25,
        ge=0.0,
        le=1.0,
        description="How far ahead the normal is turned [s]: the age of sensor_io's estimate, "
        "half its sliding_window_s (with sliding_fit: its sliding_fit_age_s).",
    )
    normal_rate_window_s: float = Field(
        0.2, gt=0.0, le=2.0, description="The chord of the normal over this long is its rate [s]."
    )
    normal_rate_min: float = Field(
        0.05, ge=0.0, description="Rates of turn below this count as zero [rad/s] (a plane)."
    )
    normal_lead_from_path: bool = Field(
        False,
        description="The normal's lead and rate from the path's curvature instead of time "
        "(comanip.normal_tracking.PathNormalTracker): closer on curves, worse on planes "
        "(docs/choices.md).",
    )
    normal_path_window_s: float = Field(
        0.5,
        gt=0.0,
        le=5.0,
        description="With normal_lead_from_path: sensor_io's sliding_window_s [s], the chord "
        "whose middle its estimate is the normal at.",
    )
    edge_limits: bool = Field(True, description="Scale W at the workspace's edges (issue 12).")
    edge_elbow_min_deg: float = Field(
        15.0, gt=0.0, lt=90.0, description="Smallest |q3| from 0 and ±180° [deg]."
    )
    edge_wrist_min_deg: float = Field(
        15.0, gt=0.0, lt=90.0, description="Smallest |q5| from 0 and ±180° [deg]."
    )
    edge_shoulder_min_m: float = Field(
        0.05, gt=0.0, description="Smallest wrist point distance from joint 1's plane [m]."
    )
    edge_joint_margin_deg: float = Field(
        5.0, ge=0.0, description="Distance kept from each URDF joint limit [deg]."
    )
    edge_manipulability_min: float = Field(
        2e-3, gt=0.0, description="Floor of |det J| [m³] (above the controller's dls_m)."
    )
    edge_rate: float = Field(
        2.0, gt=0.0, description="Largest closing rate of a margin, per unit of it [1/s]."
    )

    def edge_params(self) -> edges.EdgeParams:
        return edges.EdgeParams(
            elbow_min=math.radians(self.edge_elbow_min_deg),
            wrist_min=math.radians(self.edge_wrist_min_deg),
            shoulder_min=self.edge_shoulder_min_m,
            joint_margin=math.radians(self.edge_joint_margin_deg),
            manipulability_min=self.edge_manipulability_min,
            rate=self.edge_rate,
            dls_m=self.dls_m,
            dls_lambda_max=self.dls_lambda_max,
        )

    def safety_params(self) -> SafetyParams:
        return SafetyParams(
            region_margin=self.region_margin,
            k_region=self.k_region,
            v_region_max=self.v_region_max,
            theta_r=math.radians(self.theta_r_deg),
            angle_margin=math.radians(self.angle_margin_deg),
            k_angle=self.k_angle,
            omega_max=self.omega_max,
        )


def build_region(spec: RegionSpec) -> regions.Region | None:
    """The library region described by ``spec``; None for ``type = "none"``.

    Raises:
        ParameterError: If the region needs a centre and has none.
    """
    if spec.type == "none":
        return None
    if spec.centre is None:
        raise ParameterError(f"region: a {spec.type} needs an explicit centre [m]")
    if spec.type == "annulus":
        return regions.Annulus(spec.centre, spec.axis, spec.r_in, spec.r_out)
    if spec.type == "box":
        return regions.Box(spec.centre, spec.half_extents)
    return regions.Sphere(spec.centre, spec.r_out)


class SafetyLogic:
    """W and ẏ_r from the state and the tool wrench of the same tick.

    Args:
        config: Region, cone and gains.
        robot: The kinematic model (built from ``config.tool`` if not given).
    """

    def __init__(self, config: SafetyConfig, robot: RobotModel | None = None) -> None:
        self.config = config
        self.robot = robot if robot is not None else RobotModel.from_urdf(config.tool)
        self.region = build_region(config.region)
        # The compiled kinematics pass of the controller's tick (comanip.chain), with the
        # tool's sag: the contact point, the tool axis and the contact Jacobian in one call.
        walk = Chain.from_model(self.robot)
        self._chain = (*walk.joints, walk.R_s2, walk.p_s2, tool_vector(self.robot, True))
        self.params = config.safety_params()
        self.edge_params = config.edge_params()
        self.guiding = config.guiding_params()
        self._region_vector = sk.region_vector(self.region)
        self._params_vector = sk.parameter_vector(
            self.params, config.edge_limits, self.edge_params, self.guiding
        )
        self._edges = sk.edge_arguments(walk, self.robot, self.edge_params)
        self._x = np.zeros(sk.X_SIZE)
        self._out = np.zeros(sk.O_SIZE)
        self._state: RobotState | None = None
        self._tool: CompensatedWrench | None = None
        self._handle: CompensatedWrench | None = None
        self._handle_saturated = False
        self._answered_stamp: float | None = None
        self._seq = 0
        # The turning gain, blended toward k_angle or k_angle_held (_turning_gain).
        self._gain, self._gain_stamp = config.k_angle, 0.0
        self.tracker: NormalTracker | PathNormalTracker | None = None
        if config.follow_curvature and config.normal_lead_from_path:
            self.tracker = PathNormalTracker(
                config.normal_path_window_s,
                config.normal_rate_window_s,
                config.normal_rate_min,
                config.omega_max,
            )
        elif config.follow_curvature:
            self.tracker = NormalTracker(
                config.normal_lead_s,
                config.normal_rate_window_s,
                config.normal_rate_min,
                config.omega_max,
            )

    def _turning_gain(self, stamp: float, tool: CompensatedWrench) -> float:
        """k_angle_held while the normal is held, else k_angle, blended over
        angle_gain_blend_s. A held normal is a constant measured free of friction: a faster
        turn toward it only aligns sooner. A normal that moves with the tip (sliding, or the
        touch before the stroke) is not: at 4/s a world with stick-slip rang while sliding
        (the lead's derivative of a stick-slip normal), and the touch's turn about a nominal
        tip a few millimetres off the real one unloaded it. Blended, not switched: a step in
        the turning speed mid-turn (4/s to 2/s at 10°) dipped a touch's force below the
        contact-loss bound in one world."""
        config = self.config
        if tool.normal is None:
            self._gain = config.k_angle
        else:
            target = config.k_angle_held if tool.normal_held else config.k_angle
            step = min(1.0, max(stamp - self._gain_stamp, 0.0) / config.angle_gain_blend_s)
            self._gain += (target - self._gain) * step
        self._gain_stamp = stamp
        return self._gain

    @property
    def answered(self) -> bool:
        """True once a command was computed: the tool wrench flows (sensor_io is armed)."""
        return self._seq > 0

    def update(self, msg: Message, now: float) -> SafetyCommand | None:
        """Take one input; return the tick's command once its inputs are complete.

        Args:
            msg: A RobotState or a CompensatedWrench.
            now: Receive time on the monotonic clock [s] (unused: inputs are matched by stamp).
        """
        del now
        if isinstance(msg, RobotState):
            self._state = msg
        elif isinstance(msg, CompensatedWrench):
            if msg.sensor == Sensor.HANDLE:
                self._handle_saturated = msg.saturated
                self._handle = msg
                return None
            self._tool = msg
        else:
            return None
        return self._try_compute()

    def _try_compute(self) -> SafetyCommand | None:
        state, tool = self._state, self._tool
        if state is None or tool is None or tool.state_stamp != state.stamp:
            return None
        if self._answered_stamp == state.stamp:
            return None
        self._answered_stamp = state.stamp
        q = np.array(state.q)
        # One compiled kinematics pass a tick: the contact point, the tool axis and the
        # Jacobian the edges need (the model's contact_pass to 1e-12, tests/test_tick_kernel).
        J, z_tool, p_contact = chain.contact_pass(q, tool.wrench_sensor[2], 0.0, *self._chain)
        x = self._x
        x[sk.X_P : sk.X_P + 3] = p_contact
        x[sk.X_Z : sk.X_Z + 3] = z_tool
        x[sk.X_HAS_NORMAL] = x[sk.X_HAS_RATE] = 0.0
        self._params_vector[sk.S_K_ANGLE] = self._turning_gain(state.stamp, tool)
        if tool.normal is not None:
            normal = np.array(tool.normal)
            if self.tracker is not None:
                # The normal led by its own lag, and its rate of turn fed forward: the tool
                # turns with the surface, the cone loop corrects the rest.
                normal, rate = self.tracker.update(state.stamp, normal, p_contact)
                if rate is not None:
                    x[sk.X_HAS_RATE] = 1.0
                    x[sk.X_RATE : sk.X_RATE + 3] = rate
            x[sk.X_HAS_NORMAL] = 1.0
            x[sk.X_NORMAL : sk.X_NORMAL + 3] = normal
        elif self.tracker is not None:
            self.tracker.reset()
        handle = self._handle
        x[sk.X_HAS_HANDLE] = 0.0 if handle is None else 1.0
        if handle is not None:
            x[sk.X_HANDLE : sk.X_HANDLE + 6] = handle.wrench_world
        # Eq. 33's W and ẏ_r, the push's edge weight (W ẏ_fh + (I − W) ẏ_r of the newest
        # handle wrench, Eq. 31 in contact) and both scaled by it, in one compiled call.
        out = self._out
        sk.safety_tick(x, self._region_vector, self._params_vector, q, J, *self._edges, out)
        faults: list[str] = []
        if tool.saturated or self._handle_saturated:
            faults.append(FaultCode.FT_SATURATED.value)
        values = out.tolist()
        d, theta, limit = values[sk.O_DISTANCE], values[sk.O_ANGLE], int(values[sk.O_EDGE_LIMIT])
        command = SafetyCommand(
            stamp=state.stamp,
            seq=self._seq,
            W=tuple(values[sk.O_W : sk.O_W + 6]),
            ydot_r=tuple(values[sk.O_YDOT_R : sk.O_YDOT_R + 6]),
            signed_distance=None if math.isnan(d) else d,
            tool_angle=None if math.isnan(theta) else theta,
            edge_weight=values[sk.O_EDGE_WEIGHT],
            edge_limit=None if limit < 0 else LIMIT_NAMES[limit],
            faults=tuple(faults),
            state_stamp=state.stamp,
        )
        self._seq += 1
        return command
