"""The compiled controller tick (comanip.tick_kernel) against Pinocchio's contact kinematics
followed by joint_command (the same compiled law, checked; tests/test_control_law.py holds
that to the paper's matrices).

Random inputs in and out of contact, with and without K_d and K_t, near the home pose and at
the UR5's wrist, elbow and shoulder singularities (the damped branch of DLS). The tolerance,
1e-9 relative, is round-off: the chain walked by hand (comanip.chain) against Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from comanip import dls
from comanip.control_law import ControlInputs, ControlLawParams, joint_command
from comanip.force_control import ForceGains
from comanip.guiding import GuidingParams
from comanip.model import RobotModel
from comanip.tick_kernel import TickKernel
from comanip.tick_layout import (
    X_DT,
    X_F,
    X_FDOT,
    X_FH,
    X_FS,
    X_HAS_N,
    X_LEVER_OFFSET,
    X_LIFT,
    X_N,
    X_PROBE,
    X_Q,
    X_QDP,
    X_SETPOINT,
    X_SIZE,
    X_W,
    X_YR,
    pack_inputs,
)
from comanip.tool import ToolDescription
from comanip.ur5 import Q_ELBOW_SINGULAR, Q_HOME, Q_SHOULDER_SINGULAR, Q_WRIST_SINGULAR

RNG = np.random.default_rng(20261213)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def _params(K_d: float, K_t: float) -> ControlLawParams:
    return ControlLawParams(
        K_q=tuple(RNG.uniform(50.0, 150.0, 6)),  # type: ignore[arg-type]
        force_gains=ForceGains(K_p=(1.0,) * 6, K_d=(K_d,) * 6),
        guiding=GuidingParams(K_h=(0.01, 0.01, 0.01, 0.2, 0.2, 0.2)),
        setpoint=6.0,
        approach_speed=0.01,
        K_t=K_t,
    )


def _case(robot: RobotModel, near: np.ndarray, in_contact: bool, spread: float) -> dict:
    q = np.asarray(near) + RNG.uniform(-spread, spread, 6)
    normal = None
    if in_contact:
        n = np.array([0.1, -0.2, 1.0]) + RNG.normal(size=3) * 0.2
        normal = n / np.linalg.norm(n)
    return {
        "q": q,
        "f_s": float(RNG.uniform(-15.0, 2.0)),
        "f_tool": RNG.normal(size=3) * 3.0 + (6.0 * normal if normal is not None else 0.0),
        "fdot_tool": RNG.normal(size=3),
        "normal": normal,
        # Some below the 2 N / 0.2 N·m deadbands, some above the 50 N clamp.
        "f_handle": RNG.normal(size=6) * np.array([30.0, 30.0, 30.0, 2.0, 2.0, 2.0]),
        "W": RNG.uniform(0.0, 1.0, 6),
        "ydot_r": RNG.normal(size=6) * 0.05,
        "qd_previous": RNG.normal(size=6) * 0.3,
        "dt": float(RNG.choice([0.001, 0.002, 0.008])),
        # The tick's setpoint: f_d or a touch below it (comanip.touch).
        "setpoint": float(RNG.choice([6.0, RNG.uniform(0.5, 6.0)])),
        # The probe's stroke (comanip.probe): none, or a few mm/s in any direction.
        "probe": RNG.normal(size=3) * 0.005 if RNG.uniform() < 0.5 else None,
    }


def _reference(
    robot: RobotModel, case: dict, params: ControlLawParams, lever_offset: float = 0.0
) -> tuple[np.ndarray, float]:
    """The reference law; with a lever offset, the Jacobian of C2 at δx − offset."""
    kin = robot.contact_kinematics(case["q"], f_s=case["f_s"], with_sag=True)
    J = (
        kin.J
        if lever_offset == 0.0
        else robot.contact_jacobian(case["q"], kin.delta_x - lever_offset)
    )
    inputs = ControlInputs(
        J=J,
        z_tool=np.asarray(kin.z_tool),
        f_tool=case["f_tool"],
        fdot_tool=case["fdot_tool"],
        normal=case["normal"],
        f_handle=case["f_handle"],
        W=case["W"],
        ydot_r=case["ydot_r"],
        qd_previous=case["qd_previous"],
        dt=case["dt"],
        lift_speed=case.get("lift_speed", 0.0),
        setpoint=case["setpoint"],
        probe=case.get("probe"),
    )
    lam2 = dls.damping_squared(J, params.dls_m, params.dls_lambda_max)
    return joint_command(inputs, params).qd, lam2


def _packed(case: dict) -> np.ndarray:
    x = np.zeros(X_SIZE)
    x[X_Q : X_Q + 6] = case["q"]
    x[X_FS] = case["f_s"]
    x[X_F : X_F + 3] = case["f_tool"]
    x[X_FDOT : X_FDOT + 3] = case["fdot_tool"]
    if case["normal"] is not None:
        x[X_N : X_N + 3] = case["normal"]
        x[X_HAS_N] = 1.0
    x[X_FH : X_FH + 6] = case["f_handle"]
    x[X_W : X_W + 6] = case["W"]
    x[X_YR : X_YR + 6] = case["ydot_r"]
    x[X_QDP : X_QDP + 6] = case["qd_previous"]
    x[X_DT] = case["dt"]
    x[X_LIFT] = case.get("lift_speed", 0.0)
    x[X_SETPOINT] = case["setpoint"]
    if case.get("probe") is not None:
        x[X_PROBE : X_PROBE + 3] = case["probe"]
    return x


@pytest.mark.parametrize("in_contact", [False, True])
@pytest.mark.parametrize(("K_d", "K_t"), [(0.0, 0.0), (0.05, 1e-3)])
@pytest.mark.parametrize(
    ("near", "spread"),
    [
        (Q_HOME, 0.8),
        (Q_WRIST_SINGULAR, 0.01),
        (Q_ELBOW_SINGULAR, 0.01),
        (Q_SHOULDER_SINGULAR, 0.01),
    ],
    ids=["home", "wrist", "elbow", "shoulder"],
)
def test_the_kernel_is_the_reference_law(
    robot: RobotModel, in_contact: bool, K_d: float, K_t: float, near: np.ndarray, spread: float
) -> None:
    params = _params(K_d, K_t)
    kernel = TickKernel(robot, params)
    damped = 0
    for _ in range(40):
        case = _case(robot, near, in_contact, spread)
        reference, lam2 = _reference(robot, case, params)
        damped += lam2 > 0.0
        np.testing.assert_allclose(kernel(_packed(case)), reference, rtol=1e-9, atol=1e-12)
    if near is not Q_HOME:
        assert damped > 0, "the singular cases must exercise the damped branch"


def test_the_kernel_moves_the_tip_along_the_commanded_velocity(robot: RobotModel) -> None:
    """Closed form, independent of the reference code: far from singularities, with no
    limit active and no approach, J q̇ = ẏ_r for W = 0 (Eq. 34), the tip's velocity from finite
    differences of Pinocchio's forward kinematics."""
    params = ControlLawParams(**{**_params(0.0, 0.0).__dict__, "approach_speed": 0.0})
    kernel = TickKernel(robot, params, with_sag=False)
    case = _case(robot, Q_HOME, False, 0.3)
    case.update(W=np.zeros(6), ydot_r=np.array([0.01, -0.02, 0.005, 0.02, 0.0, -0.01]))
    case.update(f_s=0.0, qd_previous=np.zeros(6), dt=1.0)  # dt = 1 s: no acceleration limit
    qd = kernel(_packed(case))
    h = 1e-6
    tip = robot.forward(case["q"]).T_world_C2[:3, 3]
    moved = robot.forward(case["q"] + h * qd).T_world_C2[:3, 3]
    np.testing.assert_allclose((moved - tip) / h, case["ydot_r"][:3], rtol=0, atol=1e-6)


@pytest.mark.parametrize("offset", [-0.004, -0.001])
def test_a_measured_lever_offset_moves_the_contact_point_as_the_reference(
    robot: RobotModel, offset: float
) -> None:
    """X_LEVER_OFFSET puts C2 at L − δx + offset: the reference law with the Jacobian of the
    contact point at δx − offset (comanip.contact_point measures the offset)."""
    params = _params(0.05, 1e-3)
    kernel = TickKernel(robot, params)
    for _ in range(20):
        case = _case(robot, Q_HOME, True, 0.5)
        x = _packed(case)
        x[X_LEVER_OFFSET] = offset
        reference, _ = _reference(robot, case, params, offset)
        np.testing.assert_allclose(kernel(x), reference, rtol=1e-9, atol=1e-12)


def test_the_scheduled_force_gain_is_the_reference(robot: RobotModel) -> None:
    """With the compliance schedule on (a stiff contact k_e = 1e5 N/m), in contact at random
    normals (up to ~35° off the tool axis): the kernel is the reference to 1e-9."""
    base = _params(0.05, 1e-3)
    params = ControlLawParams(
        **{
            **base.__dict__,
            "stiffest_contact": 1e5,
            "spring_stiffness": robot.tool.spring_stiffness,
        }
    )
    kernel = TickKernel(robot, params)
    unscheduled = TickKernel(robot, base)
    differs = 0
    for _ in range(40):
        case = _case(robot, Q_HOME, True, 0.8)
        reference, _ = _reference(robot, case, params)
        qd = kernel(_packed(case))
        np.testing.assert_allclose(qd, reference, rtol=1e-9, atol=1e-12)
        differs += not np.allclose(qd, unscheduled(_packed(case)))
    assert differs > 0, "the schedule must change the command somewhere"


def test_the_schedule_keeps_the_loop_gain_of_the_spring_along_the_axis() -> None:
    """s(α) k_n(α) = k_n(0) for any α: 1/k_n = cos² α / k_s + 1/k_e (a spring and a contact
    in series along n), and s(0) = 1."""
    from comanip.control_law import compliance_schedule

    k_s, k_e = 2000.0, 1e5
    k_n0 = 1.0 / (1.0 / k_s + 1.0 / k_e)
    for angle in np.radians([0.0, 10.0, 30.0, 60.0, 89.0, 90.0]):
        c = float(np.cos(angle))
        k_n = 1.0 / (c * c / k_s + 1.0 / k_e)
        assert compliance_schedule(c, k_s, k_e) * k_n == pytest.approx(k_n0, rel=1e-12)
    assert compliance_schedule(0.3, k_s, 0.0) == 1.0


def test_lifting_off_is_the_reference(robot: RobotModel) -> None:
    """X_LIFT > 0 in contact (comanip.lift_off): the reference law with lift_speed, to 1e-9."""
    params = _params(0.05, 1e-3)
    kernel = TickKernel(robot, params)
    for _ in range(20):
        case = _case(robot, Q_HOME, True, 0.5)
        case["lift_speed"] = 0.01
        reference, _ = _reference(robot, case, params)
        np.testing.assert_allclose(kernel(_packed(case)), reference, rtol=1e-9, atol=1e-12)


def test_lifting_off_retracts_along_the_normal_and_lets_the_pull_through(
    robot: RobotModel,
) -> None:
    """Closed form: lifting, W = 1, ẏ_r = 0, no limit active, J q̇ = lift n + K_h (|f| − db) f̂
    with the person's pull f along n itself, unprojected (without the lift: only the
    tangential part, here none, would pass, and the force loop would press)."""
    params = ControlLawParams(**{**_params(0.0, 0.0).__dict__, "approach_speed": 0.0})
    kernel = TickKernel(robot, params, with_sag=False)
    case = _case(robot, Q_HOME, True, 0.3)
    n = np.asarray(case["normal"])
    pull = 12.0
    case.update(W=np.ones(6), ydot_r=np.zeros(6), f_handle=np.r_[pull * n, 0.0, 0.0, 0.0])
    case.update(f_s=0.0, qd_previous=np.zeros(6), dt=1.0, lift_speed=0.01)
    qd = kernel(_packed(case))
    J = robot.contact_kinematics(case["q"], f_s=0.0, with_sag=False).J
    guiding = params.guiding
    expected = 0.01 * n + guiding.K_h[0] * (pull - guiding.force_deadband) * n
    np.testing.assert_allclose((J @ qd)[:3], expected, rtol=0, atol=1e-9)


def test_after_a_lift_there_is_no_approach(robot: RobotModel) -> None:
    """Out of contact, X_LIFT > 0 (the person lifted the tool off): ẏ_fc = 0, not the approach
    along the tool axis; the reference law the same."""
    params = _params(0.0, 0.0)
    kernel = TickKernel(robot, params)
    case = _case(robot, Q_HOME, False, 0.3)
    case.update(W=np.zeros(6), ydot_r=np.zeros(6), qd_previous=np.zeros(6), dt=1.0)
    assert np.any(kernel(_packed(case)) != 0.0)  # the approach
    case["lift_speed"] = 0.01
    reference, _ = _reference(robot, case, params)
    np.testing.assert_allclose(kernel(_packed(case)), 0.0, atol=1e-15)
    np.testing.assert_allclose(reference, 0.0, atol=1e-15)


def test_the_probe_slides_across_the_normal_as_a_push_would(robot: RobotModel) -> None:
    """Closed form: in contact, no limit active, the probe's velocity v adds
    J Δq̇ = W ∘ (I − n nᵀ) v to the command (Eq. 31 and Eq. 34 act on it as on the person's
    push), its part along n dropped; out of contact it adds nothing."""
    params = _params(0.0, 0.0)
    kernel = TickKernel(robot, params, with_sag=False)
    for in_contact in (True, False):
        case = _case(robot, Q_HOME, in_contact, 0.3)
        case.update(f_s=0.0, qd_previous=np.zeros(6), dt=1.0, probe=None)
        case.update(f_handle=np.zeros(6), ydot_r=np.zeros(6))
        without = kernel(_packed(case))
        v = np.array([0.004, -0.003, 0.002])
        case["probe"] = v
        with_probe = kernel(_packed(case))
        J = robot.contact_kinematics(case["q"], f_s=0.0, with_sag=False).J
        change = (J @ (with_probe - without))[:3]
        if not in_contact:
            np.testing.assert_allclose(change, 0.0, atol=1e-15)
            continue
        n = np.asarray(case["normal"])
        expected = np.asarray(case["W"])[:3] * (v - (v @ n) * n)
        np.testing.assert_allclose(change, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("in_contact", [False, True])
def test_the_named_inputs_land_where_the_kernel_reads_them(
    robot: RobotModel, in_contact: bool
) -> None:
    """pack_inputs (the controller's call, by name) gives the vector laid out slice by slice
    at the X_* offsets, bit for bit."""
    for _ in range(10):
        case = _case(robot, Q_HOME, in_contact, 0.5)
        case["lift_speed"] = float(RNG.uniform(0.0, 0.02))
        expected = _packed(case)
        lever = float(RNG.uniform(-0.002, 0.002))
        expected[X_LEVER_OFFSET] = lever
        x = pack_inputs(
            q=case["q"],
            f_s=case["f_s"],
            f_tool=case["f_tool"],
            f_tool_rate=case["fdot_tool"],
            normal=case["normal"],
            handle=case["f_handle"],
            W=case["W"],
            ydot_r=case["ydot_r"],
            qd_previous=case["qd_previous"],
            dt=case["dt"],
            lever_offset=lever,
            lift_speed=case["lift_speed"],
            setpoint=case["setpoint"],
            probe=case["probe"],
        )
        assert x.shape == (X_SIZE,)
        assert np.array_equal(x, expected)


@pytest.mark.parametrize("near", [Q_HOME, Q_ELBOW_SINGULAR, Q_WRIST_SINGULAR, Q_SHOULDER_SINGULAR])
def test_the_compiled_contact_pass_is_the_models(robot: RobotModel, near: np.ndarray) -> None:
    """Safety's compiled pass: J, the tool axis and C2 with the sag, as RobotModel.contact_pass."""
    from comanip.chain import Chain, contact_pass, tool_vector

    walk = Chain.from_model(robot)
    args = (walk.R, walk.p, walk.axis, walk.R_s2, walk.p_s2, tool_vector(robot, True))
    rng = np.random.default_rng(21)
    for _ in range(50):
        q = np.asarray(near) + rng.normal(0.0, 0.3, 6)
        f_s = float(rng.uniform(-20.0, 20.0))
        J, z, p = contact_pass(q, f_s, 0.0, *args)
        kin, p_ref = robot.contact_pass(q, f_s=f_s, with_sag=True)
        np.testing.assert_allclose(J, kin.J, rtol=0, atol=1e-12)
        np.testing.assert_allclose(z, kin.z_tool, rtol=0, atol=1e-14)
        np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-14)


def test_the_compiled_sensor_frames_are_the_models(robot: RobotModel) -> None:
    """sensor_io's compiled walk: both sensors' placements, as RobotModel.sensor_placements."""
    from comanip.chain import Chain, frame_on_last_joint, two_frames
    from comanip.ur5 import FRAME_S1

    walk = Chain.from_model(robot)
    R_s1, p_s1 = frame_on_last_joint(robot, FRAME_S1)
    rng = np.random.default_rng(22)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 6)
        T1, T2 = two_frames(q, walk.R, walk.p, walk.axis, R_s1, p_s1, walk.R_s2, walk.p_s2)
        ref1, ref2 = robot.sensor_placements(q)
        np.testing.assert_allclose(T1, ref1, rtol=0, atol=1e-14)
        np.testing.assert_allclose(T2, ref2, rtol=0, atol=1e-14)
