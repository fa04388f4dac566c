"""The simulated person: a hand pulling the handle grip so that the tool follows a moving target.

The scenario's :class:`~comanip.scenario_operator.Operator` describes a path p(t) for the tool's
contact point: where the person wants the tip (the experiments' ``target``). The hand holds the
handle at the grip point (``grip_offset`` from {C1}), so it pulls the grip toward the path point
carried by the initial tip-to-grip offset, the grip target p(t) + (grip₀ − tip₀). With the default
start (``centre`` None: the contact point at the start) p(0) is the start contact point, the grip
target is the grip itself, and nothing pulls before ``start_s``.

Paths, all with arc length s(t) = speed · τ(t), where τ ramps the speed up from 0 over
``ramp_s`` (smoothstep 3u² − 2u³: speed and acceleration continuous, no step):

* ``circle``: a circle of ``radius`` in the horizontal plane about ``centre``, counter-clockwise
  seen from above, starting at centre + radius · d (d: the horizontal part of ``direction``,
  default +x) and going round for ever. With ``centre`` None the centre is the start contact
  point, which is not on the circle: the path then begins with a lead-in, a half circle of
  diameter ``radius`` from the centre out to centre + radius · d, which meets the circle
  tangentially (position and velocity continuous). With an explicit centre there is no lead-in:
  put the start contact point on the circle (centre = start − radius · d), or the hand starts
  by pulling the tool there.
* ``line``: from ``centre`` (default: the start contact point) along ``direction`` for
  ``length``, stopping with the same ramp.
* ``back_and_forth``: p = mid + length · sin φ(t) · direction (mid: ``centre``, default the
  start contact point), φ' = speed / length: it starts at mid moving along +direction, with a
  peak speed of ``speed``, out to ±length (to reach the region boundary).
* ``none``: no hand; the force is 0.

The hand force acts at the grip point. With ``watch = "tip"`` (the default) the person steers
the tool tip by eye, as the paper's operator does ("只能通过人眼的反馈来不断调节位置的偏差": the
deviation is corrected by the eye's feedback), pulling by the tip's error to the path p(t):

    f = clamp(c(t) S [K (p(t) − tip(t − τ)) + D (v_p(t) − v_tip(t − τ))] + f_tremor(t), f_max)

With ``watch = "grip"`` the hand holds the grip on the path carried by the start offset,
blind to the tool turning about its tip: the same law with the grip and the grip target.

That is a person, not a spring (:mod:`.hand`): the correction is by the tool as the person saw
it τ = ``reaction_delay_s`` ago (0.2 s) while the path, the intention, is the present one; the
stiffness K and damping D wander together by c(t) = 1 + a·m(t), a = ``impedance_variation``
(±30 %, 0.1–0.5 Hz), as the arm tenses and relaxes; a physiological tremor of ``tremor_N``
(0.3 N RMS per axis, 8–12 Hz) adds to the force on all three axes; and |f| is capped at
``max_force_N`` (60 N) with its direction kept; from ``release_s`` on (if set) the hand has let
go and applies nothing. The person sees only the tool: nothing of the
safe region, the robot's weights or its commands.

S = diag(1, 1, 0) by default: the hand's spring pulls horizontally only. In contact tasks a
hand spring along the vertical would fight the force control (which keeps the tool on the
surface); the controller's P_p removes the normal part of the hand force anyway, so a vertical
hand would not be fatal, but it would make the contact force depend on the hand's stiffness.
``operator.vertical = true`` is a full 3D spring: a person guiding the tool in free space
(experiment 3) holds the height they see, as they hold the path. The tremor, zero-mean,
shakes along Z too. The wrench about a point o is [f; (grip − o) × f], so the handle sensor
sees the torque of the lever from its origin to the grip (§6, experiment 3).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array, unit_vector
from comanip.errors import ParameterError
from comanip.scenario import Scenario
from comanip.scenario_operator import Operator as OperatorSettings

from .hand import DelayLine, SlowWander, Tremor, clamp_norm

#: Time over which the target's speed ramps up from rest (and down at the end of a line), [s].
RAMP_TIME_S = 0.5

#: The interval between hand-force calls when none is given: the scenarios' physics step, [s].
DEFAULT_STEP_S: float = Scenario.model_fields["physics_dt"].default

#: Smallest horizontal part of the (unit) ``direction`` that gives a circle its start direction.
HORIZONTAL_TOLERANCE = 1e-9

_UP = np.array([0.0, 0.0, 1.0])

#: A point and its velocity as six floats (position [m], velocity [m/s], world).
PathFloats = tuple[float, float, float, float, float, float]


class PathPoint(NamedTuple):
    """A point of a path and its velocity, world frame.

    Attributes:
        position: [m], shape (3,).
        velocity: [m/s], shape (3,).
    """

    position: FloatArray
    velocity: FloatArray


def smoothstep(u: float) -> float:
    """h(u) = 3u² − 2u³ on [0, 1], 0 below, 1 above: a C¹ ramp from 0 to 1."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u * u * (3.0 - 2.0 * u)


def ramp_integral(t: float, ramp_s: float) -> float:
    """τ(t) = ∫₀ᵗ h(t' / ramp_s) dt', [s]: the time the target has moved at full speed.

    Closed form: ramp_s (u³ − u⁴/2) for u = t / ramp_s in [0, 1], then ramp_s / 2 + (t − ramp_s)
    (0 for t <= 0).
    """
    if t <= 0.0:
        return 0.0
    if t >= ramp_s:
        return 0.5 * ramp_s + (t - ramp_s)
    u = t / ramp_s
    return ramp_s * u**3 * (1.0 - 0.5 * u)


class Operator:
    """The hand of the simulated person.

    Attributes:
        settings: The scenario's operator description.
        tremor: The hand's tremor force.
        impedance: The slow wander c(t) of the stiffness and damping.
        seen: The reaction-delay line of the watched point's observed state.
        max_force: The largest |f| the hand applies, [N].
        start: The circle centre, line start or back-and-forth midpoint, world [m], shape (3,).
        grip_offset_world: grip₀ − tip₀, the hand's hold relative to the tip, world [m].
        ramp_s: Speed ramp time, [s].
        vertical: Whether the hand also pulls along world Z.
    """

    def __init__(
        self,
        settings: OperatorSettings,
        tip_start: npt.ArrayLike,
        grip_start: npt.ArrayLike,
        *,
        dt: float = DEFAULT_STEP_S,
        seed: np.random.SeedSequence | int = 0,
        ramp_s: float = RAMP_TIME_S,
    ) -> None:
        """Place the path and the hand from the start pose; draw the person from ``seed``.

        Args:
            settings: The scenario's operator.
            tip_start: The contact point (tool tip) at sim time 0, world [m], shape (3,).
            grip_start: The grip point at sim time 0, world [m], shape (3,).
            dt: The interval between calls of :meth:`force_floats` (the physics step), [s],
                > 0: the reaction delay is a whole number of them.
            seed: The person's random stream (the sim gives it its own child of the
                scenario's seed); the tremor and the impedance wander are drawn from it here.
            ramp_s: Speed ramp time, [s], > 0.

        Raises:
            ParameterError: If dt or ramp_s is not > 0, or a circle is asked with a vertical
                ``direction`` (its horizontal part says where the circle starts).
        """
        if not (math.isfinite(ramp_s) and ramp_s > 0.0):
            raise ParameterError(f"ramp_s: must be finite and > 0, got {ramp_s}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"dt: must be finite and > 0 s, got {dt}")
        self.settings = settings
        self.ramp_s = ramp_s
        self.vertical = settings.vertical
        tip0 = as_array(tip_start, (3,), "tip_start")
        grip0 = as_array(grip_start, (3,), "grip_start")
        if settings.centre is None:
            self.start = tip0.copy()
        elif settings.anchor == "start":
            self.start = tip0 + np.array(settings.centre)
        else:
            self.start = np.array(settings.centre)
        self._lead_in = settings.path == "circle" and settings.centre is None
        self.grip_offset_world = grip0 - tip0
        self._direction = unit_vector(settings.direction, "direction")
        horizontal = self._direction - (self._direction @ _UP) * _UP
        has_horizontal = float(np.linalg.norm(horizontal)) >= HORIZONTAL_TOLERANCE
        if settings.path == "circle" and not has_horizontal:
            raise ParameterError(
                "operator.direction: a circle needs a direction with a horizontal part "
                f"(where the circle starts), got {settings.direction}"
            )
        if has_horizontal:
            self._radial = horizontal / np.linalg.norm(horizontal)
        else:
            self._radial = np.array([1.0, 0.0, 0.0])
        self._tangent = np.cross(_UP, self._radial)
        self._selection = np.ones(3) if self.vertical else np.array([1.0, 1.0, 0.0])
        self._selection_floats = tuple(self._selection.tolist())
        self._gains = (settings.stiffness, settings.damping)
        self._start = tuple(self.start.tolist())
        self._direction_floats = tuple(self._direction.tolist())
        self._radial_floats = tuple(self._radial.tolist())
        self._tangent_floats = tuple(self._tangent.tolist())
        self._offset_floats = tuple(self.grip_offset_world.tolist())
        # The person: every random draw is here, in this order, from the person's own stream.
        rng = np.random.default_rng(seed)
        self.tremor = Tremor(settings.tremor_N, settings.tremor_band_hz, rng)
        self.impedance = SlowWander(settings.impedance_variation, settings.impedance_band_hz, rng)
        watched_start = tip0 if self.watches_tip else grip0
        x0, y0, z0 = (float(value) for value in watched_start)
        self.seen = DelayLine(round(settings.reaction_delay_s / dt), (x0, y0, z0, 0.0, 0.0, 0.0))
        self.max_force = settings.max_force_N
        self._release_s = settings.release_s

    @property
    def active(self) -> bool:
        """Whether the hand is on the handle (path other than ``none``)."""
        return self.settings.path != "none"

    @property
    def lead_in_length(self) -> float:
        """Arc length of the circle's lead-in half circle, π r / 2, [m]; 0 without a lead-in
        (other paths, or a circle with an explicit centre)."""
        return math.pi * self.settings.radius / 2.0 if self._lead_in else 0.0

    def arc_length(self, t: float) -> tuple[float, float]:
        """Arc length s(t) along the path, [m], and its rate ds/dt, [m/s], at sim time t [s]."""
        speed, t0, R = self.settings.speed, self.settings.start_s, self.ramp_s
        s = speed * ramp_integral(t - t0, R)
        rate = speed * smoothstep((t - t0) / R)
        if self.settings.path == "line":
            t1 = t0 + self.settings.length / speed
            s -= speed * ramp_integral(t - t1, R)
            rate -= speed * smoothstep((t - t1) / R)
        return s, rate

    def time_at_arc_length(self, s: float) -> float:
        """The first time the path reaches arc length s (e.g. the end of the lead-in), [s]."""
        speed, t0, R = self.settings.speed, self.settings.start_s, self.ramp_s
        if s <= 0.0:
            return t0
        if s >= 0.5 * speed * R:
            return t0 + R + (s - 0.5 * speed * R) / speed
        lo, hi = 0.0, R  # bisection on the ramp, where s is increasing
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if speed * ramp_integral(mid, R) < s:
                lo = mid
            else:
                hi = mid
        return t0 + 0.5 * (lo + hi)

    def _path_floats(self, t: float) -> PathFloats:
        """Path point and velocity at t as six floats (the sim calls this every physics step;
        plain math is ~20× cheaper than numpy on 3-vectors)."""
        px, py, pz = self._start
        path = self.settings.path
        if path == "none":
            return px, py, pz, 0.0, 0.0, 0.0
        s, rate = self.arc_length(t)
        ux, uy, uz = self._direction_floats
        if path == "line":
            return px + s * ux, py + s * uy, pz + s * uz, rate * ux, rate * uy, rate * uz
        if path == "back_and_forth":
            A = self.settings.length
            x, v = A * math.sin(s / A), rate * math.cos(s / A)
            return px + x * ux, py + x * uy, pz + x * uz, v * ux, v * uy, v * uz
        # Circle: the lead-in half circle of radius r/2 about start + (r/2) d, from angle π to
        # 2π, then the circle of radius r about start, from angle 0.
        r = self.settings.radius
        dx, dy, dz = self._radial_floats
        ex, ey, ez = self._tangent_floats
        if s < self.lead_in_length:
            radius, shift, angle = 0.5 * r, 0.5 * r, math.pi + s / (0.5 * r)
        else:
            radius, shift, angle = r, 0.0, (s - self.lead_in_length) / r
        c, w = math.cos(angle), math.sin(angle)
        return (
            px + shift * dx + radius * (c * dx + w * ex),
            py + shift * dy + radius * (c * dy + w * ey),
            pz + shift * dz + radius * (c * dz + w * ez),
            rate * (-w * dx + c * ex),
            rate * (-w * dy + c * ey),
            rate * (-w * dz + c * ez),
        )

    @property
    def watches_tip(self) -> bool:
        """True if the hand corrects the tool tip's error to the path (``watch = "tip"``)."""
        return self.settings.watch == "tip"

    def hand_target_floats(self, t: float) -> PathFloats:
        """Target of the watched point (tip: the path point; grip: :meth:`grip_target`), as
        six floats (position, velocity)."""
        if self.watches_tip:
            return self._path_floats(t)
        return self.grip_target_floats(t)

    def grip_target_floats(self, t: float) -> PathFloats:
        """:meth:`grip_target` as six floats (position, velocity), for the sim's per-step loop."""
        px, py, pz, vx, vy, vz = self._path_floats(t)
        ox, oy, oz = self._offset_floats
        return px + ox, py + oy, pz + oz, vx, vy, vz

    def path_many(self, t: npt.ArrayLike) -> PathPoint:
        """Path points for the contact point at sim times t, and their velocities, world.

        Args:
            t: Sim times, [s], shape (n,).

        Returns:
            Positions [m] and velocities [m/s], each of shape (n, 3).
        """
        times = np.atleast_1d(np.asarray(t, dtype=np.float64)).tolist()
        points = np.array([self._path_floats(time) for time in times]).reshape(-1, 6)
        return PathPoint(points[:, :3], points[:, 3:])

    def path(self, t: float) -> PathPoint:
        """The path point for the contact point at sim time t, and its velocity, world."""
        point = np.array(self._path_floats(t))
        return PathPoint(point[:3], point[3:])

    def grip_target(self, t: float) -> PathPoint:
        """Where the hand pulls the grip at sim time t: path(t) + (grip₀ − tip₀), world."""
        point = self.path(t)
        return PathPoint(point.position + self.grip_offset_world, point.velocity)

    def grip_targets(self, t: npt.ArrayLike) -> PathPoint:
        """:meth:`grip_target` at several sim times t, [s], shape (n,): arrays of shape (n, 3)."""
        point = self.path_many(t)
        return PathPoint(point.position + self.grip_offset_world, point.velocity)

    @property
    def selection(self) -> FloatArray:
        """Diagonal of S, the axes the hand pulls along: (1, 1, 0), or (1, 1, 1) if vertical."""
        return self._selection.copy()

    def force_floats(
        self, t: float, target: PathFloats, observed: PathFloats
    ) -> tuple[float, float, float]:
        """The hand force on the grip at sim time t, world axes [N].

        f = clamp(c(t) S [K (target − w_seen) + D (v_target − v_seen)] + f_tremor(t), f_max),
        w the watched point (the tip or the grip, per ``watch``) as the person saw it a reaction
        delay ago, the target the path now (the intention is not delayed), c the slow impedance
        wander, S the selection, the clamp on |f| keeping its direction. Zeros for
        ``path = "none"`` (no hand, no tremor).

        Call it once per physics step, in time order: each call puts ``observed`` into the
        reaction-delay line. Plain floats: the sim calls this every physics step, where numpy's
        per-call overhead on 3-vectors would cost more than the physics.

        Args:
            t: Sim time, [s].
            target: The watched point's target (:meth:`hand_target_floats`): position [m] and
                velocity [m/s], world, six floats.
            observed: The watched point's position [m] and velocity [m/s] at t, world.

        Returns:
            The force in world axes, [N].
        """
        if not self.active:
            return 0.0, 0.0, 0.0
        tx, ty, tz, ux, uy, uz = target
        wx, wy, wz, vx, vy, vz = self.seen.push(observed)
        if self._release_s is not None and t >= self._release_s:
            return 0.0, 0.0, 0.0  # let go: the hand is off the handle
        K, D = self._gains
        c = self.impedance.scale(t)
        K, D = c * K, c * D
        sx, sy, sz = self._selection_floats
        ex, ey, ez = self.tremor.force(t)
        return clamp_norm(
            sx * (K * (tx - wx) + D * (ux - vx)) + ex,
            sy * (K * (ty - wy) + D * (uy - vy)) + ey,
            sz * (K * (tz - wz) + D * (uz - vz)) + ez,
            self.max_force,
        )

    def force(
        self, t: float, watched: npt.ArrayLike, watched_velocity: npt.ArrayLike
    ) -> FloatArray:
        """:meth:`force_floats` toward the target at t, for arrays (it too advances the
        reaction-delay line: once per step, in time order).

        Args:
            t: Sim time, [s].
            watched: The watched point (the tip, or the grip for ``watch = "grip"``), world [m],
                shape (3,).
            watched_velocity: Its velocity, world [m/s], shape (3,).

        Returns:
            The force in world axes, [N], shape (3,); zeros for ``path = "none"``.
        """
        w = as_array(watched, (3,), "watched")
        v = as_array(watched_velocity, (3,), "watched_velocity")
        observed = (*w.tolist(), *v.tolist())
        return np.array(self.force_floats(t, self.hand_target_floats(t), observed))
