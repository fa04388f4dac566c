"""Touch, align, then press: the setpoint a new contact starts with (not in the paper).

The paper's experiment 2 presses at f_d from the first touch while the tool turns from 19° to
the normal. A tool turned about a point a few millimetres off its real tip (the lever is known
to a tolerance) drags the tip across the surface while it turns, and the friction this builds,
up to μ_s N, stays stuck in the contact once the tool stops turning: the force, whose direction
is the estimated normal (Eq. 28), leans by up to atan μ_s (3.5–9° for μ_s = 0.06–0.16), and the
tool with it (``docs/choices.md``). How large the stuck friction can get is set by the normal
force during the turn, not after it: turned at a light touch N_t and then pressed to f_d along
the now aligned axis (which drags nothing), the lean is at most atan(μ_s N_t / f_d).

So each contact starts at ``touch_fraction`` · f_d; once the tool is within ``align_deg`` of the
estimated normal (or ``timeout_s`` after the touch, so that a tool held off the normal by the
safety cone still presses), the setpoint ramps at ``press_rate`` to f_d, and stays there for the
rest of that contact (a turnaround or a lean while guided never lightens it). A new contact
(after a lift-off or a loss) starts over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ParameterError


@dataclass(frozen=True)
class TouchParams:
    """Settings of :class:`TouchThenPress`.

    Attributes:
        touch_fraction: The touch setpoint as a fraction of f_d, in (0, 1]; 1: press at f_d
            from the first touch (the paper).
        align_deg: The tool's angle to the estimated normal below which it presses [deg] > 0.
        timeout_s: Time after the touch after which it presses anyway [s] > 0.
        press_rate: Rate of the setpoint's ramp from the touch to f_d [N/s] > 0.
    """

    touch_fraction: float = 0.5
    align_deg: float = 2.0
    timeout_s: float = 3.0
    press_rate: float = 10.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.touch_fraction) and 0.0 < self.touch_fraction <= 1.0):
            raise ParameterError(
                f"touch_fraction: need a fraction in (0, 1], got {self.touch_fraction!r}"
            )
        for name in ("align_deg", "timeout_s", "press_rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name}: need a finite value > 0, got {value!r}")


class TouchThenPress:
    """The contact force setpoint of each tick: a light touch until aligned, then f_d.

    Args:
        setpoint: f_d [N] >= 0.
        params: The touch, the alignment and the ramp.
    """

    def __init__(self, setpoint: float, params: TouchParams | None = None) -> None:
        if not (math.isfinite(setpoint) and setpoint >= 0.0):
            raise ParameterError(f"setpoint: need a finite force >= 0 N, got {setpoint!r}")
        self.params = params or TouchParams()
        self.setpoint = setpoint
        self._align_cos = math.cos(math.radians(self.params.align_deg))
        self._touch = self.params.touch_fraction * setpoint
        self._since: float | None = None  # the touch's stamp; None out of contact
        self._pressing = False
        self._last = 0.0  # the previous tick's stamp in contact
        self.value = setpoint
        """This tick's setpoint [N] (f_d out of contact)."""

    @property
    def touch_value(self) -> float:
        """The setpoint a new contact is held at before it presses [N]."""
        return self._touch

    def update(
        self,
        t: float,
        in_contact: bool,
        cos_angle: float | None,
        probed: bool | None = None,
    ) -> float:
        """This tick's setpoint [N].

        Args:
            t: The state's stamp [s].
            in_contact: Whether a contact normal is estimated this tick.
            cos_angle: cos of the tool's angle to the estimated normal; None: not known yet
                (the safety layer has not seen this contact).
            probed: With a probe at each contact (:mod:`comanip.probe`): whether this
                contact's probe is behind it; the press waits for it instead of the alignment
                (the tool turns to the friction-free normal while it presses; the probe's own
                timeout bounds the wait). None: no probe.
        """
        if not in_contact:
            self._since, self._pressing, self.value = None, False, self.setpoint
            return self.value
        if self._since is None:
            self._since = self._last = t
            self.value = self._touch
        if not self._pressing:
            if probed is None:
                aligned = cos_angle is not None and cos_angle >= self._align_cos
                self._pressing = aligned or t - self._since >= self.params.timeout_s - 1e-9
            else:  # the probe ends by its own timeout or its stroke's end
                self._pressing = probed
        if self._pressing and self.value < self.setpoint:
            step = self.params.press_rate * max(t - self._last, 0.0)
            self.value = min(self.setpoint, self.value + step)
        self._last = t
        return self.value
