"""The issue's judgement of a robustness study (issue 10): which statistic over the worlds of
which metric must hold which bar, and why (:data:`JUDGEMENTS`), and its table in
``docs/scenarios.md``. :mod:`.robustness` applies it.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

from .report import (
    CONTACT_ANGLE_DEG,
    CONTACT_FORCE_ERROR_N,
    CONTACT_SETTLE_S,
    GUIDING_DEVIATION_M,
    GUIDING_PATHS,
    MULTI_ANGLE_DEG,
    MULTI_REGION_VIOLATION_M,
    Relation,
)

Statistic = Literal["p95", "worst"]

#: Compensation over worlds: residual RMS ≤ this multiple of that world's σ, per axis (the
#: issue's; a single run's bar is 1.5 σ).
ROBUST_NOISE_RMS_FACTOR = 2.0


class Judgement(NamedTuple):
    """One line of the issue's judgement of a study: ``statistic`` of ``metric`` must be
    ``relation`` ``limit``."""

    metric: str
    statistic: Statistic
    limit: float
    relation: Relation
    why: str


def _per_axis(key: str, why: str) -> tuple[Judgement, ...]:
    return tuple(
        Judgement(f"{key}[{axis}]", "p95", ROBUST_NOISE_RMS_FACTOR, "<=", why) for axis in "xyz"
    )


#: The issue's judgement of each experiment over its worlds (issue 10, item 6).
JUDGEMENTS: dict[str, tuple[Judgement, ...]] = {
    "compensation": (
        *_per_axis("rms_force_per_sigma", "residual RMS over the world's σ [-]"),
        *_per_axis("rms_torque_per_sigma", "residual RMS over the world's σ [-]"),
    ),
    "contact": (
        Judgement(
            "steady_force_error_N",
            "p95",
            CONTACT_FORCE_ERROR_N,
            "<=",
            "steady force error [N] (paper 0.2 N)",
        ),
        Judgement(
            "steady_angle_deg",
            "p95",
            CONTACT_ANGLE_DEG,
            "<=",
            "steady tool angle [deg] (paper 0.3°)",
        ),
        Judgement("settle_time_s", "p95", CONTACT_SETTLE_S, "<=", "contact to settled [s]"),
    ),
    "guiding": tuple(
        Judgement(
            f"{path}.max_deviation_3d_m",
            "p95",
            GUIDING_DEVIATION_M,
            "<=",
            f"largest {path} deviation in 3-D [m] (paper ≈ 5 mm)",
        )
        for path in GUIDING_PATHS
    ),
    "multi": (
        Judgement(
            "max_region_violation_m",
            "worst",
            MULTI_REGION_VIOLATION_M,
            "<=",
            "tip outside the region [m], every world",
        ),
        Judgement("contact_lost", "worst", 0.0, "<=", "contact never lost, in any world"),
        Judgement(
            "max_angle_deg",
            "p95",
            MULTI_ANGLE_DEG,
            "<=",
            "tool angle while sliding [deg] (paper ≈ 2°)",
        ),
    ),
}


def judgements_markdown() -> str:
    """The judgement table of ``docs/scenarios.md``, from :data:`JUDGEMENTS`."""
    lines = ["| experiment | metric | statistic | must be | why |", "|---|---|---|---|---|"]
    for experiment, judgements in JUDGEMENTS.items():
        for j in judgements:
            lines.append(
                f"| {experiment} | `{j.metric}` | {j.statistic} | {j.relation} {j.limit:g} "
                f"| {j.why} |"
            )
    return "\n".join(lines) + "\n"
