"""Figures of a guiding run at the workspace's edge (issue 12), from its recording alone.

A run's edge is *felt* at the first sample where the safety service's w_edge (the recorded
``edge_weight``) falls below :data:`EDGE_FELT_WEIGHT`: the tool then moves at most half as fast
as the person's push asks. The figures:

* ``edge_time_s`` and ``edge_handle_force_N``: when, and |f| of the person's hand (the true
  force at the handle, what the person feels) then; ``peak_handle_force_N`` the largest |f|
  after it, ``force_rise_N`` the difference (a wall: the force rises while the tool stands);
* ``max_deviation_3d_to_edge_m``: the tip's 3-D distance from the person's line (the segment)
  from the start of the evaluation window (:func:`~comanip.services.lab.metrics.guiding_window`)
  to the edge, and ``max_deviation_3d_m`` to the end of the run;
* ``max_height_change_m``: the largest |z − z₀| of the tip over the whole run, z₀ its height
  at the start: height nobody asked for (the hand pulls horizontally, along a horizontal
  line);
* ``configuration_flips``: how many of the UR5's three configuration signs — sin q₃ (elbow),
  sin q₅ (wrist), ρ (shoulder, :func:`comanip.edges.shoulder_distance` on the nominal arm) —
  ever differ from their sign at the start (values within :data:`SIGN_TOLERANCE` of zero count
  as a flip: the arm is at the singularity);
* ``max_joint_speed_rad_s``: the largest measured |q̇ᵢ|;
* ``stop_time_s``: when the person stops pulling — the hand lets go (the true handle force is
  zero from then on), or else the target stops (its speed below
  :data:`~comanip.services.lab.metrics.DEFAULT_TARGET_MOVING_M_S` from then on); NaN if never;
* ``rest_time_s``: from then until every later sample has all |q̇ᵢ| ≤ :data:`REST_SPEED_RAD_S`.
"""

from __future__ import annotations

import math
from typing import Final, TypedDict

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray
from comanip.edges import shoulder_distance
from comanip.errors import ParameterError
from comanip.model import RobotModel
from comanip.tool import ToolDescription

from .metrics import DEFAULT_TARGET_MOVING_M_S, PlanarPath, guiding_window
from .recording import Recording

#: w_edge below which the edge counts as felt [-].
EDGE_FELT_WEIGHT: Final = 0.5
#: Joint speed below which the arm counts as at rest [rad/s] (0.57°/s; the tip moves < 1 cm/s).
REST_SPEED_RAD_S: Final = 0.01
#: |sin q₃|, |sin q₅| [-] or |ρ| [m] below which the configuration's sign counts as lost.
SIGN_TOLERANCE: Final = 1e-3

_NAN = math.nan


class EdgeMetrics(TypedDict):
    """A guiding run at the workspace's edge."""

    edge_felt: bool
    edge_time_s: float  # NaN when never felt
    edge_handle_force_N: float
    peak_handle_force_N: float  # after the edge (NaN when never felt)
    force_rise_N: float
    max_deviation_3d_to_edge_m: float  # to the end when never felt
    max_deviation_3d_m: float
    max_height_change_m: float
    configuration_flips: int
    flipped: list[str]  # which of elbow, wrist, shoulder
    max_joint_speed_rad_s: float
    stop_time_s: float
    rest_time_s: float  # NaN when the person never stops or the arm never rests


def configuration_signs(q: npt.ArrayLike, robot: RobotModel | None = None) -> FloatArray:
    """sin q₃, sin q₅ and ρ per sample, (N, 3) (module docstring)."""
    joints = np.asarray(q, dtype=np.float64).reshape(-1, 6)
    model = robot if robot is not None else RobotModel.from_urdf(ToolDescription.default())
    rho = np.array([shoulder_distance(model, row).rho for row in joints])
    return np.column_stack([np.sin(joints[:, 2]), np.sin(joints[:, 4]), rho])


def _flips(signs: FloatArray) -> list[str]:
    start = np.sign(signs[0])
    flipped = []
    for k, name in enumerate(("elbow", "wrist", "shoulder")):
        lost = (np.sign(signs[:, k]) != start[k]) | (np.abs(signs[:, k]) < SIGN_TOLERANCE)
        if start[k] == 0.0 or bool(np.any(lost)):
            flipped.append(name)
    return flipped


def _stop_index(rec: Recording) -> int | None:
    """First sample from which the person pulls no more (module docstring), or None."""
    if rec.has("f_handle_true"):
        pulling = np.linalg.norm(rec.column("f_handle_true")[:, :3], axis=1) > 0.0
        if pulling.any() and not pulling[-1]:
            return int(np.flatnonzero(pulling)[-1]) + 1
    if rec.has("target"):
        target = rec.column("target")
        if np.all(np.isfinite(target)) and len(rec) > 1:
            speed = np.linalg.norm(np.gradient(target, rec.t, axis=0), axis=1)
            moving = speed > DEFAULT_TARGET_MOVING_M_S
            if moving.any() and not moving[-1]:
                return int(np.flatnonzero(moving)[-1]) + 1
    return None


def edge_metrics(rec: Recording, path: PlanarPath, robot: RobotModel | None = None) -> EdgeMetrics:
    """The figures of the module docstring for one run along ``path``.

    Args:
        rec: Columns ``t, q, qd, p_contact, f_handle_true, target`` and, if recorded,
            ``edge_weight``.
        path: The person's line.
        robot: The nominal model for ρ (default: the UR5 with the default tool).

    Raises:
        ParameterError: If the recording is empty or lacks a column.
    """
    if len(rec) == 0:
        raise ParameterError("edge_metrics: the recording is empty")
    t = rec.t
    tip = rec.column("p_contact")
    force = np.linalg.norm(rec.column("f_handle_true")[:, :3], axis=1)
    # A recording without the column (made before the edges were limits) felt no edge.
    weight = np.ones_like(t)
    if rec.has("edge_weight"):
        weight = np.nan_to_num(rec.column("edge_weight"), nan=1.0)
    felt = np.flatnonzero(weight < EDGE_FELT_WEIGHT)
    start_s, _ = guiding_window(rec, path)
    distance = path.distance(tip)
    in_window = t >= start_s
    i_edge = int(felt[0]) if felt.size else None
    to_edge = in_window & (t <= t[i_edge]) if i_edge is not None else in_window
    qd = rec.column("qd")
    signs = configuration_signs(rec.column("q"), robot)
    flipped = _flips(signs)
    result = EdgeMetrics(
        edge_felt=i_edge is not None,
        edge_time_s=_NAN,
        edge_handle_force_N=_NAN,
        peak_handle_force_N=_NAN,
        force_rise_N=_NAN,
        max_deviation_3d_to_edge_m=float(np.max(distance[to_edge])) if to_edge.any() else _NAN,
        max_deviation_3d_m=float(np.max(distance[in_window])) if in_window.any() else _NAN,
        max_height_change_m=float(np.max(np.abs(tip[:, 2] - tip[0, 2]))),
        configuration_flips=len(flipped),
        flipped=flipped,
        max_joint_speed_rad_s=float(np.max(np.abs(qd))),
        stop_time_s=_NAN,
        rest_time_s=_NAN,
    )
    if i_edge is not None:
        result["edge_time_s"] = float(t[i_edge])
        result["edge_handle_force_N"] = float(force[i_edge])
        result["peak_handle_force_N"] = float(np.max(force[i_edge:]))
        result["force_rise_N"] = result["peak_handle_force_N"] - result["edge_handle_force_N"]
    i_stop = _stop_index(rec)
    if i_stop is not None:
        result["stop_time_s"] = float(t[i_stop])
        moving = np.max(np.abs(qd[i_stop:]), axis=1) > REST_SPEED_RAD_S
        if not moving[-1]:
            i_rest = i_stop + (int(np.flatnonzero(moving)[-1]) + 1 if moving.any() else 0)
            result["rest_time_s"] = float(t[i_rest] - t[i_stop])
    return result
