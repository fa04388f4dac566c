"""``comanip bench``: loop rates and latencies of the stack with the sim, in both deployments,
against the bars of issues 6 and 13."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Final

HELP: Final = "measure latencies and loop rates of the stack (sim), write bench.json"

EXIT_FAILED: Final = 1


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip bench``."""
    parser.add_argument(
        "--out", type=Path, default=Path("runs/bench"), metavar="DIR", help="where bench.json goes"
    )
    parser.add_argument(
        "--duration",
        type=_positive,
        default=8.0,
        metavar="S",
        help="sim seconds of each realtime run (the lockstep run takes half); default 8",
    )
    parser.add_argument(
        "--rates",
        type=_positive,
        nargs="+",
        default=[125.0, 500.0, 1000.0],
        metavar="HZ",
        help="robot rates of the realtime runs (default 125 500 1000)",
    )
    parser.add_argument(
        "--deployments",
        nargs="+",
        choices=("processes", "composed"),
        default=["processes", "composed"],
        help="which deployments the stack runs are made in (default both, side by side)",
    )
    parser.add_argument(
        "--lockstep-rate",
        type=_positive,
        default=500.0,
        metavar="HZ",
        help="rate of the lockstep run and of the in-process loop (default 500)",
    )
    parser.add_argument(
        "--local-ticks",
        type=int,
        default=2000,
        metavar="N",
        help="ticks of the in-process loop (default 2000)",
    )
    parser.add_argument(
        "--listeners",
        type=int,
        default=0,
        metavar="N",
        help="extra processes subscribed to every key during the realtime runs (default 0)",
    )
    parser.add_argument(
        "--input-lag",
        type=int,
        choices=(0, 1, 2),
        default=0,
        metavar="N",
        help="realtime runs: the controller's input_lag_periods (default 0, as comanip up: "
        "each state waits for its own wrenches and safety command; 1: pipelined)",
    )
    parser.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="FILE",
        help="sensor_io's parameter file for every run (e.g. a previous bench's "
        "sensor_params.json); default: calibrate in the bench's world first (about 35 s)",
    )
    parser.add_argument(
        "--zenoh-mode",
        choices=("client", "peer"),
        default="client",
        help="services as clients of the router (default, as comanip up) or as peers",
    )


def run(args: argparse.Namespace) -> int:
    """Run the bench, print the table; exit 0 if it ran (missed bars are reported, not errors)."""
    from comanip.errors import ComanipError

    from ..experiments.bench import BenchConfig, format_table, run_bench, stage_count
    from ..progress import Progress

    if args.local_ticks < 100 or args.listeners < 0:
        print("comanip bench: --local-ticks >= 100 and --listeners >= 0", file=sys.stderr)
        return 2
    if args.params is not None and not args.params.is_file():
        print(f"comanip bench: --params {args.params}: no such file", file=sys.stderr)
        return 2
    config = BenchConfig(
        duration_s=args.duration,
        rates_hz=tuple(args.rates),
        lockstep_rate_hz=args.lockstep_rate,
        local_ticks=args.local_ticks,
        listeners=args.listeners,
        zenoh_mode=args.zenoh_mode,
        input_lag_periods=args.input_lag,
        deployments=tuple(args.deployments),
        params_file=args.params,
    )
    stages = stage_count(config)
    started: list[str] = []

    def stage(text: str) -> None:
        bar.update(len(started), text)
        started.append(text)

    try:
        with Progress("comanip bench", stages, "stages done", plain_every_s=0.0) as bar:
            result = run_bench(args.out, config, progress=stage)
            bar.update(stages)
    except (ComanipError, RuntimeError, OSError, ValueError) as exc:
        print(f"comanip bench: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(format_table(result))
    print(f"figures in {args.out / 'bench.json'}")
    return 0
