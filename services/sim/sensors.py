"""Raw F/T readings as a real sensor gives them: offset, drift, noise, rate and saturation.

Sign convention (the one of :mod:`comanip.compensation`, Eq. 22–23): a sensor reads the wrench
its load side exerts on it, in its own frame and about its origin. At rest that is the sum of the
external forces on the load (its weight, the contact, the hand): a tool hanging at rest reads
f = R_world_sensorᵀ [0, 0, −G], τ = r × f, and the surface pushing on the tip reads as the force
of the surface on the tool. MuJoCo's ``force``/``torque`` sensors report the opposite, the wrench
the parent exerts on the child subtree (checked on a hanging tool in ``tests/test_sim_sensors.py``),
so :data:`MUJOCO_TO_READING` is −1.

A reading is

    raw(t) = clip(quantise(C · true + offset + drift_rate · (t₀ + t) + noise), ±range)

with C = I + diag(gain_error) + the cross-talk (off its diagonal, in fractions of full scale)
the sensor's true sensitivity against the matrix its calibration assumes, white Gaussian noise
of the scenario's σ per channel (a separate, seeded stream per sensor), rounding to the
resolution, and the range of the :class:`~comanip.tool.SensorSpec`: a clipped channel sets
``saturated``. t₀ is the world's clock at the run's sim time 0 (``clock_start_s``): a run that
follows a calibration starts where the calibration ended, so the drift since calibration is
simulated.

Rate: a sensor samples every k-th physics step, k = max(1, round(1 / (rate_hz · physics_dt))),
so its true rate is 1 / (k · dt): 200 Hz at dt = 1 ms is exact (k = 5); 300 Hz would become
333 Hz (k = 3), and 200 Hz at dt = 2 ms 250 Hz (k = round(2.5) = 2, Python rounds halves to
even). Samples fall on the sim times 0, k dt, 2k dt, ...
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array
from comanip.errors import ParameterError
from comanip.keys import Sensor
from comanip.messages import RawWrench
from comanip.scenario import Scenario, SensorModel
from comanip.tool import SensorSpec, ToolDescription
from comanip.tool_params import ToolParams
from comanip.wire_schema import built

from .kernel import measure

#: Normal draws fetched from a sensor's stream at a time (6 a reading).
NOISE_BLOCK: Final = 256

#: Factor from MuJoCo's force/torque sensor output to a reading in the comanip convention.
MUJOCO_TO_READING = -1.0


def steps_per_sample(rate_hz: float, physics_dt: float) -> int:
    """Physics steps between two samples, k = max(1, round(1 / (rate_hz · physics_dt))).

    Args:
        rate_hz: The sensor's nominal rate, [Hz], > 0.
        physics_dt: The physics time step, [s], > 0.

    Returns:
        k >= 1; the effective rate is 1 / (k · physics_dt).
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ParameterError(f"rate_hz: must be finite and > 0, got {rate_hz}")
    if not (math.isfinite(physics_dt) and physics_dt > 0.0):
        raise ParameterError(f"physics_dt: must be finite and > 0, got {physics_dt}")
    return max(1, round(1.0 / (rate_hz * physics_dt)))


def offset_at(sensor_model: SensorModel, t: float) -> FloatArray:
    """Zero drift [f0; τ0] at world time t: offset + drift_rate · t, [N, N·m], shape (6,)."""
    drifted: FloatArray = np.array(sensor_model.offset) + np.array(sensor_model.drift_rate) * t
    return drifted


def sensitivity(sensor_model: SensorModel, spec: SensorSpec) -> FloatArray:
    """C with reading = C · true, shape (6, 6): 1 + gain_error on the diagonal; off it the
    cross-talk, given as datasheets give it, in fractions of full scale (a full-scale load on
    channel j reads cross_talk[i][j] of channel i's full scale), so C_ij = cross_talk_ij ·
    range_i / range_j."""
    ranges = np.array(_per_channel(spec.force_range, spec.torque_range))
    C: FloatArray = np.array(sensor_model.cross_talk, dtype=np.float64)
    C *= ranges[:, None] / ranges[None, :]
    np.fill_diagonal(C, 1.0 + np.array(sensor_model.gain_error))
    return C


def true_tool_params(tool: ToolDescription, sensor_model: SensorModel, t: float) -> ToolParams:
    """What identification of sensor II should recover at sim time t (experiment 1's truth).

    G is the weight of everything beyond sensor II (the tool on its spring), r its centre of
    mass in {S2} with the tool hanging straight down (δx = 0, see :mod:`.world`). Tilted by θ
    from straight down, the spring is compressed by δx = G (1 − cos θ) / k_s and the centre of
    mass is that much closer to the sensor along Z of {S2}; :func:`tool_com_at` gives it.

    Args:
        tool: The end structure.
        sensor_model: Sensor II's offsets and drift.
        t: Sim time, [s].

    Returns:
        The true ToolParams (G, r, f0, tau0) in {S2}.
    """
    offset = offset_at(sensor_model, t)
    return ToolParams(
        G=tool.weight_N,
        r=np.array(tool.tool_com),
        f0=offset[:3],
        tau0=offset[3:],
        spring_compliance=1.0 / tool.k_s,
    )


def true_handle_params(tool: ToolDescription, sensor_model: SensorModel, t: float) -> ToolParams:
    """The same for sensor I: the handle's weight and centre of mass in {S1}, offsets at t."""
    offset = offset_at(sensor_model, t)
    return ToolParams(
        G=tool.handle_weight_N, r=np.array(tool.handle_com), f0=offset[:3], tau0=offset[3:]
    )


def static_compression(tool: ToolDescription, R_world_S2: npt.ArrayLike) -> float:
    """Spring compression δx of the tool at rest with nothing touching, [m].

    The spring carries the weight G at δx = 0 when the tool points straight down (Z of {S2}
    along world −Z); with g_z the component of the gravity direction along Z of {S2},
    δx = G (1 − g_z) / k_s, clipped to [0, spring_travel].

    Args:
        tool: The end structure.
        R_world_S2: Orientation of sensor II, shape (3, 3).

    Returns:
        δx in [m].
    """
    R = as_array(R_world_S2, (3, 3), "R_world_S2")
    g_z = -float(R[2, 2])  # (R_world_S2ᵀ (0, 0, −1))_z
    delta_x = tool.weight_N * (1.0 - g_z) / tool.spring_stiffness
    return min(max(delta_x, 0.0), tool.spring_travel)


def tool_com_at(tool: ToolDescription, delta_x: float) -> FloatArray:
    """Centre of mass of the tool in {S2} at spring compression δx, [m], shape (3,)."""
    x, y, z = tool.tool_com
    return np.array([x, y, z - delta_x])


class SensorSimulator:
    """One simulated 6-axis F/T sensor: turns true wrenches into raw readings.

    Attributes:
        sensor: Which sensor (handle = S1, tool = S2).
        model: Its offsets, drift, noise and nominal rate.
        spec: Its measuring range.
        steps_per_sample: k, physics steps between samples.
        period: Sample period k · dt, [s].
    """

    def __init__(
        self,
        sensor: Sensor,
        model: SensorModel,
        spec: SensorSpec,
        physics_dt: float,
        rng: np.random.Generator,
        clock_start_s: float = 0.0,
    ) -> None:
        """Set up one sensor.

        Args:
            sensor: Which sensor.
            model: Offsets, drift, noise, gains, coupling, resolution, rate (the scenario's).
            spec: Measuring range (from the tool description).
            physics_dt: The physics time step, [s].
            rng: This sensor's own noise stream.
            clock_start_s: The world's clock at sim time 0 (the drift's time), [s], >= 0.
        """
        if not (math.isfinite(clock_start_s) and clock_start_s >= 0.0):
            raise ParameterError(f"clock_start_s: must be finite and >= 0, got {clock_start_s}")
        self.sensor = sensor
        self.model = model
        self.spec = spec
        self.steps_per_sample = steps_per_sample(model.rate_hz, physics_dt)
        self.period = self.steps_per_sample * physics_dt
        self._physics_dt = physics_dt
        self._rng = rng
        self.clock_start_s = clock_start_s
        drift = list(model.drift_rate)
        # The rows of kernel.measure's ``channel``: offset (drifted to the world's clock at sim
        # time 0), drift rate, σ, range, resolution.
        self._channel = np.array(
            [
                [o + d * clock_start_s for o, d in zip(model.offset, drift, strict=True)],
                drift,
                _per_channel(model.noise_force, model.noise_torque),
                _per_channel(spec.force_range, spec.torque_range),
                _per_channel(model.resolution_force, model.resolution_torque),
            ]
        )
        C = sensitivity(model, spec)
        self._coupled = not np.array_equal(C, np.eye(6))
        self._C = np.ascontiguousarray(C)
        self._noise = np.empty((0, 6))
        self._next_noise = 0
        self._reading = np.empty(6)

    @property
    def rate_hz(self) -> float:
        """Effective sample rate 1 / (k · dt), [Hz]."""
        return 1.0 / self.period

    def is_due(self, step: int) -> bool:
        """Whether a sample falls on physics step ``step`` (sim time step · dt)."""
        return step % self.steps_per_sample == 0

    def measure(self, true_wrench: npt.ArrayLike, t: float) -> tuple[FloatArray, bool]:
        """One reading of a true wrench at sim time t; draws from the noise stream.

        Args:
            true_wrench: [f; τ] the load side exerts on the sensor, sensor frame, [N, N·m],
                shape (6,).
            t: Sim time, [s] (sets the drift).

        Returns:
            The raw reading, shape (6,), and whether any channel saturated (was clipped).
        """
        wrench = np.array(as_array(true_wrench, (6,), "true_wrench"))
        saturated = self._measure(wrench[:3], wrench[3:], 1.0, t)
        return self._reading.copy(), saturated

    def _measure(self, force: FloatArray, torque: FloatArray, factor: float, t: float) -> bool:
        """:func:`.kernel.measure` of true = factor · [force; torque] into ``self._reading``."""
        i = self._next_noise
        if i == len(self._noise):
            # The stream in blocks: a Generator's normals drawn 6 at a time or a block at once
            # are the same numbers in the same order (tests/test_sim_kernel.py).
            self._noise, i = self._rng.standard_normal((NOISE_BLOCK, 6)), 0
        self._next_noise = i + 1
        return measure(
            force,
            torque,
            factor,
            self._noise[i],
            self._C,
            self._coupled,
            self._channel,
            t,
            self._reading,
        )

    def sample(self, true_wrench: npt.ArrayLike, step: int) -> RawWrench:
        """The RawWrench of physics step ``step``: stamp = step · dt, seq = sample index.

        Args:
            true_wrench: See :meth:`measure`.
            step: Physics step index since sim time 0 (a multiple of ``steps_per_sample``).

        Returns:
            The message the sim publishes for this sample.
        """
        return self.sample_values(as_array(true_wrench, (6,), "true_wrench").tolist(), step)

    def sample_values(self, true_wrench: list[float], step: int) -> RawWrench:
        """:meth:`sample` without the input check: six finite floats."""
        wrench = np.array(true_wrench)
        return self.sample_views(wrench[:3], wrench[3:], 1.0, step)

    def sample_views(
        self, force: FloatArray, torque: FloatArray, factor: float, step: int
    ) -> RawWrench:
        """:meth:`sample` of true = factor · [force; torque] (MuJoCo's sensor data, (3,)
        contiguous views), for the sim's loop. The message is built without a second check:
        its fields are the kernel's clipped floats and the sim's own stamp and counters."""
        t = step * self._physics_dt
        saturated = self._measure(force, torque, factor, t)
        return built(
            RawWrench,
            stamp=t,
            seq=step // self.steps_per_sample,
            sensor=self.sensor,
            wrench=tuple(self._reading.tolist()),
            saturated=saturated,
        )


def _per_channel(force: float, torque: float) -> list[float]:
    """A figure per channel of [f; τ]: the force's three times, then the torque's."""
    return [force] * 3 + [torque] * 3


def make_sensors(
    scenario: Scenario,
    tool: ToolDescription,
    dt: float,
    streams: Sequence[np.random.SeedSequence],
    clock_start_s: float,
) -> tuple[SensorSimulator, SensorSimulator]:
    """The handle (S1) and tool (S2) sensors of a run, each on its own random stream."""
    return (
        SensorSimulator(
            Sensor.HANDLE,
            scenario.handle_sensor,
            tool.handle_sensor,
            dt,
            np.random.default_rng(streams[0]),
            clock_start_s,
        ),
        SensorSimulator(
            Sensor.TOOL,
            scenario.tool_sensor,
            tool.tool_sensor,
            dt,
            np.random.default_rng(streams[1]),
            clock_start_s,
        ),
    )


def sample_plan(sensors: Sequence[SensorSimulator]) -> list[tuple[SensorSimulator, ...]]:
    """Which sensors sample on a step, by step modulo the least common multiple of their k."""
    cycle = math.lcm(*(sensor.steps_per_sample for sensor in sensors))
    return [tuple(s for s in sensors if s.is_due(step)) for step in range(cycle)]
