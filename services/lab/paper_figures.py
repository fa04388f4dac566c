"""The paper's numbers of §6, each with the sentence that says it (the Chinese original and a
translation): what :mod:`.report` sets ours beside and :mod:`.paper_marks` draws in grey.
"""

from __future__ import annotations

from typing import NamedTuple


class PaperFigure(NamedTuple):
    """One number of the paper's §6 and where it is said."""

    metric: str  # key in metrics.json: "rms_force_N[x]", "circle.max_deviation_m"
    value: float | None  # None: the paper says it only in words
    unit: str
    source: str  # the paper's sentence (Chinese original)
    translation: str


_RMS = "各个方向力补偿的均方根误差 (理想状态下补偿以后为 0) 分别为 0.02 N、0.03 N、0.08 N、0.003 N·m、0.001 N·m、0.001 N·m"  # noqa: E501
_RMS_EN = (
    "the RMS errors of the compensation in each direction (ideally 0 after compensation) are "
    "0.02 N, 0.03 N, 0.08 N, 0.003 N·m, 0.001 N·m, 0.001 N·m"
)
_MAX = "最大误差为 0.15 N (传感器 II 在 Z 轴方向上的误差最大, 其量程为 200 N, 测量精度为 0.1 N), 力矩误差为 0.01 N·m"  # noqa: E501
_MAX_EN = (
    "the largest error is 0.15 N (sensor II errs most along Z; its range is 200 N, its "
    "precision 0.1 N), the torque error 0.01 N·m"
)
_DEVIATION = "运动轨迹的最大偏离量约为 0.5 cm (与控制的速度有关, 速度越大, 精度越低)"
_DEVIATION_EN = (
    "the largest deviation of the trajectory is about 0.5 cm (it depends on the speed: the "
    "faster, the less precise)"
)
_PEAKS = "从图 9 可知机械臂共 6 次接近安全区域的边界, 对应于图 10 中的 f_h 也出现了 6 次极值"
_PEAKS_EN = (
    "Fig. 9 shows that the arm approached the boundary of the safe region 6 times; f_h in "
    "Fig. 10 has 6 extrema to match"
)

_FRICTION = "由于移动过程中存在摩擦力, 因此末端工具姿态的调整存在 2° 左右的误差"
_FRICTION_EN = "because of friction while moving, the tool's attitude is off by about 2°"


def _compensation_figures(prefix: str) -> tuple[PaperFigure, ...]:
    """The compensation's RMS and largest errors, each metric's name led by ``prefix``."""
    return (
        *(
            PaperFigure(f"{prefix}rms_force_N[{axis}]", value, "N", _RMS, _RMS_EN)
            for axis, value in zip("xyz", (0.02, 0.03, 0.08), strict=True)
        ),
        *(
            PaperFigure(f"{prefix}rms_torque_Nm[{axis}]", value, "N·m", _RMS, _RMS_EN)
            for axis, value in zip("xyz", (0.003, 0.001, 0.001), strict=True)
        ),
        PaperFigure(f"{prefix}max_force_error_N", 0.15, "N", _MAX, _MAX_EN),
        PaperFigure(f"{prefix}max_torque_error_Nm", 0.01, "N·m", _MAX, _MAX_EN),
    )


#: The paper's numbers per experiment, §6.
PAPER_FIGURES: dict[str, tuple[PaperFigure, ...]] = {
    # The same figures again with "moving_": the paper's are of readings taken while the
    # posture changes.
    "compensation": (*_compensation_figures(""), *_compensation_figures("moving_")),
    "contact": (
        PaperFigure(
            "contact_time_s",
            2.3,
            "s",
            "在第 2.3 s 时末端开始与环境接触",
            "at 2.3 s the tool tip begins to touch the environment",
        ),
        PaperFigure(
            "setpoint_reached_s",
            6.0,
            "s",
            "在第 6 s 时接触力达到了 6 N",
            "at 6 s the contact force reached 6 N",
        ),
        PaperFigure(
            "steady_force_error_N",
            0.2,
            "N",
            "此后接触力维持在 6 N 左右, 并有少许的波动, 稳定以后的控制精度为 0.2 N",
            "from then on the force stays about 6 N with a little ripple; once settled the "
            "control accuracy is 0.2 N",
        ),
        PaperFigure(
            "initial_angle_deg",
            19.0,
            "deg",
            "姿态从最初的 19° 调整到与接触面基本垂直的状态",
            "the attitude is adjusted from the initial 19° to nearly perpendicular to the surface",
        ),
        PaperFigure(
            "steady_angle_deg",
            0.3,
            "deg",
            "静态下姿态调整的精度为 0.3°",
            "at rest the attitude is adjusted to within 0.3°",
        ),
    ),
    "guiding": (
        PaperFigure("circle.max_deviation_m", 0.005, "m", _DEVIATION, _DEVIATION_EN),
        PaperFigure("line.max_deviation_m", 0.005, "m", _DEVIATION, _DEVIATION_EN),
    ),
    "multi": (
        PaperFigure(
            "max_region_violation_m",
            0.0,
            "m",
            "机械臂在人的引导下运动, 运动被限定在 2 个圆柱面之间",
            "the arm moves as the person guides it, confined between the two cylinders",
        ),
        PaperFigure("boundary_approaches", 6.0, "", _PEAKS, _PEAKS_EN),
        PaperFigure("boundary_force_peaks", 6.0, "", _PEAKS, _PEAKS_EN),
        PaperFigure(
            "force_rms_error_N",
            None,
            "N",
            "接触力 f_c 的控制移动过程中也能保持较好的稳定",
            "the contact force f_c also stays well regulated while moving",
        ),
        PaperFigure("max_angle_deg", 2.0, "deg", _FRICTION, _FRICTION_EN),
        PaperFigure("cruise_max_angle_deg", 2.0, "deg", _FRICTION, _FRICTION_EN),
    ),
}
