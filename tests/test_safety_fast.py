"""safety's per-tick maths on floats give the numpy code's numbers to the bit.

The references below are the numpy versions as they were written before the float rewrite.
Equality, not closeness: the rewrite does the same floating point operations in the same order.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from comanip import regions
from comanip.guiding import GuidingParams, guiding_velocity
from comanip.normal_tracking import NormalTracker
from comanip.safety import (
    SafetyParams,
    position_weight,
    rotation_weight,
    safety_command,
)


def _reference_command(p, z, n, region, params):  # type: ignore[no-untyped-def]
    z = z / math.sqrt(float(z @ z))
    if region is None:
        d, w_pos, v_r = None, 1.0, np.zeros(3)
    else:
        d, g = region.evaluate(p)
        w_pos = position_weight(d, params)
        speed = min(params.k_region * max(d + params.region_margin, 0.0), params.v_region_max)
        v_r = np.zeros(3) if speed == 0.0 else -speed * g
    theta, w_rot, omega_r = None, params.w_rot_no_contact, np.zeros(3)
    if n is not None:
        n = n / math.sqrt(float(n @ n))
        axis = np.cross(n, z)
        sin_theta, cos_theta = math.sqrt(float(axis @ axis)), -float(z @ n)
        theta = math.atan2(sin_theta, cos_theta)
        w_rot = rotation_weight(theta, params)
        theta_on = max(params.theta_r - params.angle_margin, 0.0)
        speed = min(params.k_angle * max(theta - theta_on, 0.0), params.omega_max)
        if speed != 0.0 and sin_theta > 1e-12:
            omega_r = speed * axis / sin_theta
        v_r = v_r - n * float(n @ v_r)
    return [w_pos] * 3 + [w_rot] * 3, np.concatenate([v_r, omega_r]).tolist(), d, theta


def test_safety_command_equals_the_numpy_reference() -> None:
    rng = np.random.default_rng(21)
    params = SafetyParams(theta_r=math.radians(3.0))
    region = regions.Annulus((0.4, 0.1, 0.0), (0.0, 0.0, 1.0), 0.05, 0.25)
    for k in range(2000):
        p = rng.uniform(-0.1, 0.7, 3)
        R = pin.exp3(rng.normal(0.0, 1.5, 3))
        z = R[:, 2]
        n = None if k % 4 == 0 else -z + rng.normal(0.0, 0.3, 3)
        n = None if n is None else n / np.linalg.norm(n)
        out = safety_command(p, z, n, None if k % 5 == 0 else region, params)
        W, ydot_r, d, theta = _reference_command(p, z, n, None if k % 5 == 0 else region, params)
        assert out.W.tolist() == W
        assert out.ydot_r.tolist() == ydot_r
        assert (out.signed_distance, out.tool_angle) == (d, theta)


def _shape_magnitude(v: np.ndarray, deadband: float, clamp: float) -> np.ndarray:
    """Eq. (18)'s deadband and clamp written with numpy: |v| → min(|v|, clamp) − deadband."""
    norm = float(np.linalg.norm(v))
    if norm <= deadband:
        return np.zeros_like(v)
    return v * ((min(norm, clamp) - deadband) / norm)


def test_guiding_equals_the_numpy_reference() -> None:
    rng = np.random.default_rng(22)
    params = GuidingParams(K_h=(0.01, 0.01, 0.01, 0.2, 0.2, 0.2))
    for _ in range(2000):
        f = rng.normal(0.0, 1.0, 6) * rng.choice([0.5, 5.0, 80.0], 6)
        shaped = np.concatenate(
            [
                _shape_magnitude(f[:3], params.force_deadband, params.force_clamp),
                _shape_magnitude(f[3:], params.torque_deadband, params.torque_clamp),
            ]
        )
        reference = np.asarray(params.K_h) * shaped
        assert guiding_velocity(f, params).tolist() == reference.tolist()


def _reference_rate(history, t, normal, tip, tracker):  # type: ignore[no-untyped-def]
    t0, n0, tip0 = history[0]
    span = t - t0
    rate = np.zeros(3)
    if span >= 0.5 * tracker.window_s:
        travel = (tip - tip0) / span
        v_t = travel - float(travel @ normal) * normal
        speed = float(np.linalg.norm(v_t))
        axis = np.cross(n0, normal)
        s = float(np.linalg.norm(axis))
        if speed >= tracker.min_speed and s > 0.0:
            about = np.cross(normal, v_t / speed)
            angle = math.atan2(s, float(n0 @ normal))
            along = float((axis / s) @ about) * angle / span
            cap = min(tracker.max_rate, tracker.max_curvature * speed)
            if abs(along) >= tracker.min_rate:
                rate = about * max(-cap, min(cap, along))
    return rate


def test_normal_tracker_equals_the_numpy_reference() -> None:
    rng = np.random.default_rng(23)
    tracker = NormalTracker(0.25, 0.2, 0.05, 0.5)
    normal, tip = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    turning = 0
    for k in range(1500):
        t = 0.002 * k
        normal = normal + rng.normal(0.0, 0.01, 3)
        normal = normal / np.linalg.norm(normal)
        tip = tip + np.array([2e-5, 1e-5, 0.0]) + rng.normal(0.0, 1e-6, 3)
        ahead, rate = tracker.update(t, normal, tip)
        history = list(tracker._history)
        assert rate.tolist() == _reference_rate(history, t, normal, tip, tracker).tolist()
        turning += bool(rate.any())
        rotation = rate * tracker.lead_s
        if rotation.any():
            # The lead's turn is Rodrigues on floats, not exp3's matrix: equal to rounding.
            turned = pin.exp3(rotation) @ normal
            expected = turned / float(np.linalg.norm(turned))
            np.testing.assert_allclose(ahead, expected, rtol=0, atol=1e-15)
    assert turning > 100  # the rate's branch was taken


def test_contact_pass_equals_forward_and_contact_kinematics() -> None:
    from comanip.model import RobotModel
    from comanip.tool import ToolDescription

    robot = RobotModel.from_urdf(ToolDescription.default())
    rng = np.random.default_rng(24)
    for _ in range(300):
        q, f_s = rng.uniform(-3.0, 3.0, 6), float(rng.uniform(-20.0, 5.0))
        kin, p_contact = robot.contact_pass(q, f_s=f_s, with_sag=True)
        reference = robot.forward(q, f_s=f_s, with_sag=True)
        apart = robot.contact_kinematics(q, f_s=f_s, with_sag=True)
        assert p_contact.tolist() == reference.T_world_C2[:3, 3].tolist()
        assert list(kin.z_tool) == reference.T_world_S2[:3, 2].tolist()
        assert kin.J.tolist() == apart.J.tolist()
        assert kin.delta_x == apart.delta_x == reference.delta_x
