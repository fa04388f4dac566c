"""speedJ as the UR executes it: a command acts ``speedj_delay_s`` after it arrives (queued with
the physics step it takes effect at), through a first-order lag, at most the acceleration limit
on every joint with the change's direction kept; the servo's reference position integrates the
reference velocity (the trapezoid rule). :class:`~.core.SimCore` feeds its rows to MuJoCo's
position and velocity actuators.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from comanip._typing import FloatArray
from comanip.scenario import Arm
from comanip.ur5 import NUM_JOINTS


class SpeedjServo:
    """The servo's reference (q_ref, v) and the commands on their way to it.

    Args:
        q_start: The reference position at the start [rad], shape (6,).
        arm: The arm's speedJ delay and lag.
        dt: The physics step [s].
        accel_limit: speedJ's joint acceleration limit [rad/s²].
    """

    def __init__(self, q_start: FloatArray, arm: Arm, dt: float, accel_limit: float) -> None:
        self._dt = dt
        self.accel_limit = accel_limit
        self.q_ref = q_start.copy()
        self.v_ref = np.zeros(NUM_JOINTS)
        self._delay_steps = round(arm.speedj_delay_s / dt)
        tau = arm.speedj_time_constant_s
        self._lag_gain = dt / (tau + dt)
        self._queued: deque[tuple[int, list[float]]] = deque()
        self._acting = [0.0] * NUM_JOINTS
        self._lagged = [0.0] * NUM_JOINTS

    def command(self, step: int, qd: list[float]) -> None:
        """A command that arrived at physics step ``step``: it acts from ``step + 1`` plus the
        delay."""
        self._queued.append((step + 1 + self._delay_steps, qd))

    def hold_rows(self, n: int) -> list[list[float]]:
        """n steps holding the reference where it is, at rest."""
        row = [*self.q_ref.tolist(), *([0.0] * NUM_JOINTS)]
        return [row] * n

    def rows(self, step: int, n: int) -> list[list[float]]:
        """Servo inputs (q_ref, v) of the n physics steps after ``step``, 12 floats each;
        advances both.

        Each step the command in effect is the newest queued one whose time has come (the
        delay); the lagged reference u follows it, u ← u + dt/(τ + dt) (c − u) (u = c for
        τ = 0); v moves toward u by at most a·dt on every joint, the whole change scaled so its
        direction is kept; the trapezoid rule integrates q_j = q_{j−1} + dt (v_{j−1} + v_j)/2.
        With no delay and no lag this is a ramp at the acceleration limit to the command.
        Plain floats: n is 2 to 8 at the robot rates, where numpy's per-call overhead would
        dominate.
        """
        dt = self._dt
        v = self.v_ref.tolist()
        q = self.q_ref.tolist()
        queued, gain, step_limit = self._queued, self._lag_gain, self.accel_limit * dt
        acting, u = self._acting, self._lagged
        rows = []
        for j in range(1, n + 1):
            step_j = step + j
            while queued and queued[0][0] <= step_j:
                acting = queued.popleft()[1]
            u = [ui + gain * (ci - ui) for ui, ci in zip(u, acting, strict=True)]
            delta = [ui - vi for ui, vi in zip(u, v, strict=True)]
            largest = max(abs(x) for x in delta)
            scale = 1.0 if largest <= step_limit else step_limit / largest
            v_next = [vi + scale * d for vi, d in zip(v, delta, strict=True)]
            q = [qi + 0.5 * dt * (a + b) for qi, a, b in zip(q, v, v_next, strict=True)]
            v = v_next
            rows.append(q + v)
        self._acting, self._lagged = acting, u
        self.q_ref = np.array(q)
        self.v_ref = np.array(v)
        return rows
