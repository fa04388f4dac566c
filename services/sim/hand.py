"""What makes the simulated hand a person's: a reaction delay, tremor, a wandering impedance and a
limited push.

Each piece is a small object evaluated every physics step by :class:`.operator.Operator`, in
plain floats (numpy's per-call overhead on 3-vectors would cost more than the physics) or, for
the tremor's eighteen sinusoids, compiled (:mod:`.kernel`); every random draw happens at
construction, from the generator it is given, so the same seed gives the same person and
nothing random runs in the per-step loop.

* :class:`DelayLine`: the person sees the tool as it was a reaction time ago. Corrections of the
  arm come 0.15–0.25 s after what caused them (a simple visual reaction time is about 0.2 s;
  corrections of an ongoing arm movement to a seen error start after 0.1–0.2 s): a ring buffer
  of the last n observations, n = round(delay / dt).
* :class:`Tremor`: physiological tremor, a few tenths of a newton at 8–12 Hz on the hand force.
  Band-limited noise by the spectral representation (a sum of sinusoids of random phases): the
  band is cut into :data:`TREMOR_COMPONENTS` equal sub-bands and each axis gets one sinusoid at
  a random frequency in each, all of one amplitude, so the power is spread over the band, nothing
  lies outside it, and the components beat, waxing and waning as a real tremor does. The RMS
  over a long run is exactly the asked one (the cross terms average out; over 10 s it is within
  16 % of it on every axis of 300 seeds tried).
* :class:`SlowWander`: the arm's stiffness and damping change slowly as the person tenses and
  relaxes (co-contraction raises both). A scale 1 + a·m(t) with m a sum of
  :data:`WANDER_COMPONENTS` sinusoids of random phases and frequencies in a slow band, each of
  amplitude 1 / :data:`WANDER_COMPONENTS`, so |m| ≤ 1 and the scale stays within 1 ± a.
* :func:`clamp_norm`: a person cannot push without limit. Standing at a bench and pushing or
  pulling a handle with one arm, without leaning the body into it, a person manages some
  50–100 N for a few seconds (far more only with the body weight behind it); the default cap,
  60 N, is such a firm brief push, and lies above the controller's 50 N handle-force clamp, so
  the simulated person can reach that clamp but not push the tool arbitrarily hard.
"""

from __future__ import annotations

import math

import numpy as np

from comanip.errors import ParameterError

from .kernel import sum_of_sines3

#: Sinusoids per axis of the tremor (one per sub-band of the tremor band). Six already spread the
#: power over the band; the cost is 3 × 6 sines a physics step.
TREMOR_COMPONENTS = 6
#: Sinusoids of the impedance wander (one per sub-band of its band).
WANDER_COMPONENTS = 3

#: A position and a velocity as six floats (world [m], [m/s]).
Observation = tuple[float, float, float, float, float, float]


def _band_frequencies(
    rng: np.random.Generator, band_hz: tuple[float, float], shape: tuple[int, int]
) -> list[list[float]]:
    """Angular frequencies [rad/s], one uniform in each of shape[1] equal sub-bands of the band,
    for each of shape[0] rows."""
    low, high = band_hz
    if not (0.0 < low < high and math.isfinite(high)):
        raise ParameterError(f"band: must be (low, high) with 0 < low < high, got {band_hz}")
    edges = np.linspace(low, high, shape[1] + 1)
    hz = rng.uniform(edges[:-1], edges[1:], size=shape)
    return (2.0 * math.pi * hz).tolist()  # type: ignore[no-any-return]


def _phases(rng: np.random.Generator, shape: tuple[int, int]) -> list[list[float]]:
    return rng.uniform(0.0, 2.0 * math.pi, size=shape).tolist()  # type: ignore[no-any-return]


class DelayLine:
    """A ring buffer that returns what was pushed ``steps`` pushes ago.

    Before that many pushes it returns the initial observation: what the person saw before time
    0 (the tool at rest at its start).

    Attributes:
        steps: The delay, in pushes (physics steps).
    """

    def __init__(self, steps: int, initial: Observation) -> None:
        """A delay of ``steps`` pushes (0: none), filled with ``initial``.

        Raises:
            ParameterError: If steps < 0.
        """
        if steps < 0:
            raise ParameterError(f"steps: must be >= 0, got {steps}")
        self.steps = steps
        self._ring = [initial] * steps
        self._next = 0

    def push(self, observed: Observation) -> Observation:
        """Store the observation of this step; return that of ``steps`` steps ago."""
        if not self.steps:
            return observed
        i = self._next
        delayed = self._ring[i]
        self._ring[i] = observed
        self._next = i + 1 if i + 1 < self.steps else 0
        return delayed


class Tremor:
    """Band-limited tremor force on three axes, a sum of sinusoids (see the module docstring).

    Attributes:
        rms: RMS per axis over a long run, [N].
    """

    def __init__(self, rms: float, band_hz: tuple[float, float], rng: np.random.Generator) -> None:
        """Draw the frequencies (then the phases) of every component from ``rng``.

        The draws do not depend on ``rms``: the same generator gives the same tremor, scaled.

        Args:
            rms: RMS per axis, [N], >= 0.
            band_hz: (low, high), [Hz], 0 < low < high.
            rng: The person's generator.

        Raises:
            ParameterError: On a negative rms or a bad band.
        """
        if not (math.isfinite(rms) and rms >= 0.0):
            raise ParameterError(f"rms: must be finite and >= 0 N, got {rms}")
        shape = (3, TREMOR_COMPONENTS)
        omega = _band_frequencies(rng, band_hz, shape)
        phase = _phases(rng, shape)
        self.rms = rms
        # The mean square of a sinusoid of amplitude A is A²/2: N of them give rms² = N A²/2.
        self._amplitude = rms * math.sqrt(2.0 / TREMOR_COMPONENTS)
        self._omega, self._phase = np.array(omega), np.array(phase)

    def force(self, t: float) -> tuple[float, float, float]:
        """The tremor force at sim time t, world axes, [N]."""
        a = self._amplitude
        if a == 0.0:
            return 0.0, 0.0, 0.0
        x, y, z = sum_of_sines3(t, self._omega, self._phase)
        return a * x, a * y, a * z


class SlowWander:
    """A scale 1 + a·m(t), |m| ≤ 1, m a slow sum of sinusoids (see the module docstring).

    Attributes:
        amplitude: a, the largest relative departure from 1, in [0, 1).
    """

    def __init__(
        self, amplitude: float, band_hz: tuple[float, float], rng: np.random.Generator
    ) -> None:
        """Draw the frequencies (then the phases) from ``rng``; they do not depend on a.

        Raises:
            ParameterError: If the amplitude is not in [0, 1) or the band is bad.
        """
        if not (0.0 <= amplitude < 1.0):
            raise ParameterError(f"amplitude: must be in [0, 1), got {amplitude}")
        shape = (1, WANDER_COMPONENTS)
        omega = _band_frequencies(rng, band_hz, shape)[0]
        phase = _phases(rng, shape)[0]
        self.amplitude = amplitude
        self._weight = amplitude / WANDER_COMPONENTS
        self._terms = tuple(zip(omega, phase, strict=True))

    def scale(self, t: float) -> float:
        """1 + a·m(t) at sim time t, in [1 − a, 1 + a] (three sines: plain floats are cheaper
        than a compiled call)."""
        b = self._weight
        if b == 0.0:
            return 1.0
        sin = math.sin
        return 1.0 + b * sum([sin(w * t + p) for w, p in self._terms])


def clamp_norm(fx: float, fy: float, fz: float, limit: float) -> tuple[float, float, float]:
    """The vector scaled down to |f| = limit if longer, its direction kept."""
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm <= limit:
        return fx, fy, fz
    ratio = limit / norm
    return fx * ratio, fy * ratio, fz * ratio
