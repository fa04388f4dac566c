"""Scenarios at the UR5's workspace edges (issue 12): a person pulling the tool into each edge.

Each is experiment 3's line (the lab's world of :func:`~comanip.services.lab.scenario_io.
default_scenarios`, free space) started where a horizontal pull drives one limit of
:mod:`comanip.edges` to its floor, the person's line going on past it; the hand lets go
(``operator.release_s``) one second after the line ends and the run goes on two more seconds,
so the rest after the person stops is measured. The start poses and directions were found on
the nominal kinematics, the tool's orientation held (``python -m comanip.services.lab.
edge_scenarios DIR`` writes them as TOML):

* ``edge_elbow``: experiment 3's start, +x (the issue's outward pull): the elbow stretches
  (q₃ → 0) after about 0.30 m;
* ``edge_shoulder``: the same start, −x toward the base: the wrist point reaches joint 1's
  plane after about 0.44 m;
* ``edge_wrist``: the tool horizontal (q₄ = −π, q₅ = −0.45), −y: q₅ → 0 after about 0.2 m
  (the hand's torque turns the tool about the base as it pulls);
* ``edge_joint``: joint 1 at −2π + 0.35 rad (a full turn round), pulled clockwise about the
  base: joint 1 reaches its URDF limit after about 0.14 m.

:data:`UNTUNED` holds further pulls at the edges, on start poses and directions nobody tuned
anything to: run as a check, not designed to pass.
"""

from __future__ import annotations

import math
import pathlib
import sys
from typing import Final, NamedTuple

from comanip.scenario import Q_START, Scenario, Vector3, Vector6
from comanip.scenario_toml import save_scenario

from .scenario_io import default_scenarios

#: Hand speeds of the edge runs [m/s]: experiment 3's careful 0.02 and the issue's 0.05.
EDGE_SPEEDS_M_S: Final = (0.02, 0.05)
#: When the hand starts [s], how long it keeps pulling after its line ends [s], and the run's
#: time after it lets go [s].
EDGE_START_S: Final = 1.0
EDGE_HOLD_S: Final = 1.0
EDGE_TAIL_S: Final = 2.0


class EdgePull(NamedTuple):
    """A pull into an edge: the start pose, the line's direction and length [m]."""

    q0: Vector6
    direction: Vector3
    length: float


_HALF_PI = math.pi / 2.0
_Q_WRIST: Vector6 = (0.0, -_HALF_PI, _HALF_PI, -math.pi, -0.45, 0.0)
_Q_JOINT: Vector6 = (-2.0 * math.pi + 0.35, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)
_JOINT_AZIMUTH = 0.35 + math.atan2(0.10915, 0.4869)  # the tip's azimuth at _Q_JOINT

#: The judged pulls, one per edge.
EDGES: Final[dict[str, EdgePull]] = {
    "elbow": EdgePull(Q_START, (1.0, 0.0, 0.0), 0.45),
    "shoulder": EdgePull(Q_START, (-1.0, 0.0, 0.0), 0.7),
    "wrist": EdgePull(_Q_WRIST, (0.0, -1.0, 0.0), 0.5),
    "joint": EdgePull(_Q_JOINT, (math.sin(_JOINT_AZIMUTH), -math.cos(_JOINT_AZIMUTH), 0.0), 0.3),
}

#: Pulls nobody tuned to: the outward pull diagonally, toward the base diagonally, the
#: horizontal tool pulled the other way round.
UNTUNED: Final[dict[str, EdgePull]] = {
    "elbow_diagonal": EdgePull(
        Q_START, (math.cos(math.radians(30.0)), math.sin(math.radians(30.0)), 0.0), 0.45
    ),
    "shoulder_diagonal": EdgePull(
        Q_START, (-math.cos(math.radians(20.0)), -math.sin(math.radians(20.0)), 0.0), 0.6
    ),
    "wrist_diagonal": EdgePull(
        _Q_WRIST, (math.cos(math.radians(-45.0)), math.sin(math.radians(-45.0)), 0.0), 0.4
    ),
}


def edge_scenario(name: str, pull: EdgePull, speed: float) -> Scenario:
    """The lab's line scenario of experiment 3 made into the pull ``pull`` at ``speed``.

    The line starts where the true tool tip is at the start (``centre`` None): the person pulls
    the tool from where they see it. The hand pulls horizontally only (``vertical`` False,
    unlike experiment 3's person, who holds the height too): a dive at the edge is then the
    robot's alone, not hidden by the person holding the tool up.
    """
    line = default_scenarios("guiding")[1]
    line_end_s = EDGE_START_S + pull.length / speed + 0.5  # + the path's ramp
    release_s = line_end_s + EDGE_HOLD_S
    operator = line.operator.model_copy(
        update={
            "centre": None,  # from the tool tip where it is: the person pulls it from there
            "vertical": False,  # nobody holds the height: a dive is the robot's own
            "direction": pull.direction,
            "length": pull.length,
            "speed": speed,
            "start_s": EDGE_START_S,
            "release_s": release_s,
        }
    )
    return line.model_copy(
        update={
            "name": f"edge_{name}_{round(speed * 1000):03d}",
            "q0": pull.q0,
            "duration_s": math.ceil(release_s + EDGE_TAIL_S),
            "operator": operator,
        }
    )


def edge_scenarios(untuned: bool = False) -> list[Scenario]:
    """Every judged edge pull at both speeds; with ``untuned``, the untuned pulls at 0.05 m/s."""
    if untuned:
        return [edge_scenario(name, pull, EDGE_SPEEDS_M_S[1]) for name, pull in UNTUNED.items()]
    return [
        edge_scenario(name, pull, speed)
        for name, pull in EDGES.items()
        for speed in EDGE_SPEEDS_M_S
    ]


def main(argv: list[str] | None = None) -> int:
    """Write every edge scenario (judged and untuned) as TOML into the folder argv[0]."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m comanip.services.lab.edge_scenarios DIR", file=sys.stderr)
        return 2
    folder = pathlib.Path(args[0])
    folder.mkdir(parents=True, exist_ok=True)
    for scenario in (*edge_scenarios(), *edge_scenarios(untuned=True)):
        print(save_scenario(scenario, folder / f"{scenario.name}.toml"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
