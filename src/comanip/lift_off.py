"""Letting go: a person pulling the handle firmly away from the surface lifts the tool off.

In contact, Eq. (31) projects the person's push on the tangent plane and Eq. (32) presses at
f_d: no pull of the handle can end a contact (issue 11). Here a pull away from the surface, the
handle force along the normal n (out of the surface) above ``threshold`` [N] for ``hold_s``,
starts a lift: the controller stops pressing, retracts along n and lets the person's force act
along n as well (:class:`comanip.control_law.ControlInputs` ``lift_speed``), until the contact
ends. Relaxing the pull below ``release`` · ``threshold`` before then resumes the pressing.
Once the contact has ended the lift is over: the tool is in free space, guided as there (without
the approach along its axis that finds a surface when nobody guides, which would put it straight
back), and the next contact — the person pushing the tool back on — is pressed at f_d again.

The person's ordinary push while pressing is not a pull away: guiding along the surface, the
handle force lies mostly across n; pressing the tool on, along −n. The threshold is what the
person must add on purpose; the hold keeps a knock from lifting the tool.
"""

from __future__ import annotations

import math

from comanip.errors import ParameterError


class LiftOff:
    """Whether the tool is being lifted off, tick by tick.

    Args:
        threshold: Pull along n that starts a lift [N], > 0.
        hold_s: For this long [s], >= 0.
        release: A lift stops, the contact still on, below this fraction of the threshold [-],
            in [0, 1].
    """

    def __init__(self, threshold: float, hold_s: float, release: float = 0.5) -> None:
        if not (math.isfinite(threshold) and threshold > 0.0):
            raise ParameterError(f"threshold must be > 0 N, got {threshold!r}")
        if not (math.isfinite(hold_s) and hold_s >= 0.0):
            raise ParameterError(f"hold_s must be >= 0 s, got {hold_s!r}")
        if not 0.0 <= release <= 1.0:
            raise ParameterError(f"release must be in [0, 1], got {release!r}")
        self.threshold = threshold
        self.hold_s = hold_s
        self.release = release
        self.lifting = False
        #: The contact ended by a lift and no contact since: no approach to find the surface
        #: again (experiment 2's), the person lifted the tool away from it.
        self.lifted = False
        self._pulled_since: float | None = None

    def update(self, t: float, pull: float | None) -> bool:
        """Take one tick: time ``t`` [s] and the handle force along the contact normal [N]
        (None out of contact); True while lifting."""
        if pull is None:  # out of contact: the lift, if any, has done its job
            self.lifted = self.lifted or self.lifting
            self.lifting, self._pulled_since = False, None
            return False
        self.lifted = False
        if self.lifting:
            if pull < self.release * self.threshold:
                self.lifting = False
            return self.lifting
        if pull < self.threshold:
            self._pulled_since = None
            return False
        if self._pulled_since is None:
            self._pulled_since = t
        if t - self._pulled_since >= self.hold_s - 1e-9:  # stamps are sums of float periods
            self.lifting, self._pulled_since = True, None
        return self.lifting
