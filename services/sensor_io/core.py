"""The sensor_io service's logic: compensated, filtered wrenches and the contact normal, no I/O.

Per raw sample (at the sensor's rate) it removes the zero drift and, for the tool, the weight
(Eq. 27) with the rotation of the newest robot state, rotates the wrench to world axes and runs
the low-pass filter of §3.2 (value and derivative). The contact decision and the normal (Eq. 28)
come from the filtered tool force. Per robot state it returns both sensors' newest filtered
wrench, stamped with that state, so the safety and controller services can match the tick's
inputs by ``state_stamp``.

Without identified parameters (``params=None``) it returns no wrench at all: an uncompensated
reading carries the tool's weight and the offsets, which the controller would take for contact
and the operator's push. :meth:`SensorIOLogic.set_params` arms it once they are known.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from comanip import chain, vec3
from comanip import sample_kernel as sk
from comanip.chain import Chain, frame_on_last_joint
from comanip.errors import ParameterError
from comanip.filters import LowPassFilter
from comanip.hybrid import ContactNormalEstimator
from comanip.keys import Sensor
from comanip.messages import CompensatedWrench, Message, RawWrench, RobotState
from comanip.model import RobotModel
from comanip.path_tangent import WindowSlope, path_tangent
from comanip.spring import contact_lever
from comanip.tool_params import ToolParams
from comanip.ur5 import FRAME_S1

from .channel import Channel
from .config import SensorIOConfig
from .travel import RECENT_TRAVEL_S, PathEntry, StrokeTracker, moving_across, turn

#: Raw readings kept while no robot state has arrived yet (newest kept).
PENDING_LIMIT = 64


#: Largest |cos| between the tip's direction of motion and the estimated normal for the motion to
#: count as sliding (20° from the surface): the estimate is a few degrees off at most.
MAX_SLIDING_NORMAL_COSINE = math.sin(math.radians(20.0))

#: Smallest cos between the fitted direction of travel and the chord for the fit to be taken:
#: on an arc the two differ by a quarter of the turn over the window (under 5° here).
MIN_FIT_CHORD_COSINE = math.cos(math.radians(15.0))


def load_params(data: Mapping[str, Any]) -> dict[Sensor, ToolParams]:
    """Parameters per sensor from a mapping ``{"tool": {...}, "handle": {...}}``.

    Each entry is :meth:`comanip.tool_params.ToolParams.to_dict` output. A missing sensor gets
    zero parameters (no compensation); unknown sensors raise ``KeyError``.
    """
    unknown = set(data) - {s.value for s in Sensor}
    if unknown:
        raise KeyError(f"unknown sensors in the parameter file: {sorted(unknown)}")
    zero = ToolParams.offsets_only(np.zeros(3), np.zeros(3))
    return {s: ToolParams.from_dict(data[s.value]) if s.value in data else zero for s in Sensor}


class SensorIOLogic:
    """Compensation, filtering and normal estimation of both sensors.

    Args:
        config: Filter, contact thresholds, fault fraction and the tool description.
        params: Identified parameters per sensor (:func:`load_params`); None: not known yet,
            nothing is published until :meth:`set_params`.
        robot: The kinematic model (built from ``config.tool`` if not given).
    """

    def __init__(
        self,
        config: SensorIOConfig,
        params: Mapping[Sensor, ToolParams] | None,
        robot: RobotModel | None = None,
    ) -> None:
        self.config = config
        self.robot = robot if robot is not None else RobotModel.from_urdf(config.tool)
        walk = Chain.from_model(self.robot)
        s1 = frame_on_last_joint(self.robot, FRAME_S1)
        self._frames = (*walk.joints, *s1, walk.R_s2, walk.p_s2)
        self.channels = {
            Sensor.HANDLE: Channel(
                None if params is None else params[Sensor.HANDLE],
                config.tool.handle_sensor,
                config,
                turned_by_mount=True,
            ),
            Sensor.TOOL: Channel(
                None if params is None else params[Sensor.TOOL], config.tool.tool_sensor, config
            ),
        }
        # The contact's hysteresis and the normal's own, slower filter: friction chatter tilts
        # the contact force by up to atan(μ) either way at a high rate; averaged longer, its
        # direction is the normal's. Both run compiled on the state vector _n
        # (comanip.sample_kernel.normal_sample); these two check the settings and design it.
        ContactNormalEstimator(config.contact_on_N, config.contact_off_N)
        slow = LowPassFilter(config.normal_cutoff_hz, config.sensor_rate_hz, dim=3)
        self._n = np.zeros(sk.N_SIZE)
        self._k = np.zeros(sk.K_SIZE)
        self._k[sk.K_AD : sk.K_BD + 2] = sk.filter_constants(slow._Ad, slow._Bd)
        self._k[sk.K_ON] = config.contact_on_N
        self._k[sk.K_OFF] = config.contact_off_N
        self._k[sk.K_CONE] = math.radians(max(config.friction_cone_deg, 0.0))
        self._k[sk.K_HOLD_RADIUS] = config.hold_radius_m
        self._rotations: dict[Sensor, np.ndarray] | None = None
        # (stamp, tip, tool axis) over the sliding window, world.
        self._tip_path: deque[PathEntry] = deque()
        # Its suffix from the newest entry RECENT_TRAVEL_S old (see _sliding_direction).
        self._recent_path: deque[PathEntry] = deque()
        # The tip's least-squares velocity over the same window: the direction of travel.
        self._tip_slope = WindowSlope(config.sliding_window_s)
        # The normal from the newest two opposite legs of the travel (comanip.stroke_normal),
        # held where the tip stops after them.
        self._stroke = StrokeTracker(config)
        self._seq = {s: 0 for s in Sensor}
        #: States answered without a sensor's wrench because its newest reading was too old.
        self.stale_answers = {s: 0 for s in Sensor}
        # Readings that arrive before the first state (the sim's samples of tick 0) wait for
        # its rotation, so the first state is answered too (the lockstep needs every tick).
        self._pending: list[RawWrench] = []
        # Lockstep: the newest raw seq taken per sensor, and a state that named samples not
        # yet here (answered when they come, or when the state is sent again).
        self._raw_seen = {s: -1 for s in Sensor}
        self._deferred: RobotState | None = None

    @property
    def calibrated(self) -> bool:
        """True once both sensors have parameters: the wrenches are published."""
        return all(channel.params is not None for channel in self.channels.values())

    @property
    def _in_contact(self) -> bool:
        """The tool's contact decision (hysteresis on the filtered |f|)."""
        return bool(self._n[sk.N_IN_CONTACT])

    @property
    def _normal(self) -> np.ndarray | None:
        """The estimated contact normal, world (None out of contact)."""
        n = self._n
        return n[sk.N_NORMAL : sk.N_NORMAL + 3].copy() if n[sk.N_HAS_NORMAL] else None

    def _set_vector(self, flag: int, at: int, value: np.ndarray | vec3.Vec3 | None) -> None:
        self._n[flag] = 0.0 if value is None else 1.0
        if value is not None:
            self._n[at : at + 3] = value

    def set_params(self, params: Mapping[Sensor, ToolParams]) -> None:
        """Arm with identified parameters (once; a calibrated logic refuses new ones).

        The filters start from the first compensated reading after this call.

        Raises:
            ParameterError: If parameters are set already: swapping them under a running
                controller would be a step in its force inputs.
        """
        if self.calibrated:
            raise ParameterError("sensor_io: parameters are set once, at start or at arming")
        for sensor, channel in self.channels.items():
            channel.params = params[sensor]

    def update(self, msg: Message, now: float) -> list[CompensatedWrench]:
        """Take one input; a robot state returns the tick's two wrenches (none before the
        parameters are known).

        Args:
            msg: A RawWrench or a RobotState.
            now: Receive time on the monotonic clock [s]; in realtime a sensor whose newest
                reading is older than its deadline at a state is left out of the answer.
        """
        if isinstance(msg, RawWrench):
            sensor = Sensor(msg.sensor)
            self._raw_seen[sensor] = max(self._raw_seen[sensor], msg.seq)
            self._on_raw(msg, now)
            deferred = self._deferred
            if deferred is not None and self._has_samples(deferred):
                self._deferred = None
                return self._on_state(deferred, now)
            return []
        if isinstance(msg, RobotState):
            resent = self._deferred is not None and self._deferred.stamp == msg.stamp
            self._deferred = None
            if not resent and not self._has_samples(msg):
                # A state can overtake the samples published before it; answered with fewer,
                # the run would depend on the delivery order. A resend is answered as is.
                self._deferred = msg
                return []
            return self._on_state(msg, now)
        return []

    def _has_samples(self, state: RobotState) -> bool:
        """Lockstep: whether every raw sample the state names has been taken (realtime, or a
        source that names none: always)."""
        if self.config.clock != "lockstep" or state.raw_seq is None:
            return True
        handle, tool = state.raw_seq
        return self._raw_seen[Sensor.HANDLE] >= handle and self._raw_seen[Sensor.TOOL] >= tool

    def _on_raw(self, raw: RawWrench, now: float) -> None:
        if self._rotations is None:
            self._pending = [*self._pending[-(PENDING_LIMIT - 1) :], raw]
            return
        sensor = Sensor(raw.sensor)
        channel = self.channels[sensor]
        channel.t_receive = now
        channel.update(raw, self._rotations[sensor])
        if sensor == Sensor.TOOL and channel.value is not None:
            # Coulomb friction opposes the sliding tip: f = N n − μ_k N v̂, with v̂ ⊥ n (the tip
            # moves on the surface), so the part of the slow force along v̂ is the friction and
            # is taken out; where the tip stopped at the point its normal was measured free of
            # friction, that normal is held (the force now holds static friction of any sign);
            # just after the touch, before the slow filter has caught up, the fast direction;
            # then the friction cone of the slow force (comanip.sample_kernel.normal_sample).
            sk.normal_sample(np.ascontiguousarray(channel.value[:3]), self._n, self._k)

    def _sliding_direction(self, state: RobotState, T_world_S2: np.ndarray) -> np.ndarray | None:
        """The unit direction of the tip's travel over the last ``sliding_window_s``, world,
        while in contact, longer than ``sliding_distance_m`` and within 20° of the estimated
        surface; else None.

        The travel is from the tip's path (sensor II's placement and the lever L − δx of
        Eq. 3), not the velocity: tangent to a plane whatever the force loop does along the
        normal (pressing moves the sensor, not the tip), and smooth where a velocity from noisy
        δx rates would not be; the chord's direction, or with ``sliding_fit`` the end of a
        quadratic fit to the path (the tangent now on a curve, comanip.path_tangent).
        """
        channel, normal, config = self.channels[Sensor.TOOL], self._normal, self.config
        tool, tool_desc = channel.value, config.tool
        path, recent_path = self._tip_path, self._recent_path
        if not (config.sliding_normal and self._in_contact) or tool is None:
            path.clear()
            recent_path.clear()
            self._tip_slope.clear()
            return None
        # On floats (a few dozen operations on 3-vectors, each a µs through numpy).
        stamp = state.stamp
        z0, z1, z2 = T_world_S2[:3, 2].tolist()
        p0, p1, p2 = T_world_S2[:3, 3].tolist()
        f0, f1, f2 = tool[:3].tolist()
        lever = contact_lever((z0 * f0 + z1 * f1) + z2 * f2, tool_desc)
        tip = (p0 + lever * z0, p1 + lever * z1, p2 + lever * z2)
        z = (z0, z1, z2)
        self._set_vector(sk.N_HAS_TIP, sk.N_TIP, tip)
        entry = (stamp, tip, z)
        path.append(entry)
        recent_path.append(entry)
        if config.sliding_slope:  # off by default: no fit kept on the hot path
            self._tip_slope.push(stamp, np.array(tip))
        while len(path) > 1 and stamp - path[0][0] > config.sliding_window_s:
            path.popleft()
        # recent_path is the suffix of path from the newest entry at least RECENT_TRAVEL_S old
        # (or from path's first): what a search back through path would find, kept in O(1).
        while recent_path[0][0] < path[0][0]:
            recent_path.popleft()
        while len(recent_path) > 1 and stamp - recent_path[1][0] >= RECENT_TRAVEL_S:
            recent_path.popleft()
        start = path[0][1]
        chord = (tip[0] - start[0], tip[1] - start[1], tip[2] - start[2])
        length = vec3.norm(chord)
        # A tool turning about a point off the nominal tip moves that tip by the lever's
        # error times the turn, sliding or not: only travel beyond it counts.
        tolerance = config.sliding_lever_tolerance_m
        if normal is None or length <= config.sliding_distance_m + tolerance * turn(path[0][2], z):
            return None
        # And moving now: just after a stop the chord is still long, but the force already
        # holds static friction, which is not along it.
        n = normal.tolist()
        if moving_across(recent_path, stamp, n, config) is None:
            return None
        direction: np.ndarray = np.array(chord) / length
        # The fitted velocity, where it agrees with the chord (a path that turns back, a stop
        # or a turnaround, has a short fitted velocity of any direction: the chord then).
        velocity = self._tip_slope.slope() if config.sliding_slope else None
        speed = 0.0 if velocity is None else vec3.norm(velocity.tolist())
        if velocity is not None and speed > 0.0:
            fitted_line = velocity / speed
            if float(fitted_line @ direction) >= MIN_FIT_CHORD_COSINE:
                direction = fitted_line
        if config.sliding_fit:
            times = np.fromiter((p[0] for p in path), float, len(path))
            points = np.array([p[1] for p in path])
            fitted = path_tangent(times, points, config.sliding_fit_age_s)
            # A path that turns back (a stop, a turnaround) is no arc: keep the chord then.
            if fitted is not None and float(fitted @ direction) >= MIN_FIT_CHORD_COSINE:
                direction = fitted
        if abs(vec3.dot(direction.tolist(), n)) > MAX_SLIDING_NORMAL_COSINE:
            return None  # mostly pressing on the surface or leaving it: not sliding
        return direction

    def _stroke_step(self, stamp: float) -> None:
        """Feed the stroke tracker one state; where the tip stops after two opposite legs,
        hold their normal there (the kernel's held normal, which the next sliding sample
        replaces; services/sensor_io/travel.py)."""
        tool = self.channels[Sensor.TOOL].value
        normal = self._normal if self._in_contact and self._recent_path else None
        if normal is None or tool is None:
            self._stroke.clear()
            return
        held = self._stroke.step(stamp, self._recent_path, normal, tool)
        if held is not None:
            tip = self._recent_path[-1][1]
            self._set_vector(sk.N_HAS_HELD, sk.N_HELD, held)
            self._set_vector(sk.N_HAS_HELD_TIP, sk.N_HELD_TIP, tip)

    def _raw_deadline(self, state: RobotState) -> float:
        """Largest age [s] of a sensor's newest reading that is still published."""
        own = 3.0 / self.config.sensor_rate_hz
        return max(self.config.raw_timeout_periods * state.period, own)

    def _on_state(self, state: RobotState, now: float) -> list[CompensatedWrench]:
        # Both sensors' placements from one compiled walk of the chain (the model's
        # sensor_placements to 1e-12, tests/test_tick_kernel.py); fresh arrays, which the
        # compiled per-sample call takes as they are (comanip.sample_kernel).
        T_world_S1, T_world_S2 = chain.two_frames(np.array(state.q), *self._frames)
        R_S1, R_S2 = T_world_S1[:3, :3], T_world_S2[:3, :3]
        self._rotations = {Sensor.HANDLE: R_S1, Sensor.TOOL: R_S2}
        self._set_vector(sk.N_HAS_SLIDING, sk.N_SLIDING, self._sliding_direction(state, T_world_S2))
        if self.config.stroke_normal:
            self._stroke_step(state.stamp)
        pending, self._pending = self._pending, []
        for raw in pending:
            self._on_raw(raw, now)
        out = []
        deadline = self._raw_deadline(state)
        for sensor, channel in self.channels.items():
            if channel.value is None:
                continue
            if self.config.clock == "realtime" and now - channel.t_receive > deadline:
                # A silent sensor (a device that stopped streaming) must not be answered with
                # its last value under a fresh stamp: left out, the controller holds still.
                self.stale_answers[sensor] += 1
                continue
            world = channel.value
            in_contact = sensor == Sensor.TOOL and self._in_contact
            peak = channel.take_peak() if sensor == Sensor.TOOL else None
            normal = self._normal if in_contact else None
            out.append(
                CompensatedWrench(
                    stamp=channel.stamp,
                    seq=self._seq[sensor],
                    sensor=sensor.value,
                    # Python floats (tolist), the same values as numpy's scalars.
                    wrench_sensor=tuple(channel.value_sensor.tolist()),
                    wrench_world=tuple(world.tolist()),
                    wrench_world_rate=tuple(channel.rate.tolist()),
                    in_contact=in_contact,
                    normal=None if normal is None else tuple(normal.tolist()),
                    normal_held=normal is not None and bool(self._n[sk.N_IS_HELD]),
                    saturated=channel.saturated,
                    force_peak=peak,
                    state_stamp=state.stamp,
                )
            )
            self._seq[sensor] += 1
        return out
