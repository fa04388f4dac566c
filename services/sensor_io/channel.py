"""One sensor's channel in sensor_io: compensation, the world rotation, the §3.2 filter, the
unfiltered peak and the saturation flag (see :mod:`.core`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from comanip import sample_kernel as sk
from comanip import vec3
from comanip.filters import LowPassFilter
from comanip.messages import RawWrench
from comanip.tool import SensorSpec
from comanip.tool_params import ToolParams

if TYPE_CHECKING:
    from .config import SensorIOConfig


class Channel:
    """One sensor: its parameters (None: not identified yet), frame, filters and newest output.

    The per-reading work is one compiled call (:func:`comanip.sample_kernel.channel_sample`)
    on the filters' state ``_s``; :attr:`value`, :attr:`rate` and :attr:`value_sensor` are views
    of that state, valid until the next reading (copy to keep one).
    """

    def __init__(
        self,
        params: ToolParams | None,
        spec: SensorSpec,
        config: SensorIOConfig,
        turned_by_mount: bool = False,
    ) -> None:
        # The handle's force is the person's push: it goes to the world along the sensor's own
        # (identified) axes. The tool's is not turned: the tool rides on its sensor, and the
        # controller aligns the tool's nominal axis with it (docs/choices.md).
        self.turned_by_mount = turned_by_mount
        self.fault_force = config.fault_fraction * spec.force_range
        self.fault_torque = config.fault_fraction * spec.torque_range
        # The §3.2 filter, on the world wrench and, the same filter, on the wrench in the
        # sensor's (nominal) axes: turning the world's filtered wrench back with the newest
        # rotation would mix the lag of a turning tool into it (a 5 Hz filter lags 32 ms:
        # 6 mrad at 0.2 rad/s, a few mN·m of the contact torque).
        design = LowPassFilter(config.filter_cutoff_hz, config.sensor_rate_hz, dim=6)
        self._c = np.zeros(sk.C_SIZE)
        self._c[sk.C_AD : sk.C_BD + 2] = sk.filter_constants(design._Ad, design._Bd)
        self._c[sk.C_TURNED] = 1.0 if turned_by_mount else 0.0
        self._c[sk.C_FAULT_FORCE] = self.fault_force
        self._c[sk.C_FAULT_TORQUE] = self.fault_torque
        self._s = np.zeros((sk.S_ROWS, 6))
        self._r = np.zeros(sk.R_SIZE)
        self._gravity_map = np.zeros((6, 3))
        self._offset = np.zeros(6)
        self._R_mount = np.eye(3)
        self._params: ToolParams | None = None
        self.params = params
        self.stamp = 0.0
        self.t_receive = -math.inf
        self.saturated = False
        # The largest unfiltered |f| since the last state's answer (the force ceiling's input).
        self.peak: float | None = None

    @property
    def params(self) -> ToolParams | None:
        """The identified parameters (None: not identified yet, nothing is filtered)."""
        return self._params

    @params.setter
    def params(self, params: ToolParams | None) -> None:
        self._params = params
        if params is None:
            return
        # Writable, contiguous copies: the compiled call's argument types.
        self._gravity_map = np.array(params._gravity_map, dtype=np.float64, order="C")
        self._offset = np.array(params.offset_wrench, dtype=np.float64, order="C")
        self._R_mount = np.array(params.R_mount, dtype=np.float64, order="C")
        self._c[sk.C_MOUNTED] = 1.0 if np.any(params.mount_rotation) else 0.0
        self._c[sk.C_SPRING] = params.spring_compliance
        self._c[sk.C_G] = params.G

    @property
    def value(self) -> np.ndarray | None:
        """The filtered wrench, world axes (None before the first filtered reading)."""
        return self._s[sk.S_WORLD] if self._s[sk.S_STARTED, 0] != 0.0 else None

    @property
    def rate(self) -> np.ndarray:
        """Its derivative [N/s, N·m/s] (zero before the first filtered reading)."""
        rate: np.ndarray = self._s[sk.S_WORLD + 1]
        return rate

    @property
    def value_sensor(self) -> np.ndarray:
        """The filtered wrench in the sensor's (nominal) axes."""
        sensor: np.ndarray = self._s[sk.S_SENSOR]
        return sensor

    def update(self, raw: RawWrench, R_world_sensor: np.ndarray) -> None:
        # The codec checked the reading (six finite floats) and R comes from the kinematics of
        # a checked q: the compiled, unchecked path.
        if self._params is None or raw.saturated:
            wrench = raw.wrench
            raw_force = vec3.norm(wrench[:3])
            over = raw_force > self.fault_force or vec3.norm(wrench[3:]) > self.fault_torque
            # A saturated reading latches the flag; it is not fed to the filter.
            self.saturated = self.saturated or raw.saturated or over
            if self._params is not None:
                self._take_peak(raw_force)
            return
        r = self._r
        sk.channel_sample(
            np.array(raw.wrench),
            R_world_sensor,
            self._gravity_map,
            self._offset,
            self._R_mount,
            self._c,
            self._s,
            r,
        )
        if r[sk.R_OVER] != 0.0:
            self.saturated = True
            self._take_peak(float(r[sk.R_RAW_FORCE]))
            return
        self._take_peak(float(r[sk.R_PEAK]))
        self.stamp = raw.stamp

    def _take_peak(self, force: float) -> None:
        self.peak = force if self.peak is None else max(self.peak, force)

    def take_peak(self) -> float | None:
        """The largest unfiltered |f| since the previous call, and start over."""
        peak, self.peak = self.peak, None
        return peak
