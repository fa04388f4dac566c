"""A short stroke at each new contact that measures the normal free of friction (not in the paper).

At rest the contact force of Eq. 28 is the normal reaction plus whatever static friction the
touch left in the contact, up to μ_s N: its direction, the estimated normal, can lean by up to
atan μ_s (3.5–9° for μ_s = 0.06–0.16), and a tool aligned with it stays leaned, since nothing
at rest tells the stuck friction from the normal. Sliding does: kinetic friction lies along the
tip's travel, which is tangent to the surface, and sensor_io takes the force's component along
it out of the normal and keeps that normal once the tip stops (``sliding_normal``,
``hold_radius_m``; ``docs/choices.md``).

So once a new contact's force has settled on the touch setpoint and the tool has turned within
``start_angle`` of the estimated normal (or ``aligned_by`` after the touch: sensor_io reads the
force across the tool axis from the torque over the nominal lever, whose tolerance errs by its
fraction times the tool's tilt during the stroke), the controller slides the tip
``stroke`` out and back along ``axis`` (world axes, projected on the tangent plane) at ``speed``:
a trapezoid of velocity, ``ramp`` long at each change, that ends where it began. During the
stroke the tool's orientation is held (a turn would move the nominal tip by the lever's error
times the turn and tilt its path out of the surface) and so is the setpoint (a changing force
changes δx and the tip's height); after it the setpoint ramps to f_d and the tool turns to the
friction-free normal.

The stroke is a velocity added to the person's guiding velocity before Eq. 31 and Eq. 34, so
the safety weights W and the tangent projection act on it as on a push. It is abandoned, for
the rest of the contact, as soon as the person pushes the handle past the guiding deadband
(the person's motion slides the tip anyway), and skipped when the force does not settle within
``timeout`` of the touch. Each new contact, after a lift-off or a loss, probes again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ._typing import FloatArray
from .errors import ParameterError


@dataclass(frozen=True)
class ProbeParams:
    """Settings of :class:`NormalProbe`.

    Attributes:
        stroke: How far the tip goes out (and back) [m] >= 0; 0: no probe (the paper).
        speed: The stroke's speed [m/s] > 0.
        ramp: Time of each change of speed [s] > 0.
        settle_band: The force along the normal is settled within this of the touch
            setpoint [N] > 0 ...
        settle_time: ... for this long [s] >= 0 ...
        wait: ... and no earlier than this after the touch [s] >= 0.
        timeout: No probe when the force has not settled this long after the touch [s] > 0.
        start_angle: The stroke waits until the tool is within this of the estimated normal
            [rad] > 0 (inf: it does not wait) ...
        aligned_by: ... or this long after the touch, whichever is first [s] >= 0.
    """

    stroke: float = 0.003
    speed: float = 0.005
    ramp: float = 0.1
    settle_band: float = 0.5
    settle_time: float = 0.1
    wait: float = 0.3
    timeout: float = 3.0
    start_angle: float = math.radians(3.0)
    aligned_by: float = 1.5

    def __post_init__(self) -> None:
        checks = (
            ("stroke", self.stroke >= 0.0),
            ("speed", self.speed > 0.0),
            ("ramp", self.ramp > 0.0),
            ("settle_band", self.settle_band > 0.0),
            ("settle_time", self.settle_time >= 0.0),
            ("wait", self.wait >= 0.0),
            ("timeout", self.timeout > 0.0),
            ("aligned_by", self.aligned_by >= 0.0),
        )
        for name, ok in checks:
            value = getattr(self, name)
            if not (math.isfinite(value) and ok):
                raise ParameterError(f"probe {name}: out of range, got {value!r}")
        if not self.start_angle > 0.0:  # inf allowed: no wait
            raise ParameterError(f"probe start_angle: must be > 0, got {self.start_angle!r}")

    @property
    def enabled(self) -> bool:
        """Whether a new contact is probed at all."""
        return self.stroke > 0.0

    @property
    def cruise(self) -> float:
        """Time at full speed in each direction [s]: the stroke less what the ramps cover."""
        return max(self.stroke / self.speed - self.ramp, 0.0)

    @property
    def duration(self) -> float:
        """The whole stroke, out and back [s]."""
        return 2.0 * (self.cruise + 2.0 * self.ramp)


class ProbePhase(Enum):
    """Where a contact's probe stands."""

    IDLE = "idle"  # out of contact
    WAITING = "waiting"  # in contact, the force not settled yet
    STROKE = "stroke"  # sliding out and back
    DONE = "done"  # finished, abandoned or skipped: nothing more in this contact


class NormalProbe:
    """The stroke velocity of each tick (module docstring).

    Args:
        params: The stroke and when it starts.
    """

    def __init__(self, params: ProbeParams | None = None) -> None:
        self.params = params or ProbeParams()
        self.phase = ProbePhase.IDLE
        self.probes = 0
        """Strokes started since construction (a counter for the logs and tests)."""
        self._touch = 0.0
        self._unsettled = 0.0  # the last tick whose force was outside the band
        self._start = 0.0
        self._direction: FloatArray = np.zeros(3)

    @property
    def active(self) -> bool:
        """Whether a stroke is under way (hold the orientation and the setpoint)."""
        return self.phase is ProbePhase.STROKE

    @property
    def finished(self) -> bool:
        """Whether this contact's probe is behind it (done, abandoned or skipped)."""
        return self.phase is ProbePhase.DONE

    def update(
        self,
        t: float,
        normal: FloatArray | None,
        force_along_normal: float,
        touch_setpoint: float,
        axis: FloatArray,
        pushed: bool,
        tool_angle: float | None = None,
    ) -> FloatArray | None:
        """This tick's stroke velocity [m/s], world axes, (3,), or None (no stroke).

        Args:
            t: The state's stamp [s].
            normal: The estimated contact normal (unit), or None out of contact.
            force_along_normal: The measured contact force along it [N].
            touch_setpoint: The setpoint the touch holds [N].
            axis: The stroke's direction before projection, world axes (unit; a lab points
                it where the part leaves room). Along the normal: no probe in this contact.
            pushed: Whether the person pushes the handle past the guiding deadband.
            tool_angle: The tool axis's angle to the estimated normal [rad], or None.
        """
        params = self.params
        if normal is None:
            self.phase = ProbePhase.IDLE
            return None
        if self.phase is ProbePhase.IDLE:
            self.phase = ProbePhase.DONE if not params.enabled else ProbePhase.WAITING
            self._touch = self._unsettled = t
        if self.phase is ProbePhase.DONE:
            return None
        if pushed:
            self.phase = ProbePhase.DONE
            return None
        if self.phase is ProbePhase.WAITING:
            if abs(force_along_normal - touch_setpoint) > params.settle_band:
                self._unsettled = t
            since = t - self._touch
            if since >= params.timeout:
                self.phase = ProbePhase.DONE
                return None
            if since < params.wait or t - self._unsettled < params.settle_time:
                return None
            turning = tool_angle is not None and tool_angle > params.start_angle
            if turning and since < params.aligned_by:
                return None
            across = axis - float(axis @ normal) * normal
            size = float(np.linalg.norm(across))
            if size < 0.1:  # the axis within 6° of the normal: no tangent to slide along
                self.phase = ProbePhase.DONE
                return None
            self._direction = across / size
            self._start = t
            self.phase = ProbePhase.STROKE
            self.probes += 1
        s = t - self._start
        half = 0.5 * params.duration
        if s >= 2.0 * half:
            self.phase = ProbePhase.DONE
            return None
        u = s if s < half else s - half
        gain = min(1.0, u / params.ramp, (half - u) / params.ramp)
        sign = 1.0 if s < half else -1.0
        out: FloatArray = (sign * params.speed * max(gain, 0.0)) * self._direction
        return out
