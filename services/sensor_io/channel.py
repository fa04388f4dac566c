"""One sensor's channel in sensor_io: compensation, the world rotation, the §3.2 filter, the
unfiltered peak and the saturation flag (see :mod:`.core`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from comanip import vec3
from comanip.compensation_sample import compensate_reading
from comanip.filters import LowPassFilter
from comanip.messages import RawWrench
from comanip.tool import SensorSpec
from comanip.tool_params import ToolParams

if TYPE_CHECKING:
    from .config import SensorIOConfig


class Channel:
    """One sensor: its parameters (None: not identified yet), frame, filter and newest output."""

    def __init__(
        self,
        params: ToolParams | None,
        spec: SensorSpec,
        config: SensorIOConfig,
        turned_by_mount: bool = False,
    ) -> None:
        self.params = params
        # The handle's force is the person's push: it goes to the world along the sensor's own
        # (identified) axes. The tool's is not turned: the tool rides on its sensor, and the
        # controller aligns the tool's nominal axis with it (docs/choices.md).
        self.turned_by_mount = turned_by_mount
        self.fault_force = config.fault_fraction * spec.force_range
        self.fault_torque = config.fault_fraction * spec.torque_range
        self.filter = LowPassFilter(config.filter_cutoff_hz, config.sensor_rate_hz, dim=6)
        # The same filter on the wrench in the sensor's (nominal) axes: turning the world's
        # filtered wrench back with the newest rotation would mix the lag of a turning tool into
        # it (a 5 Hz filter lags 32 ms: 6 mrad at 0.2 rad/s, a few mN·m of the contact torque).
        self.filter_sensor = LowPassFilter(config.filter_cutoff_hz, config.sensor_rate_hz, dim=6)
        self.value: np.ndarray | None = None
        self.value_sensor = np.zeros(6)
        self.rate = np.zeros(6)
        self.stamp = 0.0
        self.t_receive = -math.inf
        self.saturated = False
        # The largest unfiltered |f| since the last state's answer (the force ceiling's input).
        self.peak: float | None = None

    def update(self, raw: RawWrench, R_world_sensor: np.ndarray) -> None:
        # The codec checked the reading (six finite floats) and R comes from the kinematics of
        # a checked q: the unchecked per-sample path (comanip.compensation_sample,
        # LowPassFilter.step), the same numbers as the checked one to the bit.
        wrench = raw.wrench
        raw_force = vec3.norm(wrench[:3])
        over = raw_force > self.fault_force or vec3.norm(wrench[3:]) > self.fault_torque
        # A saturated reading latches the flag; it is not fed to the filter.
        self.saturated = self.saturated or raw.saturated or over
        if self.params is None:
            return
        if raw.saturated or over:
            self._take_peak(raw_force)
            return
        contact = compensate_reading(np.asarray(wrench), R_world_sensor, self.params)
        self._take_peak(vec3.norm(contact[:3].tolist()))
        if self.turned_by_mount:
            R_mount = self.params.R_mount
            contact = np.concatenate([R_mount @ contact[:3], R_mount @ contact[3:]])
        world = np.concatenate([R_world_sensor @ contact[:3], R_world_sensor @ contact[3:]])
        out = self.filter.step(world)
        self.value, self.rate, self.stamp = out.value, out.derivative, raw.stamp
        self.value_sensor = self.filter_sensor.step(contact).value

    def _take_peak(self, force: float) -> None:
        self.peak = force if self.peak is None else max(self.peak, force)

    def take_peak(self) -> float | None:
        """The largest unfiltered |f| since the previous call, and start over."""
        peak, self.peak = self.peak, None
        return peak
