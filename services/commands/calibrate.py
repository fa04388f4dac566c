"""``comanip calibrate``: identify both sensors' parameters and write the file sensor_io loads."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    import numpy as np

    from comanip.calibration import SensorFit
    from comanip.keys import Keys
    from comanip.scenario import Scenario

    from ..experiments.calibration import Calibration

HELP: Final = "move the arm through poses, identify the sensors' load and offsets, write them"

EXIT_REFUSED: Final = 1
"""The plan, the stack or the fit was refused, or the run failed: nothing written."""

EXIT_USAGE: Final = 2
"""Bad options or files, or the output exists without --force."""

DEFAULT_OUT: Final = Path("config/params.json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip calibrate``."""
    parser.add_argument(
        "--scenario",
        type=Path,
        default=None,
        metavar="FILE",
        help="scenario TOML: the sim's world, the tool description and the sensors' noise "
        "(default: experiment 1's)",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, metavar="PARAMS.json", help="parameter file"
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out")
    parser.add_argument("--poses", type=int, default=8, metavar="N", help="poses on the cone")
    parser.add_argument(
        "--max-tilt", type=float, default=45.0, metavar="DEG", help="tilt of the cone [deg]"
    )
    parser.add_argument(
        "--poses-file",
        type=Path,
        default=None,
        metavar="FILE",
        help='JSON {"q": [[6 joint angles, rad], ...]} instead of the cone',
    )
    parser.add_argument(
        "--handle",
        choices=("offsets", "full"),
        default=None,
        help="handle sensor: full, also G and r (default), or offsets only, its load from the "
        "tool description",
    )
    parser.add_argument(
        "--config", type=Path, default=None, metavar="FILE", help="calibration settings TOML/JSON"
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--sim", action="store_true", help="start router + sim in lockstep here (default)"
    )
    where.add_argument(
        "--connect",
        default=None,
        metavar="ENDPOINT",
        help="join a running stack (ur_bridge or a realtime sim) at this router endpoint",
    )
    parser.add_argument("--robot", default="ur5", metavar="NAME", help="robot name of the keys")
    parser.add_argument("--workdir", type=Path, default=None, metavar="DIR", help="sim logs")
    parser.add_argument("--timeout", type=float, default=600.0, metavar="S", help="longest run [s]")


def _load_poses(path: Path) -> np.ndarray:
    import numpy as np

    data = json.loads(path.read_text(encoding="utf-8"))
    q = np.asarray(data["q"] if isinstance(data, dict) else data, dtype=float)
    if q.ndim != 2 or q.shape[1] != 6 or not np.all(np.isfinite(q)):
        raise ValueError(f"{path}: expected a list of joint vectors of 6 angles [rad]")
    return q


def _vector(v: np.ndarray, digits: int = 4) -> str:
    return "(" + ", ".join(f"{x:+.{digits}f}" for x in v) + ")"


def print_fit(fit: SensorFit) -> None:
    """The identified figures of one sensor and its residuals, as the command prints them."""
    p, r = fit.params, fit.residuals
    method = "G, r, f0, tau0" if fit.method == "full" else "offsets; G, r from the description"
    print(f"{fit.sensor} sensor ({method}), {r.n_poses} readings:")
    std_G = f" ± {r.std_G:.2g}" if fit.method == "full" else ""
    print(f"  G = {p.G:.4f}{std_G} N   r = {_vector(p.r)} m")
    print(f"  f0 = {_vector(p.f0)} N   tau0 = {_vector(p.tau0, 5)} N·m")
    rms = fit.rms
    print(
        "  residual RMS  fx fy fz = "
        + " ".join(f"{v:.4f}" for v in rms[:3])
        + " N   tx ty tz = "
        + " ".join(f"{v:.5f}" for v in rms[3:])
        + f" N·m   (≤ {max(fit.residual_ratios):.2f} σ of the declared noise)"
    )
    if fit.method == "full":
        print(f"  condition numbers {r.condition_force:.2f} (force), {r.condition_torque:.2f}")


def print_truth(calibration: Calibration, scenario: Scenario) -> None:
    """The tool's identified G and r against the sim's truth (a simulated run only)."""
    import numpy as np

    from comanip.scenario import true_tool

    from ..sim.sensors import true_tool_params

    tool = calibration.fits["tool"].params
    world_tool = true_tool(scenario.tool, scenario.rig)
    true = true_tool_params(world_tool, scenario.tool_sensor, calibration.mean_stamp["tool"])
    print(
        f"sim truth: G error {100 * (tool.G - true.G) / true.G:+.3f} %, r error "
        f"{1000 * float(np.linalg.norm(tool.r - true.r)):.3f} mm"
    )


def run(args: argparse.Namespace) -> int:
    """Plan, check, move, fit, write; the exit code says which step refused."""
    import numpy as np

    from comanip.calibration import CalibrationRejectedError
    from comanip.errors import ComanipError, NotIdentifiableError
    from comanip.keys import Keys
    from comanip.model import RobotModel
    from comanip.pose_plan import check_plan
    from comanip.scenario_toml import load_scenario

    from ..experiments.calibration import (
        calibrate,
        cone_plan,
        report_document,
        write_atomically,
    )
    from ..experiments.calibration_config import effective_scenario, load_config
    from ..experiments.pose_driver import PlanRefusedError
    from ..lab.scenario_io import default_scenario
    from ..progress import StagedProgress

    out: Path = args.out
    if out.exists() and not args.force:
        print(f"comanip calibrate: {out} exists; pass --force to replace it", file=sys.stderr)
        return EXIT_USAGE
    try:
        scenario = (
            load_scenario(args.scenario) if args.scenario else default_scenario("compensation")
        )
        config = load_config(args.config)
        scenario = effective_scenario(scenario, config)
        if args.handle:
            config = config.model_copy(update={"handle_method": args.handle})
        fixed = _load_poses(args.poses_file) if args.poses_file else None
        if fixed is None and not (args.poses >= 3 and 0.0 < args.max_tilt <= 90.0):
            raise ValueError("--poses must be >= 3 and --max-tilt in (0, 90] degrees")
    except (OSError, ValueError, KeyError, ComanipError) as exc:
        print(f"comanip calibrate: {exc}", file=sys.stderr)
        return EXIT_USAGE

    plan, labels = cone_plan(args.poses, args.max_tilt, fixed)
    count = len(labels) - 1
    where = f"connected to {args.connect} (realtime)" if args.connect else "sim (lockstep)"
    print(f"comanip calibrate: {count} poses and back, {where}")
    if args.connect is None:  # the start is known: refuse before anything is started
        q0 = np.asarray(scenario.q0, dtype=float)
        problems = check_plan(
            RobotModel.from_urdf(scenario.tool), q0, plan(q0), config.workspace, labels
        )
        if problems:
            print(str(PlanRefusedError(problems, None)), file=sys.stderr)
            return EXIT_REFUSED
    workdir: Path = args.workdir or Path(tempfile.gettempdir())
    if args.connect is None and args.workdir is None:  # the sim's settings and logs
        workdir = Path(tempfile.mkdtemp(prefix="comanip-calibrate-"))
    try:
        with StagedProgress("comanip calibrate") as progress:
            calibration = calibrate(
                scenario,
                plan,
                config,
                connect=args.connect,
                keys=Keys(args.robot),
                workdir=workdir,
                timeout_s=args.timeout,
                labels=labels,
                progress=progress,
            )
    except (NotIdentifiableError, CalibrationRejectedError) as exc:
        print(f"comanip calibrate: fit refused, nothing written:\n  {exc}", file=sys.stderr)
        _remove_temporary(args, workdir)  # the run went well: its logs say nothing more
        return EXIT_REFUSED
    except ComanipError as exc:
        logs = f"; the sim's logs: {workdir}" if args.connect is None else ""
        print(f"comanip calibrate: {exc}\n(nothing written{logs})", file=sys.stderr)
        return EXIT_REFUSED
    for fit in calibration.fits.values():
        print_fit(fit)
    if args.connect is None:
        print_truth(calibration, scenario)
    document = {name: fit.params.to_dict() for name, fit in calibration.fits.items()}
    report = out.with_name(out.stem + ".report.json")
    try:
        write_atomically(out, document, args.force)
    except FileExistsError:
        print(f"comanip calibrate: {out} appeared meanwhile; not replaced", file=sys.stderr)
        return EXIT_USAGE
    write_atomically(report, report_document(calibration, config), True)
    print(f"wrote {out} (report {report}); wall time {calibration.wall_s:.1f} s")
    print(_next_step(out, args.connect, Keys(args.robot)))
    _remove_temporary(args, workdir)
    return 0


def _next_step(out: Path, connect: str | None, keys: Keys) -> str:
    """What loads the file: the running stack's sensor_io, if it waits for this very file."""
    given = f"`comanip up --params {out}` (or sensor_io's params_file) loads it at start"
    if connect is None:
        return given
    waits_for = _sensor_io_params_file(connect, keys)
    if waits_for is None:
        return f"no sensor_io answered at {connect}: {given}"
    if waits_for and Path(waits_for).resolve() == out.resolve():
        return "sensor_io waits for this file: `comanip reset` loads it and arms the stack"
    return (
        f"sensor_io's params_file is {waits_for or 'unset'}, not this file: a reset will not "
        f"load it; {given}"
    )


def _sensor_io_params_file(endpoint: str, keys: Keys) -> str | None:
    """The running sensor_io's params_file ("" if unset), or None if none answers."""
    import msgpack
    import zenoh

    from ..runtime import client_config

    conf = client_config(endpoint)
    try:
        with zenoh.open(conf) as session:
            for reply in session.get(keys.config("sensor_io"), timeout=2.0):
                if reply.ok is not None:
                    settings = msgpack.unpackb(reply.ok.payload.to_bytes())
                    return str(settings.get("params_file") or "")
    except zenoh.ZError:
        return None
    return None


def _remove_temporary(args: argparse.Namespace, workdir: Path) -> None:
    if args.connect is None and args.workdir is None:
        shutil.rmtree(workdir, ignore_errors=True)
