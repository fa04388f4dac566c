"""``comanip experiment NAME``: one of the paper's four experiments through the whole stack."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Final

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
        "--print-scenario",
        action="store_true",
        help="print the default scenario(s) as TOML and exit",
    )


def run(args: argparse.Namespace) -> int:
    """Run the experiment, print our figures beside the paper's, exit 0 if every bar holds."""
    from comanip.errors import ComanipError
    from comanip.experiments.report import check_bars, format_table
    from comanip.experiments.scenario_io import default_scenarios, dump_scenario, load_scenario

    from ..experiments.paper import run_experiment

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
    out: Path = args.out or Path("runs") / args.name
    try:
        metrics = run_experiment(args.name, scenarios, out, getattr(args, "params", None))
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
