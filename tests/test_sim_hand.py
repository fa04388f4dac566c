"""Tests of the simulated person's body: reaction delay, tremor, impedance wander, force limit,
seeding, and knowing nothing of the safe region."""

from __future__ import annotations

import math

import numpy as np
import pytest
import tomli_w
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.sim.core import SimCore
from comanip.services.sim.hand import (
    TREMOR_COMPONENTS,
    DelayLine,
    SlowWander,
    Tremor,
    clamp_norm,
)
from comanip.services.sim.operator import Operator
from pydantic import ValidationError

from comanip.errors import ParameterError
from comanip.scenario import Region, Scenario, SensorModel, Task
from comanip.scenario_operator import Operator as OperatorSettings
from comanip.scenario_surface import Surface
from comanip.scenario_toml import parse_scenario

TIP = np.array([0.49, 0.11, 0.2])
GRIP = np.array([0.49, -0.06, 0.4])
QUIET = SensorModel(noise_force=0.0, noise_torque=0.0)
#: The path stays at its start for the whole test (the person holds the tool still).
STILL = dict(path="line", start_s=1000.0)
#: Test durations [s]: long enough for a 0.1 Hz spectral resolution and a settled RMS.
TREMOR_RUN_S = 10.0
STILL_COMMAND = np.zeros(6)


def _operator(dt: float = 0.001, seed: int = 0, **settings: object) -> Operator:
    return Operator(OperatorSettings(**settings), TIP, GRIP, dt=dt, seed=seed)  # type: ignore[arg-type]


def _still_tip_forces(operator: Operator, steps: int, dt: float) -> np.ndarray:
    """Hand forces with the path and the tool both still (the tip where it started)."""
    target = operator.hand_target_floats(0.0)
    observed = (*TIP.tolist(), 0.0, 0.0, 0.0)
    return np.array([operator.force_floats(k * dt, target, observed) for k in range(steps)])


def _spectrum(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectrum of a Hann-windowed signal: frequencies [Hz], power."""
    window = np.hanning(len(x))
    power = np.abs(np.fft.rfft((x - x.mean()) * window)) ** 2
    return np.fft.rfftfreq(len(x), dt), power


def _check_tremor(forces: np.ndarray, dt: float, rms: float, band: tuple[float, float]) -> None:
    for axis in range(3):
        f = forces[:, axis]
        assert np.sqrt(np.mean(f**2)) == pytest.approx(rms, rel=0.2), axis
        hz, power = _spectrum(f, dt)
        assert band[0] <= hz[np.argmax(power)] <= band[1], axis
        # Nearly all the power is in the band (a Hann window leaks a bin or two past its edges).
        near = (hz >= band[0] - 0.5) & (hz <= band[1] + 0.5)
        assert power[near].sum() >= 0.99 * power.sum(), axis


# -- reaction delay ------------------------------------------------------------------------------


@pytest.mark.parametrize(("delay", "dt"), [(0.15, 0.001), (0.2, 0.001), (0.25, 0.002)])
def test_a_step_in_the_tip_error_is_answered_after_the_reaction_delay(delay, dt):
    """The tip jumps 1 cm at step k0: the force answers it at step k0 + delay/dt exactly (the
    path is still, so the person pulls on nothing before)."""
    operator = _operator(
        dt=dt, reaction_delay_s=delay, tremor_N=0.0, impedance_variation=0.0, damping=0.0, **STILL
    )
    assert operator.seen.steps == round(delay / dt)
    target = operator.hand_target_floats(0.0)
    k0, n = 300, 600
    jumped = (*(TIP + np.array([0.01, 0.0, 0.0])).tolist(), 0.0, 0.0, 0.0)
    still = (*TIP.tolist(), 0.0, 0.0, 0.0)
    forces = np.array(
        [operator.force_floats(k * dt, target, still if k < k0 else jumped) for k in range(n)]
    )
    answered = np.flatnonzero(np.abs(forces[:, 0]) > 1e-9)
    assert answered[0] == k0 + round(delay / dt)
    np.testing.assert_allclose(forces[answered[0] :, 0], -400.0 * 0.01, rtol=1e-12)
    np.testing.assert_array_equal(forces[:, 1:], 0.0)


def test_the_delay_line_returns_what_it_saw_n_steps_ago():
    line = DelayLine(3, (0.0,) * 6)
    out = [line.push((float(k),) * 6)[0] for k in range(1, 8)]
    assert out == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]
    assert DelayLine(0, (9.0,) * 6).push((1.0,) * 6) == (1.0,) * 6
    with pytest.raises(ParameterError):
        DelayLine(-1, (0.0,) * 6)


def test_the_intention_is_not_delayed():
    """With the tool kept on the moving path point, the delayed person still pulls by the
    distance the path has moved in the delay: the path is now, the tool as seen τ ago."""
    dt, speed = 0.001, 0.05
    operator = _operator(
        dt=dt, path="line", start_s=0.0, speed=speed, tremor_N=0.0, impedance_variation=0.0
    )
    t_end = 2.0
    forces = []
    for k in range(round(t_end / dt) + 1):
        t = k * dt
        target = operator.hand_target_floats(t)
        forces.append(operator.force_floats(t, target, target))  # the tip exactly on the path
    # After the ramp, the path point moves at `speed`: the tip seen τ ago is speed·τ behind.
    expected = 400.0 * speed * 0.2  # damping sees no velocity error at constant speed
    assert forces[-1][0] == pytest.approx(expected, rel=1e-9)


# -- tremor --------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(5))
def test_tremor_is_band_limited_with_the_asked_rms(seed):
    dt = 0.001
    operator = _operator(dt=dt, seed=seed, impedance_variation=0.0, **STILL)
    forces = _still_tip_forces(operator, round(TREMOR_RUN_S / dt), dt)
    _check_tremor(forces, dt, 0.3, (8.0, 12.0))


def test_tremor_follows_its_band_and_amplitude():
    dt = 0.001
    operator = _operator(dt=dt, tremor_N=0.8, tremor_band_hz=(4.0, 6.0), **STILL)
    forces = _still_tip_forces(operator, round(TREMOR_RUN_S / dt), dt)
    _check_tremor(forces, dt, 0.8, (4.0, 6.0))
    assert np.all(_still_tip_forces(_operator(tremor_N=0.0, **STILL), 100, dt) == 0.0)


def test_tremor_rms_over_a_long_run_is_exact():
    """The mean square of N sinusoids of amplitude A is N A²/2: over 200 s the RMS is the asked
    one to a few percent (the beats between components average out)."""
    tremor = Tremor(0.3, (8.0, 12.0), np.random.default_rng(1))
    t = np.arange(0.0, 200.0, 0.002)
    f = np.array([tremor.force(time) for time in t])
    np.testing.assert_allclose(np.sqrt(np.mean(f**2, axis=0)), 0.3, rtol=0.03)
    # A bound that holds at every instant: |f_axis| <= N · A = 0.3 · sqrt(2 N).
    assert np.max(np.abs(f)) <= 0.3 * math.sqrt(2 * TREMOR_COMPONENTS)


def test_tremor_in_the_sim_with_the_path_and_the_tool_still():
    """The hand force the sim applies (SimTruth.hand_wrench, 125 Hz) with the path still and
    the arm held: the tremor alone, its peak in 8–12 Hz, its RMS that of the setting on all
    three axes (the spring answers the arm's micrometre yield with millinewtons)."""
    scenario = Scenario(
        duration_s=TREMOR_RUN_S,
        surface=Surface(type="none"),
        handle_sensor=QUIET,
        tool_sensor=QUIET,
        operator=OperatorSettings(**STILL),  # type: ignore[arg-type]
    )
    sim = SimCore(scenario)
    ticks = round(TREMOR_RUN_S * scenario.robot_rate_hz)
    forces = np.array([sim.step_tick(STILL_COMMAND).truth.hand_wrench[:3] for _ in range(ticks)])
    _check_tremor(forces, 1.0 / scenario.robot_rate_hz, 0.3, (8.0, 12.0))


# -- impedance wander ----------------------------------------------------------------------------


def test_the_impedance_wanders_slowly_within_its_bounds():
    """A fixed 1 cm error, no tremor, no delay: f / (K e) is the wander c(t), which stays in
    1 ± a, spans most of it over a minute, and changes no faster than a · 2π · f_high."""
    dt, a = 0.01, 0.3
    operator = _operator(dt=dt, reaction_delay_s=0.0, tremor_N=0.0, damping=0.0, **STILL)
    target = operator.hand_target_floats(0.0)
    seen = (*(TIP - np.array([0.01, 0.0, 0.0])).tolist(), 0.0, 0.0, 0.0)
    t = np.arange(0.0, 120.0, dt)
    c = np.array([operator.force_floats(time, target, seen)[0] for time in t]) / (400.0 * 0.01)
    assert np.all((c >= 1.0 - a - 1e-12) & (c <= 1.0 + a + 1e-12))
    assert c.max() - c.min() > a  # it really wanders, by more than ±15 %
    assert np.max(np.abs(np.diff(c))) / dt <= a * 2.0 * math.pi * 0.5 * 1.001
    hz, power = _spectrum(c, dt)
    assert power[hz <= 0.6].sum() >= 0.99 * power.sum()


def test_slow_wander_rejects_an_amplitude_of_one_or_more():
    with pytest.raises(ParameterError):
        SlowWander(1.0, (0.1, 0.5), np.random.default_rng(0))


# -- force limit ---------------------------------------------------------------------------------


def test_the_force_is_clamped_at_a_huge_error_keeping_its_direction():
    operator = _operator(reaction_delay_s=0.0, tremor_N=0.0, impedance_variation=0.0, **STILL)
    target = operator.hand_target_floats(0.0)
    far = (*(TIP - np.array([0.6, 0.8, 5.0])).tolist(), 0.0, 0.0, 0.0)  # 400 N/m · 1 m horizontally
    f = np.array(operator.force_floats(0.0, target, far))
    assert np.linalg.norm(f) == pytest.approx(60.0, rel=1e-12)
    np.testing.assert_allclose(f / np.linalg.norm(f), [0.6, 0.8, 0.0], atol=1e-12)
    assert clamp_norm(3.0, 4.0, 0.0, 10.0) == (3.0, 4.0, 0.0)
    assert clamp_norm(3.0, 4.0, 0.0, 2.5) == pytest.approx((1.5, 2.0, 0.0))


def test_the_force_limit_holds_in_the_sim_with_tremor():
    """The path runs away at 0.25 m/s while the arm is held: the spring alone would reach
    400 N/m · 0.5 m = 200 N; the hand never exceeds max_force_N, tremor included."""
    scenario = Scenario(
        surface=Surface(type="none"),
        handle_sensor=QUIET,
        tool_sensor=QUIET,
        operator=OperatorSettings(path="line", start_s=0.0, speed=0.25, length=1.0),
    )
    sim = SimCore(scenario)
    norms = np.array(
        [np.linalg.norm(sim.step_tick(STILL_COMMAND).truth.hand_wrench[:3]) for _ in range(300)]
    )
    assert np.all(norms <= 60.0 * (1.0 + 1e-12))
    assert np.count_nonzero(norms >= 60.0 * (1.0 - 1e-12)) > 100  # clamped for most of the run


# -- seeding, and what the person does not know -------------------------------------------------


def _hand_series(scenario: Scenario, ticks: int = 150) -> np.ndarray:
    sim = SimCore(scenario)
    rng = np.random.default_rng(7)
    return np.array(
        [sim.step_tick(rng.normal(scale=0.02, size=6)).truth.hand_wrench for _ in range(ticks)]
    )


def test_the_same_seed_gives_the_same_person_and_another_seed_another():
    base = Scenario(
        surface=Surface(type="none"),
        operator=OperatorSettings(path="circle", start_s=0.2, radius=0.03),
    )
    first = _hand_series(base)
    np.testing.assert_array_equal(first, _hand_series(base))
    other = _hand_series(base.model_copy(update={"seed": 1}))
    assert np.max(np.abs(other - first)) > 0.05  # N: a different tremor, not rounding


def test_the_person_does_not_see_the_safe_region():
    """Only the tool's motion reaches the person: two runs that differ in the task alone (the
    region, θ_r, the setpoint) under the same commands give the same hand force."""
    base = default_scenario("multi").model_copy(update={"duration_s": 2.0})
    other_task = Task(
        force_setpoint=12.0,
        theta_r_deg=10.0,
        region=Region(type="sphere", centre=(0.4, 0.1, 0.2), r_out=0.01),
    )
    np.testing.assert_array_equal(
        _hand_series(base), _hand_series(base.model_copy(update={"task": other_task}))
    )


# -- settings ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("reaction_delay_s", -0.01),
        ("reaction_delay_s", 2.0),
        ("tremor_N", -0.1),
        ("tremor_band_hz", (0.0, 12.0)),
        ("tremor_band_hz", (8.0, 50.0)),
        ("tremor_band_hz", (12.0, 8.0)),
        ("impedance_variation", -0.1),
        ("impedance_variation", 1.0),
        ("impedance_band_hz", (0.0, 0.5)),
        ("impedance_band_hz", (0.1, 5.0)),
        ("max_force_N", 0.0),
        ("max_force_N", math.inf),
    ],
)
def test_bad_person_settings_are_rejected_naming_the_field(field, value):
    with pytest.raises(ValidationError, match=field):
        OperatorSettings(**{field: value})
    data = Scenario().model_dump(mode="json", exclude_none=True)
    data["operator"][field] = list(value) if isinstance(value, tuple) else value
    with pytest.raises(ParameterError, match=rf"operator\.{field}"):
        parse_scenario(tomli_w.dumps(data), "bad.toml")


def test_the_default_person_is_a_person():
    person = OperatorSettings()
    assert 0.15 <= person.reaction_delay_s <= 0.25
    assert 0.1 <= person.tremor_N <= 1.0 and person.tremor_band_hz == (8.0, 12.0)
    assert 0.0 < person.impedance_variation < 1.0
    assert 50.0 <= person.max_force_N <= 100.0
