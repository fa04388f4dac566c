"""The design's gains and limits, in one place.

Every default of the controller's law lives here: :class:`~comanip.control_law.ControlLawParams`
and :class:`~comanip.guiding.GuidingParams` take them as their defaults, the controller's
settings (``services/controller/core.py``) and the copies the safety layer keeps to predict the
controller's joint motion at the workspace's edges (``services/safety/core.py``) read them from
here, so the two services agree unless a lab sets one of them on purpose
(``docs/choices.md``). The values are those of ``shared/design.md`` where it gives one.
"""

from __future__ import annotations

from typing import Final

K_Q: Final = 100.0
"""Joint drive gain of Eq. (9) on every joint [N·m·s/rad]; sets C_r (Eq. 13)."""

K_P: Final = 1.0
"""Force gain K_p of Eq. (17) on every axis [-] (C_y carries the units)."""

K_D: Final = 0.0
"""Force derivative gain K_d of Eq. (17) [s]: P-only (docs/choices.md measures why)."""

K_T: Final = 1e-3
"""Tangential contact admittance [m/(N·s)] (not in the paper; docs/choices.md)."""

K_H_FORCE: Final = 0.01
"""Hand-guiding gain on force, Eq. (18) [m/(N·s)]."""

K_H_TORQUE: Final = 0.2
"""Hand-guiding gain on torque, Eq. (18) [rad/(N·m·s)]."""

FORCE_DEADBAND_N: Final = 2.0
"""Handle force deadband [N]."""

FORCE_CLAMP_N: Final = 50.0
"""Handle force clamp [N]."""

TORQUE_DEADBAND_NM: Final = 0.2
"""Handle torque deadband [N·m]."""

TORQUE_CLAMP_NM: Final = 5.0
"""Handle torque clamp [N·m]."""

DLS_M: Final = 1e-3
"""Manipulability threshold m of Eq. (21) [m³]."""

DLS_LAMBDA_MAX: Final = 0.05
"""Largest damping λ_max of Eq. (21)."""

MAX_NORMAL_SPEED: Final = 0.02
"""Largest speed along the normal in contact [m/s]."""

MAX_TCP_SPEED: Final = 0.25
"""Largest speed of the contact point [m/s]."""

QD_MAX: Final = 1.0
"""Joint speed limit [rad/s]."""

QDD_MAX: Final = 2.0
"""Joint acceleration limit [rad/s²]."""
