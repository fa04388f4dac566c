"""``comanip bench``: what one tick costs, in one process and across the five processes.

One call of :func:`run_bench` measures, in this order:

1. in process (:mod:`.bench_local`), at ``lockstep_rate_hz``: the monolithic loop, sim +
   codec + sensor_io + safety + controller, for ``local_ticks`` ticks; from it
   ``pipeline_update_us`` (the three services and the codec, per tick) and, by replaying the
   controller's inputs, ``controller_update_us`` (the controller's tick: Eq. 34 + DLS);
2. for each deployment of ``deployments`` (``processes``: every service its own OS process;
   ``composed``: sensor_io, safety and the controller in the sim's process) and each rate of
   ``rates_hz``, the whole stack in realtime mode (:mod:`.bench_stack`): the list
   ``realtime`` of ``{deployment, rate_hz, loop_hz, ticks, deadline_misses,
   state_to_command_ms, cpu_us_per_tick, rss_mb, …}``;
3. each deployment's stack in lockstep at ``lockstep_rate_hz``: ``lockstep_realtime_factor``
   ``{processes, composed}``;
4. ``overhead_ratio`` ``{processes, composed}``: the deployment's lockstep wall time per tick
   over the monolithic loop's (sim step + pipeline, mean per tick), both measured in this
   run (``distributed_overhead_ratio`` is the processes' one, as before);
5. ``transport_floor`` (:mod:`.bench_transport`), in client and in peer mode: one Zenoh hop
   between two Python processes doing nothing else, and the CPU a process spends to receive
   one message and publish one: the lower bounds of the stack's latency and CPU a tick.

All figures go to ``<out>/bench.json``; :func:`format_table` prints them against the bars
of issues 6 and 13. See docs/performance.md for what the figures mean and how they were obtained.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np

from ..lab.json_files import write_json
from ..runtime.launch_types import Deployment
from .bench_local import (
    WARMUP_TICKS,
    bench_scenario,
    controller_update_times,
    monolithic_loop,
    percentiles_us,
)
from .bench_stack import DEPLOYMENTS, run_stack
from .bench_transport import transport_floor


@dataclass(frozen=True)
class BenchConfig:
    """What one bench run measures.

    Attributes:
        duration_s: Sim time of each realtime run [s] (the lockstep run: half of it).
        rates_hz: Robot rates of the realtime runs [Hz].
        lockstep_rate_hz: Rate of the lockstep run and of the in-process loop [Hz].
        local_ticks: Ticks of the in-process loop.
        listeners: Extra subscriber processes during the realtime runs (0: the bench only).
        zenoh_mode: ``client`` (every message through the router, the default of
            ``comanip up``) or ``peer``.
        floor_pings: Pings of each transport-floor measurement (at ``lockstep_rate_hz``).
        input_lag_periods: The controller's ``input_lag_periods`` in the realtime runs (the
            lockstep run answers each state with its own inputs).
        deployments: Which deployments the stack runs are made in (both by default).
        params_file: sensor_io's parameter file for every run (a previous bench's
            ``sensor_params.json``, a lab's file); None: calibrate in the bench's world first,
            with experiment 1's poses (about 35 s), as every judged run does.
    """

    duration_s: float = 8.0
    rates_hz: tuple[float, ...] = (125.0, 500.0, 1000.0)
    lockstep_rate_hz: float = 500.0
    local_ticks: int = 2000
    listeners: int = 0
    zenoh_mode: Literal["client", "peer"] = "client"
    floor_pings: int = 1000
    input_lag_periods: int = 0
    deployments: tuple[Deployment, ...] = DEPLOYMENTS
    params_file: Path | None = None


def machine() -> dict[str, Any]:
    """The machine the figures come from: CPU count, model (``/proc/cpuinfo``), load."""
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {
        "nproc": os.cpu_count(),
        "cpu_model": model,
        "python": platform.python_version(),
        "load_average_1_5_15": list(load),
    }


TRANSPORT_MODES: Final = ("client", "peer")
"""The Zenoh modes whose transport floor is measured."""


def stage_count(config: BenchConfig) -> int:
    """How many times :func:`run_bench` calls its ``progress``: one a stage."""
    runs = len(config.deployments) * (len(config.rates_hz) + 1)
    calibration = 1 if config.params_file is None else 0
    return calibration + 1 + runs + len(TRANSPORT_MODES)


def run_bench(
    out: Path, config: BenchConfig, progress: Callable[[str], None] = print
) -> dict[str, Any]:
    """Measure everything of the module docstring; write ``out/bench.json``; return it.
    ``progress`` is told what each stage measures as it begins (:func:`stage_count`)."""
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    result: dict[str, Any] = {"machine": machine(), "config": config.__dict__ | {}}
    result["config"]["params_file"] = (
        None if config.params_file is None else str(config.params_file)
    )
    rate = config.lockstep_rate_hz
    params, clock_start = _parameters(out, config, rate, progress)
    result["params_source"] = "identified" if config.params_file is None else "file"

    progress(f"in process: {config.local_ticks} ticks at {rate:g} Hz")
    local_duration = (config.local_ticks + 1) / rate
    times, controller_config = monolithic_loop(
        bench_scenario(rate, local_duration), config.local_ticks, params, clock_start
    )
    replay = controller_update_times(times.ticks, controller_config)
    result["controller_update_us"] = percentiles_us(replay)
    result["pipeline_update_us"] = percentiles_us(times.pipeline)
    result["sim_step_us"] = percentiles_us(times.sim_step)
    monolithic_s = float(np.mean(np.add(times.pipeline, times.sim_step)[WARMUP_TICKS:]))
    result["monolithic_wall_per_tick_us"] = 1e6 * monolithic_s

    result["realtime"] = []
    for deployment in config.deployments:
        for hz in config.rates_hz:
            progress(f"{deployment}, realtime {hz:g} Hz, {config.duration_s:g} s")
            run = run_stack(
                bench_scenario(hz, config.duration_s),
                out / f"{deployment}_realtime_{hz:g}hz",
                "realtime",
                config.duration_s,
                listeners=config.listeners,
                zenoh_mode=config.zenoh_mode,
                input_lag_periods=config.input_lag_periods,
                deployment=deployment,
                params=params,
                clock_start_s=clock_start,
            )
            result["realtime"].append(run)

    lockstep_s = config.duration_s / 2.0
    result["lockstep"] = {}
    for deployment in config.deployments:
        progress(f"{deployment}, lockstep {rate:g} Hz, {lockstep_s:g} s of sim time")
        result["lockstep"][deployment] = run_stack(
            bench_scenario(rate, lockstep_s),
            out / f"{deployment}_lockstep_{rate:g}hz",
            "lockstep",
            lockstep_s,
            zenoh_mode=config.zenoh_mode,
            deployment=deployment,
            params=params,
            clock_start_s=clock_start,
        )
    lockstep = result["lockstep"]
    result["lockstep_realtime_factor"] = {d: r["realtime_factor"] for d, r in lockstep.items()}
    result["overhead_ratio"] = {
        d: r["wall_per_tick_us"] / (1e6 * monolithic_s) for d, r in lockstep.items()
    }
    if "processes" in result["overhead_ratio"]:
        result["distributed_overhead_ratio"] = result["overhead_ratio"]["processes"]
    result["rss_mb"] = {
        d: _largest_rss([lockstep[d], *(r for r in result["realtime"] if r["deployment"] == d)])
        for d in lockstep
    }
    result["transport_floor"] = {}
    for zenoh_mode in TRANSPORT_MODES:
        progress(f"transport floor, {zenoh_mode} mode, {config.floor_pings} pings")
        result["transport_floor"][zenoh_mode] = transport_floor(
            out / f"transport_{zenoh_mode}", zenoh_mode, rate, config.floor_pings
        )
    result["bench_wall_s"] = time.monotonic() - started
    write_json(out / "bench.json", result)
    return result


def _parameters(
    out: Path, config: BenchConfig, rate_hz: float, progress: Callable[[str], None]
) -> tuple[dict[str, Any], float]:
    """sensor_io's parameters for every run and the world's clock where they were taken.

    Calibrated in the bench's own world (the cone plan of experiment 1, the sim clock running
    on into the runs) unless a file is given. With the nominal description alone the
    compensation is off by the world's tolerances, more than the contact threshold: the loop
    then reads contact in free space from its first tick, and the bench times a run that is
    not experiment 4.
    """
    if config.params_file is not None:
        document = json.loads(config.params_file.read_text(encoding="utf-8"))
        if not isinstance(document, dict):
            raise ValueError(f"{config.params_file}: not a parameter file (a JSON object)")
        return document, 0.0
    from .calibration import calibrate_in_world

    progress("calibration in the bench's world, experiment 1's poses")
    calibrated = calibrate_in_world(bench_scenario(rate_hz, 1.0), out / "calibration")
    write_json(out / "sensor_params.json", calibrated.document)
    return calibrated.document, calibrated.clock_end_s


def _largest_rss(runs: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Per process, the largest resident size seen in any run [MB]."""
    largest: dict[str, float] = {}
    for run in runs:
        for name, mb in run["rss_mb"].items():
            if mb is not None:
                largest[name] = max(largest.get(name, 0.0), mb)
    return largest


def realtime_run(result: dict[str, Any], deployment: str, rate_hz: float) -> dict[str, Any] | None:
    """The realtime run of ``deployment`` at ``rate_hz`` in ``result``, or None."""
    for run in result["realtime"]:
        if run["deployment"] == deployment and run["rate_hz"] == rate_hz:
            return dict(run)
    return None


#: The bars of issues 6 and 13: (label, figure, how it is judged, met).
def _targets(result: dict[str, Any]) -> list[tuple[str, float, str, bool]]:
    rows: list[tuple[str, float, str, bool]] = []
    c = result["controller_update_us"]["p50"]
    rows.append(("controller_update_us.p50", c, "<= 50", c <= 50.0))
    p = result["pipeline_update_us"]["p50"]
    rows.append(("pipeline_update_us.p50", p, "<= 150", p <= 150.0))
    bars = (("composed", 1000.0, 1e-3, 1.0), ("processes", 500.0, 1e-2, 2.0))
    for deployment, hz, share_bar, p99_bar in bars:
        run = realtime_run(result, deployment, hz)
        if run is None:
            continue
        share = run["deadline_misses"] / max(run["ticks"], 1)
        label = f"{deployment} {hz:g} Hz"
        rows.append((f"{label} misses / ticks", share, f"<= {share_bar:g}", share <= share_bar))
        p99 = run["state_to_command_ms"]["p99"]
        ok = p99 is not None and p99 <= p99_bar
        rows.append((f"{label} s→c p99 ms", p99 or math.nan, f"<= {p99_bar:g}", ok))
    run = realtime_run(result, "processes", 125.0)
    if run is not None:
        misses = run["deadline_misses"]
        rows.append(("processes 125 Hz misses", misses, "== 0", misses == 0))
    factor = result["lockstep_realtime_factor"].get("composed")
    if factor is not None:
        rows.append(("composed lockstep_realtime_factor", factor, ">= 5", factor >= 5.0))
    ratio = result["overhead_ratio"].get("composed")
    if ratio is not None:
        rows.append(("overhead_ratio.composed", ratio, "<= 1.3", ratio <= 1.3))
    return rows


def _ms(value: float | None) -> str:
    return f"{value:8.3f}" if value is not None else f"{'-':>8s}"


def format_table(result: dict[str, Any]) -> str:
    """The figures as a plain-text table, the issues' bars last."""
    lines = [
        f"machine: {result['machine']['nproc']} x {result['machine']['cpu_model']}, "
        f"load {result['machine']['load_average_1_5_15'][0]:.2f}",
        "",
        f"{'in process':34s} {'p50':>10s} {'p99':>10s}",
    ]
    for key in ("controller_update_us", "pipeline_update_us", "sim_step_us"):
        lines.append(f"{key:34s} {result[key]['p50']:10.1f} {result[key]['p99']:10.1f}")
    lines += [
        "",
        f"{'realtime':20s} {'loop_hz':>9s} {'ticks':>7s} {'misses':>7s} "
        f"{'s→c p50 ms':>11s} {'p99':>8s} {'max':>8s} {'CPU us/tick':>12s}",
    ]
    for run in result["realtime"]:
        lat = run["state_to_command_ms"]
        cpu = sum(run["cpu_us_per_tick"].values())
        name = f"{run['deployment']} {run['rate_hz']:g} Hz"
        lines.append(
            f"{name:20s} {run['loop_hz']:9.1f} "
            f"{run['ticks']:7d} {run['deadline_misses']:7d} {_ms(lat['p50']):>11s} "
            f"{_ms(lat['p99'])} {_ms(lat['max'])} {cpu:12.0f}"
        )
    lines.append("")
    for deployment, lock in result["lockstep"].items():
        lines.append(
            f"lockstep {lock['rate_hz']:g} Hz, {deployment}: {lock['ticks']} ticks, "
            f"{lock['wall_per_tick_us']:.0f} us/tick, realtime factor "
            f"{lock['realtime_factor']:.2f}, overhead ratio "
            f"{result['overhead_ratio'][deployment]:.2f}"
        )
    lines.append(f"monolithic {result['monolithic_wall_per_tick_us']:.0f} us/tick")
    for deployment, rss in result["rss_mb"].items():
        lines.append(f"rss_mb {deployment}: " + ", ".join(f"{k} {v:.0f}" for k, v in rss.items()))
    lines.append("")
    for zenoh_mode, floor in result["transport_floor"].items():
        hop, cpu = floor["hop_ms"], floor["echo_cpu_us_per_message"]
        lines.append(
            f"transport floor, {zenoh_mode:6s}: one hop p50 {hop['p50']:.3f} ms, "
            f"p99 {hop['p99']:.3f} ms; receive + publish "
            + ("n/a" if cpu is None else f"{cpu:.0f} us of CPU")
        )
    lines += [
        "",
        f"{'bar (issues 6, 13)':38s} {'figure':>10s} {'target':>9s}",
    ]
    for label, value, target, ok in _targets(result):
        lines.append(f"{label:38s} {value:10.4g} {target:>9s}  {'met' if ok else 'MISSED'}")
    lines.append(f"\nbench took {result['bench_wall_s']:.0f} s")
    return "\n".join(lines)
