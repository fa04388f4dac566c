"""speedJ as the UR executes it: a command acts ``speedj_delay_s`` after it arrives (queued with
the physics step it takes effect at), through a first-order lag, at most the acceleration limit
on every joint with the change's direction kept; the servo's reference position integrates the
reference velocity (the trapezoid rule). :class:`~.core.SimCore` feeds its rows to MuJoCo's
position and velocity actuators.
"""

from __future__ import annotations

import numpy as np

from comanip._typing import FloatArray
from comanip.scenario import Arm
from comanip.ur5 import NUM_JOINTS

from .kernel import servo_rows


def clamp_speed(qd: FloatArray, qd_max: list[float]) -> FloatArray:
    """A joint velocity command scaled down to the speed limits ``qd_max`` (the URDF's), its
    direction kept: what speedJ does with a command above them (a copy)."""
    ratio = max(abs(v) / limit for v, limit in zip(qd.tolist(), qd_max, strict=True))
    return qd / ratio if ratio > 1.0 else qd.copy()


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
        self.q_ref = np.array(q_start, dtype=np.float64)
        self.v_ref = np.zeros(NUM_JOINTS)
        self._delay_steps = round(arm.speedj_delay_s / dt)
        tau = arm.speedj_time_constant_s
        self._lag_gain = dt / (tau + dt)
        # The commands on their way, a ring (kernel.servo_rows): one command a tick at most one
        # a physics step, each waiting delay + 1 steps, so delay + 2 slots never fill.
        capacity = self._delay_steps + 2
        self._pending = np.zeros((capacity, NUM_JOINTS))
        self._pending_at = np.zeros(capacity, dtype=np.int64)
        self._ring = np.zeros(2, dtype=np.int64)  # head, count
        self._acting = np.zeros(NUM_JOINTS)
        self._lagged = np.zeros(NUM_JOINTS)

    def command(self, step: int, qd: FloatArray) -> None:
        """A command (6,) that arrived at physics step ``step``: it acts from ``step + 1`` plus
        the delay.

        Raises:
            RuntimeError: If the queue is full: more than one command a physics step, which
                :class:`~.core.SimCore` never sends.
        """
        head, count = self._ring.tolist()
        capacity = len(self._pending_at)
        if count == capacity:
            raise RuntimeError(f"speedJ queue full ({capacity} commands on their way)")
        slot = (head + count) % capacity
        self._pending[slot] = qd
        self._pending_at[slot] = step + 1 + self._delay_steps
        self._ring[1] = count + 1

    def hold_rows(self, n: int) -> list[list[float]]:
        """n steps holding the reference where it is, at rest."""
        row = [*self.q_ref.tolist(), *([0.0] * NUM_JOINTS)]
        return [row] * n

    def rows(self, step: int, n: int) -> FloatArray:
        """Servo inputs (q_ref, v) of the n physics steps after ``step``, shape (n, 12);
        advances both.

        Each step the command in effect is the newest queued one whose time has come (the
        delay); the lagged reference u follows it, u ← u + dt/(τ + dt) (c − u) (u = c for
        τ = 0); v moves toward u by at most a·dt on every joint, the whole change scaled so its
        direction is kept; the trapezoid rule integrates q_j = q_{j−1} + dt (v_{j−1} + v_j)/2.
        With no delay and no lag this is a ramp at the acceleration limit to the command.
        Compiled (:func:`.kernel.servo_rows`): n is 1 to 8 at the robot rates.
        """
        out = np.empty((n, 2 * NUM_JOINTS))
        servo_rows(
            self.q_ref,
            self.v_ref,
            self._lagged,
            self._acting,
            self._pending,
            self._pending_at,
            self._ring,
            step,
            self._lag_gain,
            self.accel_limit * self._dt,
            self._dt,
            out,
        )
        return out
