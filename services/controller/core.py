"""The controller service's logic: Eq. (34) and damped least squares each tick, no I/O.

A tick's inputs are the robot state, both compensated wrenches and the safety command computed
for that state (their ``state_stamp`` equals the state's ``stamp``). When all four are in, the
hybrid law of :mod:`comanip.control_law` gives the joint command for that tick.

With ``input_lag_periods`` N > 0 (realtime only) the controller does not wait for the wrenches
and the safety command of the state it answers: it answers as soon as the newest of each answers
a state at most N periods older. sensor_io and safety then work on state k while the
controller answers state k + 1: the command follows its state after one hop and the
controller's own work instead of after the whole chain (docs/choices.md), and the force and
safety inputs it uses are up to N periods old.

The controller holds still (commands zero) instead, answering the state, when

* realtime: an input is missing or older than ``stale_periods`` robot periods, by source stamps
  (the input's ``state_stamp`` against the state's) and by the receiver's monotonic clock;
* the safety command carries a fault, or the robot is not in a state to move.

In lockstep the controller waits for the tick's inputs instead: the sim steps only on a command,
so an early hold would let it run ahead of its inputs (and a dead service is the sim's
``lockstep_timeout_s`` to catch).
"""

from __future__ import annotations

import math

import numpy as np

from comanip import vec3
from comanip.contact_point import LeverEstimator
from comanip.errors import ComanipError
from comanip.keys import Sensor
from comanip.lift_off import LiftOff
from comanip.messages import (
    CompensatedWrench,
    JointVelocityCommand,
    Message,
    RobotState,
    SafetyCommand,
)
from comanip.model import RobotModel
from comanip.probe import NormalProbe
from comanip.tick_kernel import TickKernel
from comanip.tick_layout import pack_inputs
from comanip.touch import TouchThenPress
from comanip.wire_schema import built

from .config import ControllerConfig

__all__ = ["ControllerConfig", "ControllerLogic"]


class ControllerError(ComanipError):
    """The law produced a command that must not be sent (a bug or a broken model)."""


class ControllerLogic:
    """Matches a tick's inputs, runs the hybrid law, and holds still when it must.

    Args:
        config: Gains, limits and clock mode.
        robot: The kinematic model (built from ``config.tool`` if not given).
    """

    INPUTS = ("tool", "handle", "safety")

    def __init__(self, config: ControllerConfig, robot: RobotModel | None = None) -> None:
        self.config = config
        self.robot = robot if robot is not None else RobotModel.from_urdf(config.tool)
        self.params = config.law_params()
        # The tick compiled: contact kinematics with the tool's sag (Eq. 1-5), Eq. 18, 28-34,
        # DLS (Eq. 19-21) and the limits in one call (comanip.tick_kernel).
        self._kernel = TickKernel(self.robot, self.params, with_sag=True)
        tool_desc = self.robot.tool
        self.lever: LeverEstimator | None = (
            LeverEstimator(
                tool_desc.tool_length, tool_desc.spring_stiffness, tip_radius=tool_desc.tip_radius
            )
            if config.measure_lever
            else None
        )
        self.lift_off = (
            LiftOff(config.lift_off_N, config.lift_off_hold_s) if config.lift_off_N > 0 else None
        )
        self.touch = TouchThenPress(config.setpoint_N, config.touch_params())
        self.probe = NormalProbe(config.probe_params())
        axis = np.asarray(config.probe_axis, dtype=float)
        self._probe_axis = axis / max(float(np.linalg.norm(axis)), 1e-12)
        self.state: RobotState | None = None
        self.tool: CompensatedWrench | None = None
        self.handle: CompensatedWrench | None = None
        self.safety: SafetyCommand | None = None
        self.t_receive = dict.fromkeys(self.INPUTS, -math.inf)
        self.qd_previous = np.zeros(6)
        self._answered_stamp: float | None = None
        self._seq = 0
        self.holds = 0
        self.last_hold_reason = ""
        self.last_stale_input: str | None = None
        """The input (``tool``, ``handle``, ``safety``) the newest answer held for as stale, or
        None when it moved or held for another reason."""

    def update(self, msg: Message, now: float) -> JointVelocityCommand | None:
        """Take one input; return the command answering the newest state once decided.

        Args:
            msg: RobotState, CompensatedWrench (either sensor) or SafetyCommand.
            now: Receive time on the monotonic clock [s].
        """
        if not self.observe(msg, now):
            return None
        state = self.state
        if state is None or self._answered_stamp == state.stamp:
            return None
        reason, stale = self._hold_reason(state, now)
        if reason:
            return self._answer(state, np.zeros(6), reason, stale)
        tool, handle, safety = self.tool, self.handle, self.safety
        if tool is None or handle is None or safety is None:
            return None
        if not self._ready(state, tool, handle, safety):
            return None
        return self._answer(state, self._compute(state, tool, handle, safety), "")

    def observe(self, msg: Message, now: float) -> bool:
        """Take one input without deciding anything (a controller that is not armed keeps
        its inputs current, and answers nothing, so a state stays unanswered until it is).

        Returns:
            True if ``msg`` was one of the controller's inputs.
        """
        if isinstance(msg, RobotState):
            self.state = msg
        elif isinstance(msg, CompensatedWrench):
            if msg.sensor == Sensor.TOOL:
                self.tool = msg
                self.t_receive["tool"] = now
            else:
                self.handle = msg
                self.t_receive["handle"] = now
        elif isinstance(msg, SafetyCommand):
            self.safety = msg
            self.t_receive["safety"] = now
        else:
            return False
        return True

    def _ready(
        self,
        state: RobotState,
        tool: CompensatedWrench,
        handle: CompensatedWrench,
        safety: SafetyCommand,
    ) -> bool:
        """The inputs may answer ``state``: its own, or at most ``input_lag_periods`` older."""
        lag = self.config.input_lag_periods
        if lag == 0:
            return tool.state_stamp == handle.state_stamp == safety.state_stamp == state.stamp
        limit = (lag + 0.5) * state.period
        return (
            0.0 <= state.stamp - tool.state_stamp <= limit
            and 0.0 <= state.stamp - handle.state_stamp <= limit
            and 0.0 <= state.stamp - safety.state_stamp <= limit
        )

    def _hold_reason(self, state: RobotState, now: float) -> tuple[str, str | None]:
        """Why ``state`` is answered with a hold ("" for no hold), and the stale input if that
        is the reason."""
        if not state.can_move:
            return "robot_not_running", None
        safety = self.safety
        if (
            safety is not None
            and safety.is_faulted
            and (safety.state_stamp == state.stamp or self.config.input_lag_periods > 0)
        ):
            return "fault:" + ",".join(safety.faults), None
        if self.config.clock == "lockstep":
            return "", None
        deadline = self.config.stale_periods * state.period
        inputs = (("tool", self.tool), ("handle", self.handle), ("safety", safety))
        for name, msg in inputs:
            # Lagging the state by more than the deadline (by source stamps): stale. The tick's
            # own copy may still be on its way, so one period of slack before giving up on it.
            lagging = msg is None or state.stamp - msg.state_stamp > deadline + state.period
            if lagging or now - self.t_receive[name] > deadline:
                return f"{name}_stale", name
        return "", None

    def _compute(
        self,
        state: RobotState,
        tool: CompensatedWrench,
        handle: CompensatedWrench,
        safety: SafetyCommand,
    ) -> np.ndarray:
        # The messages were validated on receipt (finite, W in [0, 1], |n| = 1), the model
        # and the parameters were checked once: the compiled tick takes them as they are.
        normal = tool.normal
        lifting = self.lifting(state.stamp, normal, handle)
        probe, ydot_r = self._probe(state.stamp, tool, handle, safety.tool_angle), safety.ydot_r
        if self.probe.active:  # the stroke's path must stay parallel to the surface
            ydot_r = (ydot_r[0], ydot_r[1], ydot_r[2], 0.0, 0.0, 0.0)
        x = pack_inputs(
            q=state.q,
            f_s=tool.wrench_sensor[2],
            f_tool=tool.wrench_world[:3],
            f_tool_rate=tool.wrench_world_rate[:3],
            normal=normal,
            handle=handle.wrench_world,
            W=safety.W,
            ydot_r=ydot_r,
            qd_previous=self.qd_previous.tolist(),
            dt=state.period,
            lever_offset=self._lever_offset(tool, normal is not None, state.period),
            lift_speed=self.config.lift_off_speed if lifting else 0.0,  # out of contact: lifted
            setpoint=self.touch.update(
                state.stamp,
                normal is not None,
                None if safety.tool_angle is None else math.cos(safety.tool_angle),
                self.probe.finished if self.probe.params.enabled else None,
            ),
            probe=probe,
        )
        return self._kernel(x)

    def _probe(
        self,
        t: float,
        tool: CompensatedWrench,
        handle: CompensatedWrench,
        tool_angle: float | None,
    ) -> np.ndarray | None:
        """The probe's stroke velocity this tick (comanip.probe), or None."""
        if not self.probe.params.enabled:
            return None
        if self.probe.finished and tool.normal is not None:
            return None  # done for this contact (update would return None, changing nothing)
        normal = None if tool.normal is None else np.array(tool.normal)
        along = 0.0 if tool.normal is None else vec3.dot(tool.wrench_world[:3], tool.normal)
        pushed = vec3.norm(handle.wrench_world[:3]) > self.config.force_deadband_N
        return self.probe.update(
            t, normal, along, self.touch.touch_value, self._probe_axis, pushed, tool_angle
        )

    def lifting(
        self, t: float, normal: tuple[float, float, float] | None, handle: CompensatedWrench
    ) -> bool:
        """Whether the person is lifting the tool off (comanip.lift_off) at this tick, or out
        of contact has lifted it off (then no approach)."""
        if self.lift_off is None:
            return False
        pull = None if normal is None else vec3.dot(handle.wrench_world[:3], normal)
        lifting = self.lift_off.update(t, pull)
        return lifting or self.lift_off.lifted

    def _lever_offset(self, tool: CompensatedWrench, in_contact: bool, period: float) -> float:
        """The measured correction of the lever to the contact point (comanip.contact_point):
        updated in contact, kept after it; 0 when the estimate is switched off."""
        if self.lever is None:
            return 0.0
        if in_contact:
            return self.lever.update(tuple(tool.wrench_sensor), period)
        return self.lever.offset

    def _answer(
        self, state: RobotState, qd: np.ndarray, reason: str, stale: str | None = None
    ) -> JointVelocityCommand:
        self._answered_stamp = state.stamp
        self.last_stale_input = stale
        if reason:
            self.holds += 1
            self.last_hold_reason = reason
        self.qd_previous = qd
        # Built without pydantic's second pass: the stamps and seq are the state's (validated
        # on receipt) and our counter; qd, the compiled law's output, is checked finite here
        # (a sum is finite only if every term is).
        values = tuple(qd.tolist())
        if not math.isfinite(sum(values)):
            raise ControllerError(f"the law gave a non-finite joint velocity {values}")
        command = built(
            JointVelocityCommand,
            stamp=state.stamp,
            seq=self._seq,
            qd=values,
            state_stamp=state.stamp,
            state_seq=state.seq,
        )
        self._seq += 1
        return command
