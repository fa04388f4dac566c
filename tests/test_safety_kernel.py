"""The safety layer's compiled tick against the Python functions it stands for.

:func:`comanip.safety_kernel.safety_tick` does in one call what the safety service did in a
dozen: :func:`comanip.safety.safety_command` on the region, the feed-forward added to ω_r, the
push of Eq. 18 projected as Eq. 31, its DLS joint velocity, the edge weight and the reference
scaled with it. The reference below is that sequence, written with the library's functions.
Random inputs over every region kind, in and out of contact, with and without a push, near the
arm's singular configurations: equal to 1e-12 (the kernel sums in the functions' order, without
fused multiply-adds; the edge weight's own kernel is already held to its margins to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip import edges
from comanip import safety_kernel as sk
from comanip.chain import Chain, contact_pass, tool_vector
from comanip.edge_kernel import LIMIT_NAMES
from comanip.guiding import GuidingParams, guiding_velocity_floats
from comanip.model import RobotModel
from comanip.regions import Annulus, Box, Region, Sphere
from comanip.safety import SafetyParams, safety_command
from comanip.tool import ToolDescription
from comanip.ur5 import Q_ELBOW_SINGULAR, Q_HOME, Q_WRIST_SINGULAR

TOL = 1e-12


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def _rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


REGIONS: dict[str, Region | None] = {
    "none": None,
    "annulus": Annulus((0.1, -0.4, 0.0), (0.0, 0.1, 1.0), 0.25, 0.6, 0.0, 0.5),
    "solid cylinder": Annulus((0.0, -0.45, 0.2), (0.0, 0.0, 1.0), 0.0, 0.3),
    "box": Box((0.1, -0.45, 0.2), (0.2, 0.15, 0.1), _rotation(np.random.default_rng(5))),
    "sphere": Sphere((0.0, -0.4, 0.2), 0.25),
}


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _reference(
    robot: RobotModel,
    x: dict,
    region: Region | None,
    params: SafetyParams,
    edges_on: bool,
    edge_params: edges.EdgeParams,
    guiding: GuidingParams,
) -> tuple[np.ndarray, np.ndarray, float | None, float | None, float, str | None]:
    """The safety service's tick as it ran before the kernel, after the tracker."""
    normal = x["normal"]
    out = safety_command(x["p"], x["z"], normal, region, params)
    ydot_r = out.ydot_r.copy()
    if x["rate"] is not None:
        ydot_r[3:] += x["rate"]
    weight, limit = 1.0, None
    if edges_on:
        push = np.zeros(6)
        if x["handle"] is not None:
            push = guiding_velocity_floats(x["handle"], guiding)
            if normal is not None:
                push[:3] -= normal * float(normal @ push[:3])
        W = np.asarray(out.W)
        ydot = W * push + (1.0 - W) * ydot_r
        if np.any(ydot):
            qd = edges.push_joint_velocity(x["J"], ydot, edge_params, check=False)
            edge = edges.edge_weight_at(robot, x["q"], qd, edge_params)
            weight, limit = edge.weight, edge.limit
    W_out = np.asarray(out.W) * weight
    if weight < 1.0:
        ydot_r = edges.scaled_reference(out.W, ydot_r, weight)
    return W_out, ydot_r, out.signed_distance, out.tool_angle, weight, limit


@pytest.mark.parametrize("region_name", list(REGIONS))
@pytest.mark.parametrize("edges_on", [True, False])
def test_the_kernel_is_the_services_tick(
    robot: RobotModel, region_name: str, edges_on: bool
) -> None:
    region = REGIONS[region_name]
    params = SafetyParams(theta_r=math.radians(5.0))
    edge_params = edges.EdgeParams()
    guiding = GuidingParams(K_h=(0.005, 0.005, 0.005, 0.2, 0.2, 0.2))
    g = sk.region_vector(region)
    s = sk.parameter_vector(params, edges_on, edge_params, guiding)
    walk = Chain.from_model(robot)
    edge_args = sk.edge_arguments(walk, robot, edge_params)
    chain_args = (walk.R, walk.p, walk.axis, walk.R_s2, walk.p_s2, tool_vector(robot, True))
    rng = np.random.default_rng(hash(region_name) % 2**32 + edges_on)
    limits_seen: set[str | None] = set()
    for case in range(300):
        near = (Q_HOME, Q_ELBOW_SINGULAR, Q_WRIST_SINGULAR)[case % 3]
        q = np.asarray(near) + rng.normal(0.0, 0.2, 6)
        J, z, p = contact_pass(q, float(rng.uniform(0.0, 10.0)), 0.0, *chain_args)
        p = p + rng.normal(0.0, 0.25, 3)  # points in, on and out of the regions
        normal = None
        if case % 4:
            normal = _unit(rng)
            if case % 17 == 1:
                normal = -z.copy()  # aligned: nothing to turn
            elif case % 17 == 2:
                normal = z.copy()  # antiparallel: a fixed perpendicular
            elif case % 5 == 0:
                normal = -z + rng.normal(0.0, 0.05, 3)  # near the cone
                normal /= np.linalg.norm(normal)
        rate = rng.normal(0.0, 0.2, 3) if case % 3 == 0 else None
        handle = rng.normal(0.0, 25.0, 6) if case % 5 else None
        x_in = {"p": p, "z": z, "normal": normal, "rate": rate, "handle": handle, "q": q, "J": J}
        W, ydot_r, d, theta, weight, limit = _reference(
            robot, x_in, region, params, edges_on, edge_params, guiding
        )
        x = np.zeros(sk.X_SIZE)
        x[sk.X_P : sk.X_P + 3], x[sk.X_Z : sk.X_Z + 3] = p, z
        if normal is not None:
            x[sk.X_HAS_NORMAL], x[sk.X_NORMAL : sk.X_NORMAL + 3] = 1.0, normal
        if rate is not None:
            x[sk.X_HAS_RATE], x[sk.X_RATE : sk.X_RATE + 3] = 1.0, rate
        if handle is not None:
            x[sk.X_HAS_HANDLE], x[sk.X_HANDLE : sk.X_HANDLE + 6] = 1.0, handle
        out = np.zeros(sk.O_SIZE)
        sk.safety_tick(x, g, s, q, J, *edge_args, out)
        np.testing.assert_allclose(out[sk.O_W : sk.O_W + 6], W, rtol=0, atol=TOL)
        np.testing.assert_allclose(out[sk.O_YDOT_R : sk.O_YDOT_R + 6], ydot_r, rtol=0, atol=TOL)
        assert (d is None) == math.isnan(out[sk.O_DISTANCE])
        assert d is None or abs(out[sk.O_DISTANCE] - d) <= TOL
        assert (theta is None) == math.isnan(out[sk.O_ANGLE])
        assert theta is None or abs(out[sk.O_ANGLE] - theta) <= TOL
        assert abs(out[sk.O_EDGE_WEIGHT] - weight) <= TOL
        index = int(out[sk.O_EDGE_LIMIT])
        assert (None if index < 0 else LIMIT_NAMES[index]) == limit
        limits_seen.add(limit)
    if edges_on:
        assert len(limits_seen) > 1, limits_seen  # the edges bound in some cases


def test_a_region_with_no_compiled_form_is_refused() -> None:
    from comanip.errors import ParameterError
    from comanip.regions import RegionDistance

    class Plane(Region):
        def evaluate(self, p: object) -> RegionDistance:
            return RegionDistance(0.0, np.array([0.0, 0.0, 1.0]))

    with pytest.raises(ParameterError):
        sk.region_vector(Plane())
