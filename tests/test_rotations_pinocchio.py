"""Pinocchio's rotations equal the formulas the library and the sim wrote by hand.

The hand-written versions are copied here verbatim as references (they were replaced by
``pin.skew``, ``pin.exp3``, ``pin.log3`` and ``pin.rpy.rpyToMatrix``); on random cases with a
fixed seed each Pinocchio call agrees with its reference to 1e-12, small angles included.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from comanip._typing import FloatArray
from comanip.tool import matrix_to_rpy, rpy_to_matrix

TOLERANCE = 1e-12
CASES = 2000


def skew_reference(v: FloatArray) -> FloatArray:
    S = np.zeros((*v.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def axis_angle_reference(axis: FloatArray, angle: float) -> FloatArray:
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    R: FloatArray = np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)
    return R


def rotate_reference(n: FloatArray, omega: FloatArray, angle_scale: float) -> FloatArray:
    rotation = omega * angle_scale
    angle = math.sqrt(float(rotation @ rotation))
    if angle == 0.0:
        return n
    k = rotation / angle
    turned = (
        n * math.cos(angle)
        + np.cross(k, n) * math.sin(angle)
        + k * float(k @ n) * (1.0 - math.cos(angle))
    )
    out: FloatArray = turned / float(np.linalg.norm(turned))
    return out


def rpy_reference(rpy: tuple[float, float, float]) -> FloatArray:
    roll, pitch, yaw = rpy
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ],
        dtype=np.float64,
    )


def log_reference(R: FloatArray) -> FloatArray:
    cos_angle = min(1.0, max(-1.0, 0.5 * (float(np.trace(R)) - 1.0)))
    angle = math.acos(cos_angle)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    scale = 0.5 if angle < 1e-8 else angle / (2.0 * math.sin(angle))
    rotation_vector: FloatArray = scale * axis
    return rotation_vector


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20170614)


def _unit(rng: np.random.Generator) -> FloatArray:
    v = rng.normal(size=3)
    unit: FloatArray = v / np.linalg.norm(v)
    return unit


def test_skew_equals_the_hand_written_cross_product_matrix(rng: np.random.Generator) -> None:
    for _ in range(CASES):
        v = rng.normal(size=3) * 10.0 ** rng.uniform(-6, 3)
        assert np.array_equal(pin.skew(v), skew_reference(v))
        w = rng.normal(size=3)
        np.testing.assert_allclose(pin.skew(v) @ w, np.cross(v, w), rtol=0, atol=TOLERANCE)


def test_exp3_equals_rodrigues_about_a_unit_axis(rng: np.random.Generator) -> None:
    for _ in range(CASES):
        axis, angle = _unit(rng), rng.uniform(-math.pi, math.pi) * 10.0 ** rng.integers(-9, 1)
        expected = axis_angle_reference(axis, angle)
        np.testing.assert_allclose(pin.exp3(axis * angle), expected, rtol=0, atol=TOLERANCE)
    for axis in np.eye(3):  # the sim's surfaces: quarter turns and tilts about world axes
        for angle in (math.pi / 2.0, math.radians(19.0), 0.0):
            expected = axis_angle_reference(axis, angle)
            np.testing.assert_allclose(pin.exp3(axis * angle), expected, rtol=0, atol=TOLERANCE)


def test_exp3_turns_a_normal_as_the_hand_written_rodrigues_did(rng: np.random.Generator) -> None:
    for _ in range(CASES):
        n, omega = _unit(rng), rng.normal(size=3) * 10.0 ** rng.uniform(-8, 1)
        lead = rng.uniform(0.0, 0.2)
        turned = pin.exp3(omega * lead) @ n
        turned /= np.linalg.norm(turned)
        np.testing.assert_allclose(turned, rotate_reference(n, omega, lead), atol=TOLERANCE)


def test_log3_equals_the_hand_written_rotation_vector(rng: np.random.Generator) -> None:
    # The sim's Newton solve takes the log of small residual rotations; angles stay below
    # about 3 rad (acos loses digits near π, where the hand-written formula was not used).
    for _ in range(CASES):
        rotation_vector = _unit(rng) * rng.uniform(0.0, 3.0) * 10.0 ** rng.integers(-7, 1)
        R = pin.exp3(rotation_vector)
        np.testing.assert_allclose(pin.log3(R), log_reference(R), rtol=0, atol=TOLERANCE)


def test_rpy_to_matrix_equals_the_hand_written_urdf_convention(rng: np.random.Generator) -> None:
    for _ in range(CASES):
        roll, yaw = rng.uniform(-math.pi, math.pi, 2)
        pitch = rng.uniform(-math.pi / 2.0, math.pi / 2.0)
        expected = rpy_reference((roll, pitch, yaw))
        got = rpy_to_matrix((roll, pitch, yaw))
        np.testing.assert_allclose(got, expected, rtol=0, atol=TOLERANCE)
        # and matrix_to_rpy (hand-written: its gimbal-lock convention is not Pinocchio's) inverts it
        np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(got)), got, rtol=0, atol=1e-9)
