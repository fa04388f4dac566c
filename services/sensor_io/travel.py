"""The tip's travel as sensor_io reads it: whether it moves now, and the probe stroke's legs.

Both the sliding normal (``SensorIOLogic._sliding_direction``) and the stroke's normal
(:class:`StrokeTracker`, :mod:`comanip.stroke_normal`) ask one question of the tip's recent
path: does it move across the surface now? :func:`moving_across` answers it for both.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Final

import numpy as np

from comanip import vec3
from comanip.spring import contact_lever
from comanip.stroke_normal import StrokeNormal

from .config import SensorIOConfig

#: (stamp, tip, tool axis), world: one robot state's entry of the tip's path.
PathEntry = tuple[float, vec3.Vec3, vec3.Vec3]

#: Time over which the tip's travel tells whether it moves now [s] (a few robot periods: the
#: tip's position carries δx's noise, some µm, so a single period's travel is too noisy).
RECENT_TRAVEL_S: Final = 0.05

#: Robot states each leg of a stroke needs before the pair gives a normal (0.08 s at 125 Hz,
#: 0.02 s at 500 Hz; each leg's length is the real requirement).
STROKE_MIN_SAMPLES: Final = 10

#: Time from the start of a leg before its forces count [s]: the 5 Hz filter settles in about
#: 0.1 s and the force swings through the breakaway for as long (comanip.stroke_normal).
STROKE_SETTLE_S: Final = 0.2


def turn(z_from: vec3.Vec3, z_to: vec3.Vec3) -> float:
    """The angle between two unit tool axes [rad] (2 asin of half their chord)."""
    half = 0.5 * vec3.norm((z_to[0] - z_from[0], z_to[1] - z_from[1], z_to[2] - z_from[2]))
    return 2.0 * math.asin(min(half, 1.0))


def moving_across(
    recent: deque[PathEntry], stamp: float, normal: list[float], config: SensorIOConfig
) -> vec3.Vec3 | None:
    """The tip's travel across ``normal`` over ``recent`` (the path's last RECENT_TRAVEL_S,
    newest last) if it moves now, by more than the sliding speed over that span and a turn's
    lever error (a tool turning about a point off the nominal tip moves that tip by the
    lever's error times the turn), else None.

    Across the normal only: a tip that stalls while the force climbs moves along it by δx's
    error (k_s known to some %), which is not sliding."""
    _, tip, z = recent[-1]
    then, before, z_then = recent[0]
    span = stamp - then
    r = (tip[0] - before[0], tip[1] - before[1], tip[2] - before[2])
    along = vec3.dot(r, normal)
    across = (r[0] - along * normal[0], r[1] - along * normal[1], r[2] - along * normal[2])
    least = config.sliding_speed_m_s * span + config.sliding_lever_tolerance_m * turn(z_then, z)
    if span <= 0.0 or vec3.norm(across) < least:
        return None
    return across


class StrokeTracker:
    """Feeds :class:`~comanip.stroke_normal.StrokeNormal` one robot state at a time; where the
    tip stops after two opposite legs, their normal, once a stop.

    A leg's samples are those where the tip moves now (:func:`moving_across`): the friction is
    kinetic there. The chord's sliding test starts later, once the chord is long, and its
    direction keeps the old leg's sign for half a window after a turnaround.
    """

    def __init__(self, config: SensorIOConfig) -> None:
        self.config = config
        self.stroke = StrokeNormal(
            STROKE_MIN_SAMPLES, config.stroke_length_m, config.hold_radius_m, STROKE_SETTLE_S
        )
        self._seen = False  # this stop has been looked at

    def clear(self) -> None:
        """Out of contact: the legs are forgotten."""
        self.stroke.clear()
        self._seen = False

    def step(
        self, stamp: float, recent: deque[PathEntry], normal: np.ndarray, tool: np.ndarray
    ) -> np.ndarray | None:
        """One state: ``recent`` the path's last RECENT_TRAVEL_S (newest last, this state's
        tip), ``normal`` the estimate now, ``tool`` the filtered [f; τ] in world axes. Returns
        the legs' normal where the tip stopped (once a stop), else None."""
        config = self.config
        _, tip, z = recent[-1]
        across = moving_across(recent, stamp, normal.tolist(), config)
        if across is not None:
            moved = vec3.norm(across)
            direction = (across[0] / moved, across[1] / moved, across[2] / moved)
            force, torque = tuple(tool[:3].tolist()), tuple(tool[3:].tolist())
            if config.stroke_torque:
                # The ball's centre on the axis, as Eq. 3 puts the tip: L − r − δx (nominal).
                lever = contact_lever(vec3.dot(force, z), config.tool, to_centre=True)
                self.stroke.push(stamp, tip, direction, force, torque, z, lever)
            else:
                self.stroke.push(stamp, tip, direction, force)
            self._seen = False
            return None
        if self._seen:
            return None
        self._seen = True
        return self.stroke.normal_at(tip)
