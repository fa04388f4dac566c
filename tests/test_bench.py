"""``comanip bench`` and the fast paths it measures (issue 6).

The bench test runs the real thing, short: the in-process loop, one realtime stack and one
lockstep stack as OS processes at 50 Hz, and checks that bench.json holds every field with a
sane type. It asserts nothing about timing: the figures depend on the machine and its load.

The fast paths of the model (``contact_kinematics``, the LU branch of ``damped_least_squares``)
are checked against the equation-by-equation references, which the rest of the suite tests
against the paper: equal to round-off. The controller's compiled tick has its own test
(tests/test_tick_kernel.py).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
from comanip.services.commands import bench as bench_command
from comanip.services.experiments.bench import BenchConfig, format_table, run_bench
from comanip.services.experiments.runner import nominal_params

from comanip import dls
from comanip.model import RobotModel
from comanip.tool import ToolDescription
from comanip.ur5 import Q_HOME, Q_WRIST_SINGULAR

SERVICES = ("router", "sim", "sensor_io", "safety", "controller")
RNG = np.random.default_rng(6)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def test_bench_runs_and_writes_every_field(tmp_path: Path) -> None:
    # 50 Hz, 2 s: a short, light run (four stacks start and stop; about 30 s in all).
    # A parameter file given, so the run skips the bench's own calibration (about 35 s; that
    # path is the experiments' calibrate_in_world, tested with them): the nominal loads are
    # enough for a test of the fields.
    params = tmp_path / "params.json"
    params.write_text(json.dumps(nominal_params(ToolDescription.default())))
    config = BenchConfig(
        duration_s=2.0,
        rates_hz=(50.0,),
        lockstep_rate_hz=50.0,
        local_ticks=120,
        floor_pings=50,
        params_file=params,
    )
    result = run_bench(tmp_path, config, progress=lambda _: None)
    written = json.loads((tmp_path / "bench.json").read_text())
    assert written["params_source"] == "file"
    assert written["config"]["params_file"] == str(params)
    assert written["realtime"] == json.loads(json.dumps(result["realtime"]))
    assert [(r["deployment"], r["rate_hz"]) for r in written["realtime"]] == [
        ("processes", 50.0),
        ("composed", 50.0),
    ]
    for key in ("controller_update_us", "pipeline_update_us", "sim_step_us"):
        assert set(written[key]) == {"p50", "p99"}
        assert all(_is_number(v) and v > 0.0 for v in written[key].values())
    for run in written["realtime"]:
        assert isinstance(run["ticks"], int) and run["ticks"] > 0
        assert isinstance(run["deadline_misses"], int)
        assert 0 <= run["deadline_misses"] <= run["ticks"]
        assert _is_number(run["loop_hz"]) and run["loop_hz"] > 0.0
        latency = run["state_to_command_ms"]
        assert set(latency) == {"p50", "p99", "max"}
        assert 0.0 <= latency["p50"] <= latency["p99"] <= latency["max"]
        expected = SERVICES if run["deployment"] == "processes" else ("router", "sim")
        assert set(run["cpu_us_per_tick"]) == set(expected)
    for key in ("lockstep_realtime_factor", "overhead_ratio"):
        assert set(written[key]) == {"processes", "composed"}
        assert all(_is_number(v) and v > 0.0 for v in written[key].values())
    assert written["distributed_overhead_ratio"] == written["overhead_ratio"]["processes"]
    for deployment, lockstep in written["lockstep"].items():
        assert lockstep["ticks"] > 1 and lockstep["deployment"] == deployment
    assert set(written["rss_mb"]["processes"]) == set(SERVICES)
    assert set(written["rss_mb"]["composed"]) == {"router", "sim"}
    assert all(_is_number(mb) and mb > 1.0 for mb in written["rss_mb"]["processes"].values())
    assert written["machine"]["nproc"] >= 1 and written["machine"]["cpu_model"]
    assert set(written["transport_floor"]) == {"client", "peer"}
    for floor in written["transport_floor"].values():
        assert floor["sent"] == 50 and floor["lost"] == 0  # every ping was echoed
        hop = floor["hop_ms"]
        assert 0.0 < hop["p50"] <= hop["p99"] <= hop["max"]
        assert _is_number(floor["echo_cpu_us_per_message"])
    table = format_table(written)
    labels = ("controller_update_us", "processes 50 Hz", "composed 50 Hz", "lockstep 50 Hz")
    for label in (*labels, "overhead_ratio.composed", "transport floor, peer"):
        assert label in table


def test_bench_command_rejects_bad_options(capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    bench_command.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--duration", "0"])
    args = parser.parse_args(["--local-ticks", "5"])
    assert bench_command.run(args) == 2
    assert "--local-ticks" in capsys.readouterr().err
    args = parser.parse_args(["--params", "/nonexistent/sensor_params.json"])
    assert bench_command.run(args) == 2
    assert "no such file" in capsys.readouterr().err


def test_bench_calibrates_first_unless_given_a_file() -> None:
    from comanip.services.experiments.bench import stage_count

    given = BenchConfig(params_file=Path("sensor_params.json"))
    assert stage_count(BenchConfig()) == stage_count(given) + 1  # the calibration's stage


# -- the fast paths against the references ----------------------------------------------------


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def _random_q(near: np.ndarray) -> np.ndarray:
    return np.asarray(near + RNG.uniform(-0.3, 0.3, 6))


@pytest.mark.parametrize("with_sag", [False, True])
def test_contact_kinematics_is_forward_and_contact_jacobian(
    robot: RobotModel, with_sag: bool
) -> None:
    for _ in range(20):
        q, f_s = _random_q(np.asarray(Q_HOME)), float(RNG.uniform(-20.0, 20.0))
        kin = robot.forward(q, f_s=f_s, with_sag=with_sag)
        fast = robot.contact_kinematics(tuple(q), f_s=f_s, with_sag=with_sag)
        assert fast.delta_x == kin.delta_x
        np.testing.assert_allclose(fast.R_world_S2, kin.T_world_S2[:3, :3], rtol=0, atol=1e-15)
        reference = robot.contact_jacobian(q, kin.delta_x)
        np.testing.assert_allclose(fast.J, reference, rtol=0, atol=1e-14)


@pytest.mark.parametrize("near", [Q_HOME, Q_WRIST_SINGULAR])
def test_damped_least_squares_lu_branch_matches_the_svd(
    robot: RobotModel, near: np.ndarray
) -> None:
    m, lambda_max = 1e-3, 0.05
    damped = undamped = 0
    for _ in range(30):
        q = near + RNG.uniform(-0.02, 0.02, 6)
        J = robot.contact_jacobian(q)
        ydot = RNG.normal(size=6) * 0.1
        solution = dls.damped_least_squares(J, ydot, m, lambda_max, check=False)
        lam2 = dls.damping_squared(J, m, lambda_max)
        assert solution.damping_squared == pytest.approx(lam2, rel=1e-9, abs=1e-18)
        U, s, Vt = np.linalg.svd(J)
        expected = Vt.T @ ((s / (s**2 + lam2)) * (U.T @ ydot))
        np.testing.assert_allclose(solution.qd, expected, rtol=1e-9, atol=1e-12)
        damped, undamped = damped + (lam2 > 0.0), undamped + (lam2 == 0.0)
    if near is Q_WRIST_SINGULAR:
        assert damped > 0  # the SVD branch was exercised
    else:
        assert undamped == 30  # far from singular: the LU branch every time
