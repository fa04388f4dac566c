"""One experiment in many worlds, in parallel: ``comanip experiment NAME --worlds N``.

World k (seed ``S · 1000 + k``, :func:`comanip.services.lab.worlds.world_seed`) is the
experiment's scenario(s) in a world drawn by :func:`~comanip.services.lab.worlds.draw_world`; it
is calibrated and run as ``comanip experiment NAME --scenario FILE --out OUT/world_KK`` would
run it. By default each world runs in its own ``comanip experiment`` process
(:func:`run_world_subprocess`): a world that crashes, hangs or leaks takes no other world with
it, and each run's services take their own free ports. Up to ``jobs`` worlds run at once; the
threads of the pool only wait for their process. The processes share the study's process
group, so Ctrl-C reaches every world, and each stops its own services.

A world whose calibration is refused or whose run fails is recorded with its error, and the
study goes on. :func:`run_worlds` then writes ``OUT/robustness.json``
(:func:`comanip.services.lab.robustness.robustness_report`) and one PNG per metric.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from comanip.errors import ComanipError, ParameterError
from comanip.scenario import Scenario
from comanip.scenario_toml import save_scenario

from ..lab.json_files import METRICS_FILE, read_metrics, write_json
from ..lab.robustness import ROBUSTNESS_FILE, WorldOutcome, robustness_report
from ..lab.robustness_tables import plot_report
from ..lab.world_tolerances import WorldTolerances
from ..lab.worlds import WORLD_SEED_STRIDE, draw_world, world_seed

#: Runs one world: ``(experiment, the world's scenarios, its folder) -> its metrics``; raises
#: if the world cannot be calibrated or run. Called from worker threads.
WorldRunner = Callable[[str, Sequence[Scenario], Path], Mapping[str, Any]]

#: Longest wall time of one world's calibration and run [s]: far beyond the run's own 300 s
#: and the calibration's own limit, so only a hung process reaches it.
WORLD_TIMEOUT_S = 1200.0

#: How long a world's process may take to stop its services after SIGTERM [s].
STOP_GRACE_S = 30.0

#: The log of a world's ``comanip experiment`` process, in its folder.
WORLD_LOG = "experiment.log"


class WorldRunError(ComanipError):
    """A world's ``comanip experiment`` process ended without writing its metrics."""


def world_directory(index: int, n_worlds: int) -> str:
    """``world_KK``: the index zero-padded to the width of the largest (at least two digits)."""
    width = max(2, len(str(n_worlds - 1)))
    return f"world_{index:0{width}d}"


def _last_line(log: Path) -> str:
    lines = [
        line.strip() for line in log.read_text(encoding="utf-8", errors="replace").splitlines()
    ]
    lines = [line for line in lines if line]
    return lines[-1] if lines else ""


def run_world_subprocess(
    experiment: str,
    scenarios: Sequence[Scenario],
    out: Path,
    timeout_s: float = WORLD_TIMEOUT_S,
) -> dict[str, Any]:
    """Run one world as ``comanip experiment EXPERIMENT --scenario … --out OUT``.

    The scenarios are saved as ``OUT/scenario_<i>.toml`` (what the world was, for a rerun),
    the process's output goes to ``OUT/experiment.log``.

    Raises:
        WorldRunError: If the process wrote no ``metrics.json`` (the message is its last line,
            e.g. the refused calibration), or did not finish within ``timeout_s`` (then it was
            stopped: SIGTERM, which stops its services, and SIGKILL after a grace period).
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / METRICS_FILE).unlink(missing_ok=True)  # a stale file is not this run's result
    command = [sys.executable, "-m", "comanip.cli", "experiment", experiment, "--out", str(out)]
    for i, scenario in enumerate(scenarios):
        command += ["--scenario", str(save_scenario(scenario, out / f"scenario_{i}.toml"))]
    log = out / WORLD_LOG
    with log.open("w", encoding="utf-8") as handle:
        process = subprocess.Popen(command, stdout=handle, stderr=subprocess.STDOUT)
        try:
            code = process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            raise WorldRunError(f"did not finish within {timeout_s:.0f} s (log {log})") from None
    if (out / METRICS_FILE).is_file():
        return read_metrics(out)
    raise WorldRunError(_last_line(log) or f"exit code {code} and no {METRICS_FILE} (log {log})")


def _run_one(
    run_world: WorldRunner,
    experiment: str,
    index: int,
    seed: int,
    scenarios: tuple[Scenario, ...],
    out: Path,
    directory: str,
) -> WorldOutcome:
    start = time.monotonic()
    metrics: Mapping[str, Any] | None = None
    error: str | None = None
    try:
        metrics = run_world(experiment, scenarios, out / directory)
    except Exception as exc:  # any failure of one world is that world's result, not the study's
        error = str(exc) if isinstance(exc, WorldRunError) else f"{type(exc).__name__}: {exc}"
    return WorldOutcome(
        index=index,
        seed=seed,
        scenarios=scenarios,
        metrics=metrics,
        error=error,
        wall_time_s=time.monotonic() - start,
        directory=directory,
    )


def run_worlds(
    experiment: str,
    bases: Sequence[Scenario],
    out: Path,
    *,
    n_worlds: int,
    seed: int = 0,
    jobs: int | None = None,
    tolerances: WorldTolerances | None = None,
    run_world: WorldRunner = run_world_subprocess,
    progress: Callable[[WorldOutcome], None] | None = None,
) -> dict[str, Any]:
    """Run ``experiment`` in ``n_worlds`` drawn worlds, write ``robustness.json`` and the PNGs.

    Args:
        experiment: One of the paper's experiments.
        bases: Its scenario(s) (guiding: circle, line); every world draws them all with its
            one seed, so they share that world.
        out: The study's folder (``world_KK/`` per world, ``robustness.json``, PNGs).
        n_worlds: N, in [1, 1000].
        seed: S ≥ 0; world k has seed ``S · 1000 + k``.
        jobs: Worlds run at once; default ``os.cpu_count()``.
        tolerances: The worlds' bounds; default :class:`WorldTolerances`'s.
        run_world: Runs one world (:data:`WorldRunner`); default one process per world.
        progress: Called with each world as it finishes (from this thread).

    Returns:
        The report written to ``robustness.json``.

    Raises:
        ParameterError: If ``n_worlds``, ``seed`` or ``jobs`` is out of range or there are no
            scenarios.
    """
    if not 1 <= n_worlds <= WORLD_SEED_STRIDE:
        raise ParameterError(f"--worlds {n_worlds}: must be in [1, {WORLD_SEED_STRIDE}]")
    if seed < 0:
        raise ParameterError(f"--seed {seed}: must be ≥ 0")
    workers = (os.cpu_count() or 1) if jobs is None else jobs
    if workers < 1:
        raise ParameterError(f"--jobs {jobs}: must be ≥ 1")
    if not bases:
        raise ParameterError("no scenario to draw worlds from")
    tolerances = tolerances or WorldTolerances()
    out.mkdir(parents=True, exist_ok=True)
    outcomes: list[WorldOutcome] = []
    executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="world")
    try:
        futures: list[Future[WorldOutcome]] = []
        for index in range(n_worlds):
            world = world_seed(seed, index)
            scenarios = tuple(draw_world(base, tolerances, world) for base in bases)
            directory = world_directory(index, n_worlds)
            futures.append(
                executor.submit(
                    _run_one, run_world, experiment, index, world, scenarios, out, directory
                )
            )
        for future in as_completed(futures):
            outcome = future.result()
            outcomes.append(outcome)
            if progress is not None:
                progress(outcome)
    except BaseException:
        executor.shutdown(wait=True, cancel_futures=True)
        raise
    executor.shutdown(wait=True)
    outcomes.sort(key=lambda outcome: outcome.index)
    report = robustness_report(experiment, seed, tolerances, outcomes)
    write_json(out / ROBUSTNESS_FILE, report)
    plot_report(report, out)
    return report


def describe(outcome: WorldOutcome) -> str:
    """One progress line: the world, its seed, its wall time, and its error if it failed."""
    wall = "" if math.isnan(outcome.wall_time_s) else f" in {outcome.wall_time_s:.0f} s"
    head = f"world {outcome.index} (seed {outcome.seed}){wall}"
    return f"{head}: failed: {outcome.error}" if outcome.error else f"{head}: done"
