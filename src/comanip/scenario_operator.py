"""The simulated person of a run: where the hand pulls the handle and how (a path, a speed, an
impedance, a reaction delay, tremor, a wandering arm). A field of
:class:`~comanip.scenario.Scenario`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Vector3 = tuple[float, float, float]
_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


#: Highest frequency of the person's tremor band [Hz]: physiological tremor is at 8–12 Hz and a
#: person's voluntary motion below ~10 Hz; 50 Hz keeps the band far below the physics step's
#: Nyquist frequency (250 Hz at the largest physics_dt).
MAX_TREMOR_HZ = 50.0
#: Highest frequency of the slow wander of the hand's impedance [Hz]: slow against the tremor
#: and the hand's own motion (co-contraction changes over seconds).
MAX_IMPEDANCE_WANDER_HZ = 2.0


def _band(value: tuple[float, float], name: str, high_limit: float, closed: bool) -> None:
    low, high = value
    top_ok = high <= high_limit if closed else high < high_limit
    if not (0.0 < low < high and top_ok):
        bound = "≤" if closed else "<"
        raise ValueError(
            f"{name}: must be (low, high) with 0 < low < high {bound} {high_limit:g} Hz, "
            f"got {value}"
        )


class Operator(BaseModel):
    """The simulated person: a hand pulling the handle grip so the watched point follows a path.

    The target moves along ``path`` at ``speed`` starting at ``start_s``; the hand holds the grip,
    a point ``grip_offset`` from the handle frame {C1}, so a pull also twists the handle about the
    sensor (the force/torque coupling of §6, experiment 3). The person corrects what they saw
    ``reaction_delay_s`` ago, trembles at 8–12 Hz, stiffens and relaxes the arm slowly, and
    cannot push harder than ``max_force_N``; they know nothing of the safe region or the
    robot's weights (``services/sim/operator.py``).
    """

    model_config = _STRICT

    path: Literal["none", "circle", "line", "back_and_forth"] = Field(
        "none", description="Path of the hand's target; none: the hand is off the handle."
    )
    centre: Vector3 | None = Field(
        None,
        description="Circle centre, line start, or back-and-forth midpoint, world [m] (with "
        "anchor = start: from the contact point at the start); None: that contact point.",
    )
    anchor: Literal["world", "start"] = Field(
        "world",
        description="What centre is measured from: world: the world's origin; start: the "
        "tool tip where the person takes hold (the real one: the person sees the tool).",
    )
    radius: float = Field(0.05, gt=0.0, description="Circle radius [m].")
    direction: Vector3 = Field(
        (1.0, 0.0, 0.0), description="Line / back-and-forth direction, world (normalised)."
    )
    length: float = Field(
        0.1, gt=0.0, description="Line length, or half-amplitude of back-and-forth [m]."
    )
    speed: float = Field(0.02, gt=0.0, le=0.25, description="Target speed along the path [m/s].")
    start_s: float = Field(1.0, ge=0.0, description="When the hand starts moving [s].")
    stiffness: float = Field(
        400.0,
        gt=0.0,
        description="Hand stiffness toward the target, its mean over the run (it wanders by "
        "impedance_variation) [N/m] (arm-held grip).",
    )
    damping: float = Field(
        20.0,
        ge=0.0,
        description="Hand damping, its mean over the run (it wanders with the stiffness) [N·s/m].",
    )
    grip_offset: Vector3 = Field(
        (0.0, 0.0, 0.03),
        description="Where the hand holds, from the handle frame {C1}, in {C1} [m].",
    )
    vertical: bool = Field(
        False,
        description="The hand corrects the height too (a 3-D spring): a person guiding in free "
        "space holds the height they see. False: horizontally only (contact tasks, where "
        "the force control keeps the tool on the surface).",
    )
    watch: Literal["tip", "grip"] = Field(
        "tip",
        description="What the person steers by eye: tip: the spring pulls the grip by the tool "
        "tip's error to the path (the paper's visual feedback, §6 exp. 3); grip: toward the "
        "path carried by the start grip-to-tip offset, blind to the tool turning.",
    )
    reaction_delay_s: float = Field(
        0.2,
        ge=0.0,
        le=1.0,
        description="Reaction delay: the hand corrects the watched point's error to the path "
        "as the person saw the tool this long ago (the path, the intention, is not delayed); "
        "rounded to whole physics steps [s] (people: 0.15–0.25 s).",
    )
    tremor_N: float = Field(
        0.3,
        ge=0.0,
        le=5.0,
        description="Physiological tremor of the hand force: its RMS per world axis, on all "
        "three axes [N] (a few tenths of a newton).",
    )
    tremor_band_hz: tuple[float, float] = Field(
        (8.0, 12.0),
        description="Band (low, high) of the tremor, 0 < low < high < 50 Hz; physiological "
        "tremor is at 8–12 Hz [Hz].",
    )
    impedance_variation: float = Field(
        0.3,
        ge=0.0,
        lt=1.0,
        description="How far the hand's stiffness and damping wander from their means over "
        "the run, as a fraction: both scale by 1 + a·m(t), |m| ≤ 1, m slow (co-contraction) "
        "[-].",
    )
    impedance_band_hz: tuple[float, float] = Field(
        (0.1, 0.5),
        description="Band (low, high) of that slow wander, 0 < low < high ≤ 2 Hz [Hz].",
    )
    max_force_N: float = Field(
        60.0,
        gt=0.0,
        le=300.0,
        description="Largest hand force a person applies: |f| of spring and tremor together is "
        "scaled down to it, its direction kept [N] (a brief one-handed push: 50–100 N).",
    )
    release_s: float | None = Field(
        None,
        gt=0.0,
        description="When the person lets go of the handle: from then on the hand applies no "
        "force, tremor included [s]; None: never (the workspace-edge runs stop pulling).",
    )

    @field_validator("tremor_band_hz")
    @classmethod
    def _tremor_band(cls, value: tuple[float, float]) -> tuple[float, float]:
        _band(value, "tremor_band_hz", MAX_TREMOR_HZ, closed=False)
        return value

    @field_validator("impedance_band_hz")
    @classmethod
    def _impedance_band(cls, value: tuple[float, float]) -> tuple[float, float]:
        _band(value, "impedance_band_hz", MAX_IMPEDANCE_WANDER_HZ, closed=True)
        return value
