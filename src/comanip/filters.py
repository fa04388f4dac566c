"""The low-pass filter on the contact force and its derivative (§3.2).

The paper filters the contact force before the PD law of Eq. (17) because differencing a raw
force amplifies its noise. :class:`LowPassFilter` is a second-order state-variable filter

    ÿ = ω_c² (u − y) − 2 ζ ω_c ẏ,

whose states are the filtered signal y and its derivative ẏ, so the derivative used by the D term
is the derivative of the filtered signal, not a difference of noisy samples. With ζ = 1/√2 it is a
Butterworth filter: flat pass band and −3 dB at the cut-off. It is discretized with the bilinear
(trapezoidal) rule, pre-warped so the −3 dB point is exactly at ``cutoff_hz`` in discrete time;
the bilinear rule keeps it stable for any cut-off below the Nyquist frequency.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array
from comanip.errors import ParameterError

BUTTERWORTH_DAMPING = 1.0 / math.sqrt(2.0)


class Filtered(NamedTuple):
    """One output sample of :class:`LowPassFilter`."""

    value: FloatArray  # (dim,) the filtered signal y
    derivative: FloatArray  # (dim,) its time derivative ẏ, in [unit/s]


class LowPassFilter:
    """Second-order low-pass filter with derivative output, one channel per signal component.

    Args:
        cutoff_hz: −3 dB frequency in [Hz] (for ζ = 1/√2), 0 < cutoff_hz < sample_rate_hz / 2.
        sample_rate_hz: Rate at which :meth:`update` is called, in [Hz].
        dim: Number of channels (6 for a wrench).
        damping: Damping ratio ζ > 0; the default 1/√2 is a Butterworth filter.

    The first sample after construction or :meth:`reset` initializes the state at rest on that
    sample (y = u, ẏ = 0), so a filter started on a loaded sensor shows no start-up transient.
    """

    def __init__(
        self,
        cutoff_hz: float,
        sample_rate_hz: float,
        dim: int = 6,
        damping: float = BUTTERWORTH_DAMPING,
    ) -> None:
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0.0):
            raise ParameterError(f"sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}")
        nyquist = sample_rate_hz / 2.0
        if not (math.isfinite(cutoff_hz) and 0.0 < cutoff_hz < nyquist):
            raise ParameterError(
                f"cutoff_hz must lie in (0, {nyquist:g}) Hz (below Nyquist), got {cutoff_hz!r}"
            )
        if not (math.isfinite(damping) and damping > 0.0):
            raise ParameterError(f"damping must be finite and > 0, got {damping!r}")
        if dim < 1:
            raise ParameterError(f"dim must be >= 1, got {dim}")
        self.cutoff_hz = cutoff_hz
        self.sample_rate_hz = sample_rate_hz
        self.dim = dim
        self.damping = damping
        T = 1.0 / sample_rate_hz
        # Pre-warp so that the bilinear map puts the analog corner at cutoff_hz exactly.
        w = (2.0 / T) * math.tan(math.pi * cutoff_hz * T)
        A = np.array([[0.0, 1.0], [-(w**2), -2.0 * damping * w]])
        B = np.array([0.0, w**2])
        M = np.linalg.inv(np.eye(2) - 0.5 * T * A)
        self._Ad: FloatArray = M @ (np.eye(2) + 0.5 * T * A)  # (2, 2)
        self._Bd: FloatArray = 0.5 * T * (M @ B)  # (2,), multiplies u[k] + u[k+1]
        # As a column: Bd_col * u is np.outer(Bd, u), the same products, without its wrapper.
        self._Bd_col: FloatArray = self._Bd[:, np.newaxis]
        self._x: FloatArray | None = None  # (2, dim): rows y and ẏ
        self._u_prev: FloatArray | None = None

    def reset(self, u0: npt.ArrayLike | None = None) -> None:
        """Forget the state; if ``u0`` is given, start at rest on it."""
        if u0 is None:
            self._x = None
            self._u_prev = None
            return
        u = as_array(u0, (self.dim,), "u0")
        self._x = np.vstack([u, np.zeros(self.dim)])
        self._u_prev = u.copy()

    def update(self, u: npt.ArrayLike) -> Filtered:
        """Feed one sample and return the filtered value and derivative.

        Args:
            u: The new sample, shape (dim,).
        """
        out = self.step(as_array(u, (self.dim,), "u"))
        return Filtered(out.value.copy(), out.derivative.copy())

    def step(self, u: FloatArray) -> Filtered:
        """:meth:`update` for a caller whose sample is already a finite float64 array of shape
        (dim,) (sensor_io's compensated wrench): no check, no copy.

        The returned rows are views of the filter's state, which every step replaces (never
        writes in place), so they keep their values; they must not be written to.
        """
        x = self._x
        if x is None or self._u_prev is None:
            self.reset(u)
            assert self._x is not None  # for mypy: reset() set it
            return Filtered(self._x[0], self._x[1])
        x = self._x = self._Ad @ x + self._Bd_col * (self._u_prev + u)
        self._u_prev = u
        return Filtered(x[0], x[1])
