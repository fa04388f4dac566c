"""What a lockstep run's runner hears: every message of the run, kept by the stamp of the state
it belongs to, and turned into the run's :class:`~comanip.services.lab.recording.Recording`."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from comanip.codec import DecodeError
from comanip.keys import Keys, Sensor
from comanip.messages import (
    CompensatedWrench,
    JointVelocityCommand,
    Message,
    RobotState,
    SafetyCommand,
)

from ..lab.recording import Recording
from ..runtime.decoding import decoding
from ..sim.control import SimStatus
from ..sim.truth import SimTruth

#: Longest wait after the run for the answers of its last recorded state [s] (they come in ms).
LAST_ANSWERS_S = 2.0


class RunRecorder:
    """Collects every message of the run by the stamp of the state it belongs to."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.states: dict[float, RobotState] = {}
        self.truth: dict[float, SimTruth] = {}
        self.wrenches: dict[tuple[str, float], CompensatedWrench] = {}
        self.safety: dict[float, SafetyCommand] = {}
        self.commands: dict[float, JointVelocityCommand] = {}
        self.status: SimStatus | None = None
        self.finished = threading.Event()
        self.bad_payloads = 0

    def handler(
        self, model: type[Message], store: Callable[[Any], None]
    ) -> Callable[[zenoh.Sample], None]:
        def stored(msg: Message) -> None:
            with self.lock:
                store(msg)

        def bad(_exc: DecodeError) -> None:
            with self.lock:
                self.bad_payloads += 1

        return decoding(model, stored, bad)

    def on_status(self, msg: SimStatus) -> None:
        self.status = msg
        if msg.state in ("done", "failed"):
            self.finished.set()

    def await_answers(self, timeout_s: float = LAST_ANSWERS_S) -> bool:
        """Wait until the last state that is recorded (the one before the sim's last, whose
        command the sim waited for) has its wrenches, safety command and command here too:
        they reach this process on other subscribers than "done". True if within
        ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self.lock:
                stamps = sorted(self.states)
                if len(stamps) < 2:
                    return True
                last = stamps[-2]
                if (
                    (Sensor.TOOL.value, last) in self.wrenches
                    and (Sensor.HANDLE.value, last) in self.wrenches
                    and last in self.safety
                    and last in self.commands
                ):
                    return True
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)

    def recording(self) -> Recording:
        """The run's rows, one a state but the last: the sim says "done" without waiting for
        the answers to its last state, so whether they had arrived was a race (two lockstep
        runs of one scenario differed in that row alone)."""
        rec = Recording()
        nan3, nan6 = [math.nan] * 3, [math.nan] * 6
        for stamp in sorted(self.states)[:-1]:
            state, truth = self.states[stamp], self.truth.get(stamp)
            tool = self.wrenches.get((Sensor.TOOL.value, stamp))
            handle = self.wrenches.get((Sensor.HANDLE.value, stamp))
            safety, command = self.safety.get(stamp), self.commands.get(stamp)
            if truth is None:
                continue
            rec.append(
                t=stamp,
                q=state.q,
                qd=state.qd,
                qd_cmd=command.qd if command else nan6,
                p_contact=truth.tip,
                tool_axis=truth.axis,
                f_contact=truth.contact_force,
                in_contact=float(truth.in_contact),
                surface_normal=truth.normal if truth.normal is not None else nan3,
                f_tool_est=tool.wrench_world[:3] if tool else nan3,
                normal_est=tool.normal if tool and tool.normal is not None else nan3,
                f_handle_est=handle.wrench_world if handle else nan6,
                f_handle_true=truth.hand_wrench,
                target=truth.target if truth.target is not None else nan3,
                W=safety.W if safety else nan6,
                signed_distance=(
                    safety.signed_distance
                    if safety and safety.signed_distance is not None
                    else math.nan
                ),
                tool_angle_est=(
                    safety.tool_angle if safety and safety.tool_angle is not None else math.nan
                ),
                edge_weight=safety.edge_weight if safety else math.nan,
            )
        return rec


def subscribe(session: zenoh.Session, keys: Keys, rec: RunRecorder) -> list[Any]:
    def by_stamp(table: dict[float, Any]) -> Callable[[Any], None]:
        return lambda msg: table.__setitem__(msg.stamp, msg)

    def by_state_stamp(table: dict[float, Any]) -> Callable[[Any], None]:
        return lambda msg: table.__setitem__(msg.state_stamp, msg)

    def wrench(msg: CompensatedWrench) -> None:
        rec.wrenches[(msg.sensor, msg.state_stamp)] = msg

    subscriptions: list[tuple[str, type[Message], Callable[[Any], None]]] = [
        (keys.robot_state, RobotState, by_stamp(rec.states)),
        (keys.sim_truth, SimTruth, by_stamp(rec.truth)),
        (keys.safety_command, SafetyCommand, by_state_stamp(rec.safety)),
        (keys.joint_velocity_cmd, JointVelocityCommand, by_state_stamp(rec.commands)),
        (keys.ft_wrench(Sensor.TOOL), CompensatedWrench, wrench),
        (keys.ft_wrench(Sensor.HANDLE), CompensatedWrench, wrench),
        (keys.sim_status, SimStatus, rec.on_status),
    ]
    return [
        session.declare_subscriber(key, rec.handler(model, store))
        for key, model, store in subscriptions
    ]
