"""The sim's compiled per-step arithmetic (services/sim/kernel.py) against the plain-float Python
it replaced, restated here, bit for bit: a sensor's reading, the speedJ servo, the tremor; and
the messages the sim builds without a second check against the validated ones."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from comanip.services.experiments.bench_local import bench_scenario
from comanip.services.sim.core import SimCore
from comanip.services.sim.hand import Tremor
from comanip.services.sim.kernel import sum_of_sines3
from comanip.services.sim.sensors import NOISE_BLOCK, SensorSimulator, sensitivity
from comanip.services.sim.speedj import SpeedjServo

from comanip.keys import Sensor
from comanip.messages import RawWrench, RobotState
from comanip.scenario import Arm, SensorModel
from comanip.tool import SensorSpec


def _reading_reference(
    true: list[float],
    noise: list[float],
    C: list[list[float]] | None,
    channel: list[list[float]],
    t: float,
) -> tuple[list[float], bool]:
    """The reading as the sim computed it before the kernel, in plain floats."""
    if C is not None:
        true = [sum(c * w for c, w in zip(row, true, strict=True)) for row in C]
    offset, drift, sigma, limit, step = channel
    out, saturated = [], False
    for i in range(6):
        value = true[i] + offset[i] + drift[i] * t + sigma[i] * noise[i]
        if step[i] > 0.0:
            value = step[i] * round(value / step[i])
        if value > limit[i]:
            value, saturated = limit[i], True
        elif value < -limit[i]:
            value, saturated = -limit[i], True
        out.append(value)
    return out, saturated


def _sensor(coupled: bool, resolution: float, seed: int) -> SensorSimulator:
    rng = np.random.default_rng(seed)
    model = SensorModel(
        offset=rng.uniform(-2.0, 2.0, 6).tolist(),
        drift_rate=rng.uniform(-1e-3, 1e-3, 6).tolist(),
        noise_force=0.02,
        noise_torque=0.002,
        gain_error=rng.uniform(-0.01, 0.01, 6).tolist() if coupled else [0.0] * 6,
        cross_talk=(rng.uniform(-0.005, 0.005, (6, 6)) * (1 - np.eye(6))).tolist()
        if coupled
        else [[0.0] * 6 for _ in range(6)],
        resolution_force=resolution,
        resolution_torque=resolution / 40.0,
        rate_hz=500.0,
    )
    spec = SensorSpec(force_range=60.0, torque_range=2.0)
    return SensorSimulator(
        Sensor.TOOL, model, spec, 1e-3, np.random.default_rng(seed + 100), clock_start_s=12.5
    )


@pytest.mark.parametrize(("coupled", "resolution"), [(False, 0.0), (True, 0.0), (True, 0.01)])
def test_a_reading_is_the_plain_float_one_to_the_bit(coupled: bool, resolution: float) -> None:
    sensor = _sensor(coupled, resolution, seed=3)
    noise = np.random.default_rng(103)  # the sensor's own stream, drawn the same way
    C = sensitivity(sensor.model, sensor.spec)
    channel = [
        (np.array(sensor.model.offset) + np.array(sensor.model.drift_rate) * 12.5).tolist(),
        list(sensor.model.drift_rate),
        [0.02] * 3 + [0.002] * 3,
        [60.0] * 3 + [2.0] * 3,
        [resolution] * 3 + [resolution / 40.0] * 3,
    ]
    rng = np.random.default_rng(9)
    clipped = 0
    for k in range(3 * NOISE_BLOCK):  # across block refills
        true = (rng.normal(0.0, 30.0, 6) * np.array([1, 1, 1, 0.05, 0.05, 0.05])).tolist()
        t = k * 1e-3
        reading, saturated = sensor.measure(true, t)
        expected, expected_saturated = _reading_reference(
            true, noise.standard_normal(6).tolist(), C.tolist() if coupled else None, channel, t
        )
        assert reading.tolist() == expected
        assert saturated == expected_saturated
        clipped += saturated
    assert 0 < clipped < 3 * NOISE_BLOCK  # both branches of the clip were taken


def test_normals_in_blocks_are_the_normals_drawn_six_at_a_time() -> None:
    one, block = np.random.default_rng(5), np.random.default_rng(5)
    singles = np.array([one.standard_normal(6) for _ in range(2 * NOISE_BLOCK)])
    blocks = np.vstack([block.standard_normal((NOISE_BLOCK, 6)) for _ in range(2)])
    assert np.array_equal(singles, blocks)


def test_a_sample_from_mujocos_views_is_the_validated_message() -> None:
    sensor = _sensor(True, 0.0, seed=4)
    force, torque = np.array([1.0, -2.0, 30.0]), np.array([0.1, 0.2, -0.3])
    raw = sensor.sample_views(force, torque, -1.0, 10)
    assert raw == RawWrench.model_validate(raw.model_dump())
    assert isinstance(raw.wrench, tuple) and raw.seq == 5 and raw.stamp == 0.01


class _ServoReference:
    """speedJ's servo as the sim computed it before the kernel, in plain floats."""

    def __init__(self, q: list[float], delay: int, gain: float, step_limit: float, dt: float):
        self.q, self.v = list(q), [0.0] * 6
        self.u, self.acting = [0.0] * 6, [0.0] * 6
        self.queued: deque[tuple[int, list[float]]] = deque()
        self.delay, self.gain, self.step_limit, self.dt = delay, gain, step_limit, dt

    def command(self, step: int, qd: list[float]) -> None:
        self.queued.append((step + 1 + self.delay, qd))

    def rows(self, step: int, n: int) -> list[list[float]]:
        rows = []
        for j in range(1, n + 1):
            while self.queued and self.queued[0][0] <= step + j:
                self.acting = self.queued.popleft()[1]
            self.u = [
                ui + self.gain * (ci - ui) for ui, ci in zip(self.u, self.acting, strict=True)
            ]
            delta = [ui - vi for ui, vi in zip(self.u, self.v, strict=True)]
            largest = max(abs(x) for x in delta)
            scale = 1.0 if largest <= self.step_limit else self.step_limit / largest
            v_next = [vi + scale * d for vi, d in zip(self.v, delta, strict=True)]
            self.q = [
                qi + 0.5 * self.dt * (a + b)
                for qi, a, b in zip(self.q, self.v, v_next, strict=True)
            ]
            self.v = v_next
            rows.append(self.q + self.v)
        return rows


@pytest.mark.parametrize(
    ("delay_s", "tau_s", "n"), [(0.0, 0.0, 2), (0.004, 0.01, 2), (0.007, 0.02, 1)]
)
def test_the_servo_is_the_plain_float_one_to_the_bit(delay_s: float, tau_s: float, n: int) -> None:
    dt, accel = 1e-3, 2.0
    q0 = [0.1, -1.2, 1.3, -1.6, -1.57, 0.05]
    arm = Arm(speedj_delay_s=delay_s, speedj_time_constant_s=tau_s)
    servo = SpeedjServo(np.array(q0), arm, dt, accel)
    reference = _ServoReference(q0, round(delay_s / dt), dt / (tau_s + dt), accel * dt, dt)
    rng = np.random.default_rng(2)
    step = 0
    for tick in range(400):  # steps, ramps and the ring's wrap
        qd = rng.uniform(-0.6, 0.6, 6) if tick % 50 < 40 else np.zeros(6)
        servo.command(step, qd)
        reference.command(step, qd.tolist())
        rows = servo.rows(step, n).tolist()
        assert rows == reference.rows(step, n)
        step += n
    assert servo.q_ref.tolist() == reference.q and servo.v_ref.tolist() == reference.v


def test_the_servo_refuses_more_commands_than_its_ring_holds() -> None:
    servo = SpeedjServo(np.zeros(6), Arm(speedj_delay_s=0.002), 1e-3, 2.0)
    for _ in range(4):  # delay 2 steps: 4 slots, every command still on its way at step 0
        servo.command(0, np.ones(6))
    with pytest.raises(RuntimeError, match="queue full"):
        servo.command(0, np.ones(6))


def test_the_tremor_is_the_plain_float_sum_to_the_bit() -> None:
    tremor = Tremor(0.3, (8.0, 12.0), np.random.default_rng(1))
    omega, phase = tremor._omega.tolist(), tremor._phase.tolist()
    a = 0.3 * math.sqrt(2.0 / len(omega[0]))
    for t in np.linspace(0.0, 30.0, 2001).tolist():
        expected = tuple(
            a * sum([math.sin(w * t + p) for w, p in zip(omega[i], phase[i], strict=True)])
            for i in range(3)
        )
        assert tremor.force(t) == expected
    x, y, z = sum_of_sines3(0.25, tremor._omega, tremor._phase)
    assert math.isfinite(x + y + z)


def test_the_sims_state_is_the_validated_message() -> None:
    sim = SimCore(bench_scenario(500, 1))
    out = sim.step_tick(np.full(6, 0.01))
    state = out.state
    assert state == RobotState.model_validate(state.model_dump())
    assert isinstance(state.q, tuple) and all(isinstance(v, float) for v in state.q)
