"""The unchecked per-sample paths of sensor_io against the checked functions they stand for.

The Python fast paths (LowPassFilter.step, the estimator's step) do the
same floating point operations in the same order as the checked function (the numpy products on
the same arrays): equality, not closeness. The compiled per-sample work sensor_io runs
(:mod:`comanip.sample_kernel`) is held to the same references, and to the normal's rules
written out here with the library's pieces as sensor_io ran them in Python, to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from comanip import sample_kernel as sk
from comanip.compensation import ToolParams, compensate
from comanip.filters import LowPassFilter
from comanip.friction_cone import within_cone
from comanip.hybrid import ContactNormalEstimator
from comanip.model import RobotModel
from comanip.tool import ToolDescription


def _params(rng: np.random.Generator, spring: bool, mount: bool) -> ToolParams:
    return ToolParams(
        G=float(rng.uniform(0.5, 20.0)),
        r=rng.normal(0.0, 0.05, 3),
        f0=rng.normal(0.0, 2.0, 3),
        tau0=rng.normal(0.0, 0.2, 3),
        spring_compliance=5e-4 if spring else 0.0,
        mount_rotation=rng.normal(0.0, 0.02, 3) if mount else np.zeros(3),
    )


def test_filter_step_equals_update() -> None:
    rng = np.random.default_rng(4)
    checked, fast = LowPassFilter(5.0, 500.0, dim=6), LowPassFilter(5.0, 500.0, dim=6)
    x, u_prev = None, None  # the state as the filter computed it with np.outer
    for _ in range(500):
        u = rng.normal(0.0, 3.0, 6)
        a, b = checked.update(u), fast.step(u.copy())
        assert a.value.tolist() == b.value.tolist()
        assert a.derivative.tolist() == b.derivative.tolist()
        if x is None or u_prev is None:
            x = np.vstack([u, np.zeros(6)])
        else:
            x = checked._Ad @ x + np.outer(checked._Bd, u_prev + u)
        u_prev = u
        assert b.value.tolist() == x[0].tolist() and b.derivative.tolist() == x[1].tolist()


def test_normal_step_equals_update() -> None:
    rng = np.random.default_rng(5)
    checked, fast = ContactNormalEstimator(1.0, 0.5), ContactNormalEstimator(1.0, 0.5)
    for _ in range(500):
        f = rng.normal(0.0, 1.0, 3)
        a, b = checked.update(f), fast.step(f)
        assert (a.in_contact, a.force) == (b.in_contact, b.force)
        assert (a.normal is None) == (b.normal is None)
        if a.normal is not None and b.normal is not None:
            assert a.normal.tolist() == b.normal.tolist()


def test_sensor_placements_equal_forward() -> None:
    robot = RobotModel.from_urdf(ToolDescription.default())
    rng = np.random.default_rng(6)
    for _ in range(200):
        q = rng.uniform(-3.0, 3.0, 6)
        kin = robot.forward(q)
        T1, T2 = robot.sensor_placements(q)
        assert T1.tolist() == kin.T_world_S1.tolist()
        assert T2.tolist() == kin.T_world_S2.tolist()
        assert T2.flags.c_contiguous == kin.T_world_S2.flags.c_contiguous


# ---------------------------------------------------------------------------------------------
# The compiled per-sample work (comanip.sample_kernel): the kernels sum in the reference's order
# without fused multiply-adds, so they agree to a few ulps; 1e-12 of the signal's scale is a
# bound with room, far below any figure (0.1 mN).
# ---------------------------------------------------------------------------------------------

TOL = 1e-12


def _constants(params: ToolParams, filt: LowPassFilter, turned: bool, fault: float) -> np.ndarray:
    c = np.zeros(sk.C_SIZE)
    c[sk.C_MOUNTED] = 1.0 if np.any(params.mount_rotation) else 0.0
    c[sk.C_SPRING], c[sk.C_G] = params.spring_compliance, params.G
    c[sk.C_TURNED] = 1.0 if turned else 0.0
    c[sk.C_AD : sk.C_BD + 2] = sk.filter_constants(filt._Ad, filt._Bd)
    c[sk.C_FAULT_FORCE], c[sk.C_FAULT_TORQUE] = fault, fault / 10.0
    return c


def test_channel_sample_is_eq27_rotated_and_filtered() -> None:
    rng = np.random.default_rng(11)
    for case in range(24):
        params = _params(rng, spring=case % 2 == 0, mount=case % 3 == 0)
        turned = case % 4 < 2
        world_ref = LowPassFilter(5.0, 500.0, dim=6)
        sensor_ref = LowPassFilter(5.0, 500.0, dim=6)
        c = _constants(params, world_ref, turned, fault=1e3)
        s = np.zeros((sk.S_ROWS, 6))
        r = np.zeros(sk.R_SIZE)
        gmap = np.array(params._gravity_map, order="C")
        offset = np.array(params.offset_wrench, order="C")
        R_mount = np.array(params.R_mount, order="C")
        R = pin.exp3(rng.normal(0.0, 2.0, 3))
        for _ in range(150):
            R = R @ pin.exp3(rng.normal(0.0, 0.01, 3))  # a turning sensor
            wrench = rng.normal(0.0, 10.0, 6)
            sk.channel_sample(wrench, R, gmap, offset, R_mount, c, s, r)
            contact = compensate(wrench, R, params)
            assert r[sk.R_OVER] == 0.0
            assert abs(r[sk.R_PEAK] - np.linalg.norm(contact[:3])) <= TOL * 100
            assert r[sk.R_RAW_FORCE] == np.linalg.norm(wrench[:3])
            if turned:
                M = params.R_mount
                contact = np.concatenate([M @ contact[:3], M @ contact[3:]])
            world = np.concatenate([R @ contact[:3], R @ contact[3:]])
            a, b = world_ref.update(world), sensor_ref.update(contact)
            np.testing.assert_allclose(s[sk.S_WORLD], a.value, rtol=0, atol=TOL * 100)
            np.testing.assert_allclose(s[sk.S_WORLD + 1], a.derivative, rtol=0, atol=TOL * 1e5)
            np.testing.assert_allclose(s[sk.S_SENSOR], b.value, rtol=0, atol=TOL * 100)
            np.testing.assert_allclose(s[sk.S_SENSOR + 1], b.derivative, rtol=0, atol=TOL * 1e5)


def test_a_reading_past_the_fault_fraction_is_not_filtered() -> None:
    rng = np.random.default_rng(12)
    params = _params(rng, spring=True, mount=False)
    c = _constants(params, LowPassFilter(5.0, 500.0, dim=6), False, fault=50.0)
    s, r = np.zeros((sk.S_ROWS, 6)), np.zeros(sk.R_SIZE)
    args = (
        np.array(params._gravity_map, order="C"),
        np.array(params.offset_wrench, order="C"),
        np.array(params.R_mount, order="C"),
    )
    sk.channel_sample(np.array([1.0, 2.0, 3.0, 0.1, 0.1, 0.1]), np.eye(3), *args, c, s, r)
    before = s.copy()
    for wrench in ([60.0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 5.1]):  # force, then torque
        sk.channel_sample(np.array(wrench, dtype=float), np.eye(3), *args, c, s, r)
        assert r[sk.R_OVER] == 1.0
        np.testing.assert_array_equal(s, before)
    assert r[sk.R_RAW_FORCE] == 0.0


class _ReferenceNormal:
    """The normal's rules as sensor_io ran them in Python before they were compiled."""

    def __init__(self, on: float, off: float, cone_deg: float, radius: float) -> None:
        self.estimator = ContactNormalEstimator(on, off)
        self.slow = LowPassFilter(1.0, 500.0, dim=3)
        self.off, self.cone, self.radius = off, math.radians(cone_deg), radius
        self.normal: np.ndarray | None = None
        self.held: tuple[np.ndarray, np.ndarray | None] | None = None

    def step(self, f: np.ndarray, sliding: np.ndarray | None, tip: np.ndarray | None) -> None:
        slow = force = self.slow.update(f).value
        estimate = self.estimator.update(f)
        if sliding is not None:
            slow = slow - float(slow @ sliding) * sliding
        size = float(np.linalg.norm(slow))
        held = self.held
        near = (
            held is not None
            and held[1] is not None
            and tip is not None
            and float(np.linalg.norm(tip - held[1])) <= self.radius
        )
        if not estimate.in_contact:
            self.normal = self.held = None
        elif size > self.off and sliding is not None:
            self.normal = slow / size
            self.held = (self.normal, tip)
        elif held is not None and near:
            self.normal = held[0]
        elif size > self.off:
            self.normal = slow / size
        else:
            self.normal = estimate.normal
        if self.normal is not None and self.cone > 0.0:
            self.normal = within_cone(self.normal, force, self.cone)


def test_normal_sample_runs_the_normals_rules() -> None:
    rng = np.random.default_rng(13)
    for cone_deg in (10.0, 0.0):
        ref = _ReferenceNormal(1.0, 0.5, cone_deg, 0.002)
        k = np.zeros(sk.K_SIZE)
        k[sk.K_AD : sk.K_BD + 2] = sk.filter_constants(ref.slow._Ad, ref.slow._Bd)
        k[sk.K_ON], k[sk.K_OFF] = 1.0, 0.5
        k[sk.K_CONE], k[sk.K_HOLD_RADIUS] = math.radians(cone_deg), 0.002
        n = np.zeros(sk.N_SIZE)
        tip = np.zeros(3)
        seen = {"contact": 0, "sliding": 0, "held": 0, "lost": 0}
        was_in = False
        for i in range(3000):
            # Phases of 300 samples: off the surface, pressing, sliding, stopped, ...
            phase = (i // 300) % 5
            magnitude = (0.2, 4.0, 4.0, 4.0, 3.0)[phase]
            direction = np.array([0.1, -0.05, 1.0]) + rng.normal(0.0, 0.15, 3)
            f = magnitude * direction / np.linalg.norm(direction)
            sliding = None
            if phase == 2:
                sliding = np.array([1.0, 0.0, -0.1]) / math.hypot(1.0, 0.1)
                tip = tip + np.array([2e-5, 0.0, 0.0])
            elif phase == 4:
                tip = tip + rng.normal(0.0, 5e-4, 3)  # wanders off the held point
            n[sk.N_HAS_SLIDING] = 0.0 if sliding is None else 1.0
            if sliding is not None:
                n[sk.N_SLIDING : sk.N_SLIDING + 3] = sliding
            n[sk.N_HAS_TIP] = 1.0
            n[sk.N_TIP : sk.N_TIP + 3] = tip
            sk.normal_sample(np.ascontiguousarray(f), n, k)
            ref.step(f, sliding, tip.copy())
            assert bool(n[sk.N_IN_CONTACT]) == ref.estimator.in_contact
            assert bool(n[sk.N_HAS_NORMAL]) == (ref.normal is not None)
            if ref.normal is not None:
                np.testing.assert_allclose(n[sk.N_NORMAL : sk.N_NORMAL + 3], ref.normal, atol=TOL)
                seen["contact"] += 1
                seen["sliding"] += sliding is not None
                seen["held"] += phase == 3
            seen["lost"] += was_in and ref.normal is None
            was_in = ref.normal is not None
        assert min(seen.values()) > 0, seen  # every branch was taken
