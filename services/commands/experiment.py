"""``comanip experiment NAME``: one of the paper's four experiments through the whole stack."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    from comanip.scenario import Scenario

    from ..lab.robustness import WorldOutcome
    from ..lab.world_tolerances import WorldTolerances

HELP: Final = "run one of the paper's experiments (§6) through the stack and write its report"

NAMES: Final = ("compensation", "contact", "guiding", "multi")

EXIT_FAILED: Final = 1
EXIT_USAGE: Final = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip experiment``."""
    parser.add_argument("name", choices=NAMES, help="which experiment of §6")
    parser.add_argument(
        "--scenario",
        type=Path,
        action="append",
        default=None,
        metavar="FILE",
        help="scenario TOML (default: the experiment's own); guiding takes two, circle then line",
    )
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="report folder (default: runs/NAME)"
    )
    parser.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="FILE",
        help="a lab's parameter file (comanip calibrate's): runs use it instead of calibrating "
        "in the world first; compensation validates it instead of identifying",
    )
    parser.add_argument(
        "--composed",
        action="store_true",
        help="run the stack in the composed deployment (sensor_io, safety and the controller "
        "inside the sim's process; docs/deployment.md); lockstep gives the same figures",
    )
    parser.add_argument(
        "--worlds",
        type=int,
        default=None,
        metavar="N",
        help="robustness: run the experiment in N worlds drawn within a lab's tolerances "
        "(docs/scenarios.md), in parallel; writes OUT/robustness.json and a PNG per metric, "
        "exit 0 if the issue's judgement holds",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="S",
        help="with --worlds: world k has the seed S*1000+k (default 0)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="J",
        help="with --worlds: worlds run at once (default: the number of CPUs)",
    )
    parser.add_argument(
        "--tolerances",
        type=Path,
        default=None,
        metavar="FILE",
        help="with --worlds: a TOML of the tolerances (comanip.services.lab.worlds."
        "WorldTolerances; default: a lab's)",
    )
    parser.add_argument(
        "--print-scenario",
        action="store_true",
        help="print the default scenario(s) as TOML and exit",
    )


def run(args: argparse.Namespace) -> int:
    """Run the experiment, print our figures beside the paper's, exit 0 if every bar holds."""
    from comanip.errors import ComanipError
    from comanip.scenario_toml import dump_scenario, load_scenario

    from ..experiments.paper import run_experiment
    from ..lab.report import check_bars, format_table
    from ..lab.scenario_io import default_scenarios
    from ..progress import StagedProgress
    from ..runtime.launch_types import Deployment

    if args.print_scenario:
        scenarios = default_scenarios(args.name)
        print("\n# ---- next run ----\n".join(dump_scenario(s) for s in scenarios), end="")
        return 0
    try:
        if args.scenario:
            scenarios = [load_scenario(path) for path in args.scenario]
        else:
            scenarios = default_scenarios(args.name)
    except (OSError, ComanipError) as exc:
        print(f"comanip experiment: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if getattr(args, "worlds", None) is not None:
        return run_worlds(args, scenarios)
    alone = [
        option
        for option in ("seed", "jobs", "tolerances")
        if getattr(args, option, None) is not None
    ]
    if alone:
        print(f"comanip experiment: --{alone[0]} needs --worlds N", file=sys.stderr)
        return EXIT_USAGE
    out: Path = args.out or Path("runs") / args.name
    try:
        with StagedProgress(f"comanip experiment {args.name}") as progress:
            params = getattr(args, "params", None)
            deployment: Deployment = "composed" if getattr(args, "composed", False) else "processes"
            metrics = run_experiment(args.name, scenarios, out, params, progress, deployment)
    except ComanipError as exc:
        print(f"comanip experiment {args.name}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(format_table(args.name, metrics))
    print(f"wall time {metrics['wall_time_s']:.1f} s; report in {out}/ (metrics.json, PNG, CSV)")
    bars = check_bars(args.name, metrics)
    (out / "bars.json").write_text(
        json.dumps([b._asdict() for b in bars], indent=2, default=str), encoding="utf-8"
    )
    return 0 if all(b.passed for b in bars) else EXIT_FAILED


def _tolerances(path: Path | None) -> WorldTolerances:
    """The tolerances of ``--tolerances FILE``, or the defaults."""
    import tomllib

    from pydantic import ValidationError

    from comanip.errors import ParameterError

    from ..lab.world_tolerances import WorldTolerances

    if path is None:
        return WorldTolerances()
    try:
        return WorldTolerances.model_validate(tomllib.loads(path.read_text(encoding="utf-8")))
    except (tomllib.TOMLDecodeError, ValidationError) as exc:
        raise ParameterError(f"--tolerances {path}: {exc}") from exc


def run_worlds(args: argparse.Namespace, scenarios: list[Scenario]) -> int:
    """``--worlds N``: the experiment in N drawn worlds; print the table, exit 0 if the issue's
    judgement holds (``comanip.services.lab.robustness.JUDGEMENTS``)."""
    import time

    from comanip.errors import ComanipError

    from ..experiments.robustness import describe
    from ..experiments.robustness import run_worlds as run_study
    from ..lab.robustness import ROBUSTNESS_FILE
    from ..lab.robustness_tables import format_robustness_table
    from ..progress import Progress

    if getattr(args, "params", None) is not None:
        print(
            "comanip experiment: --params and --worlds exclude each other: each world "
            "calibrates in itself",
            file=sys.stderr,
        )
        return EXIT_USAGE
    out: Path = args.out or Path("runs") / f"{args.name}-worlds"
    start = time.monotonic()
    bar = Progress(f"comanip experiment {args.name} --worlds", args.worlds, "worlds")
    finished: list[WorldOutcome] = []

    def world_done(outcome: WorldOutcome) -> None:
        finished.append(outcome)
        bar.line(describe(outcome))
        bar.update(len(finished))

    try:
        tolerances = _tolerances(args.tolerances)
        with bar:
            if bar.tty:  # the empty bar at once; plain lines come as worlds finish
                bar.update(0)
            report = run_study(
                args.name,
                scenarios,
                out,
                n_worlds=args.worlds,
                seed=args.seed or 0,
                jobs=args.jobs,
                tolerances=tolerances,
                progress=world_done,
            )
    except (OSError, ComanipError) as exc:
        print(f"comanip experiment {args.name} --worlds: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(format_robustness_table(report), end="")
    print(f"wall time {time.monotonic() - start:.1f} s; report in {out / ROBUSTNESS_FILE}")
    return 0 if report["passed"] else EXIT_FAILED
