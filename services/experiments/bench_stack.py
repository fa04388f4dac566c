"""The bench's distributed half: the whole stack as OS processes, timed from outside.

:func:`run_stack` starts router + sim + sensor_io + safety + controller with the
:class:`~comanip.services.runtime.Launcher` (as ``comanip up`` does), subscribes with its own
Zenoh session to the robot state and the joint-velocity command, starts the sim's run and
records, for every message, the bench's receive time (``time.perf_counter()`` as the first
statement of the Zenoh callback; payloads are decoded after the run, so that decoding one
message cannot delay the time stamp of the next). Commands are matched to states by
``state_stamp``; both times are on the same (the bench's) clock.

Optionally ``listeners`` extra processes subscribe to every key of the robot and decode every
message, to measure how the loop's cost grows with the number of subscribers.

Run as ``python -m comanip.services.experiments.bench_stack --listen ENDPOINT`` it is one such
listener.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

import msgpack
import zenoh

from comanip.codec import decode, encode
from comanip.keys import Keys
from comanip.messages import JointVelocityCommand, RobotState
from comanip.scenario import Scenario
from comanip.scenario_toml import save_scenario

from ..lab.json_files import write_json
from ..runtime import Launcher, client_config
from ..runtime.launch_types import Deployment
from ..sim.control import SimRun, SimStatus
from .runner import SERVICES, nominal_params, service_settings
from .stacks import free_endpoint

DEPLOYMENTS: Final[tuple[Deployment, ...]] = ("processes", "composed")

#: Start of each run left out of the realtime statistics [s] (a quarter of a shorter run):
#: routes and the services' first ticks (Python's specialising interpreter) settle within it.
WARMUP_S = 1.0
#: Longest wait for a listener process to subscribe [s].
LISTENER_START_S = 30.0
#: A realtime run has ended when no state came for this long after most of its ticks [s]: the
#: sim's final status is published with congestion control DROP and, under overload, may be
#: lost.
SILENCE_S = 2.0


@dataclass
class _Probe:
    """Receive times and raw payloads of states and commands, and the sim's status."""

    states: list[tuple[float, bytes]] = field(default_factory=list)
    commands: list[tuple[float, bytes]] = field(default_factory=list)
    status: SimStatus | None = None
    finished: threading.Event = field(default_factory=threading.Event)

    def on_state(self, sample: zenoh.Sample) -> None:
        t = time.perf_counter()
        self.states.append((t, sample.payload.to_bytes()))

    def on_command(self, sample: zenoh.Sample) -> None:
        t = time.perf_counter()
        self.commands.append((t, sample.payload.to_bytes()))

    def on_status(self, sample: zenoh.Sample) -> None:
        self.status = decode(sample.payload.to_bytes(), SimStatus)
        if self.status.state in ("done", "failed"):
            self.finished.set()


def _wait_until_finished(
    probe: _Probe, stack: Launcher, expected_ticks: int, timeout_s: float
) -> None:
    """Until the sim reports done, or (realtime) its states stop after most of the run."""
    deadline = time.monotonic() + timeout_s
    while not probe.finished.wait(0.2):  # an event wait; 0.2 s to notice the end or a death
        if stack.done.is_set():
            raise RuntimeError(f"a service stopped during the run: {stack.failure}")
        now = time.monotonic()
        if now > deadline:
            raise RuntimeError(f"the run did not finish within {timeout_s:.0f} s")
        states = probe.states
        if len(states) > expected_ticks // 2 and time.perf_counter() - states[-1][0] > SILENCE_S:
            return


def rss_mb(pid: int) -> float | None:
    """Resident set size of process ``pid`` from ``/proc/<pid>/status`` (VmRSS), [MB]."""
    try:
        text = Path(f"/proc/{pid}/status").read_text(encoding="ascii")
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return None


def cpu_s(pid: int) -> float | None:
    """CPU time (user + system) used so far by process ``pid``, from ``/proc/<pid>/stat`` [s]."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text(encoding="ascii")
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # after "pid (comm) "
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _cpu_per_tick_us(
    before: dict[str, float | None], after: dict[str, float | None], ticks: int
) -> dict[str, float]:
    return {
        name: 1e6 * (end - start) / ticks
        for name, end in after.items()
        if end is not None and (start := before.get(name)) is not None
    }


def _first_receipts(items: Sequence[tuple[float, bytes]], stamp_of: Any) -> dict[float, float]:
    first: dict[float, float] = {}
    for t, payload in items:
        first.setdefault(stamp_of(payload), t)
    return first


def realtime_figures(probe: _Probe, period: float, warmup_s: float = WARMUP_S) -> dict[str, Any]:
    """loop_hz, ticks, deadline_misses, state_to_command_ms from one realtime run.

    A tick is a state received after the warm-up and at least 3 periods before the last state
    (its command has had time to come). Its deadline is missed if no command answers it or the
    command arrives more than one period after the state, both on the bench's clock.
    """
    states = _first_receipts(probe.states, lambda p: decode(p, RobotState).stamp)
    commands = _first_receipts(
        probe.commands, lambda p: decode(p, JointVelocityCommand).state_stamp
    )
    if len(states) < 2:
        raise RuntimeError(f"only {len(states)} robot states received")
    t_start, t_end = min(states.values()) + warmup_s, max(states.values()) - 3.0 * period
    window = sorted((t, s) for s, t in states.items() if t_start <= t <= t_end)
    if len(window) < 2:
        raise RuntimeError("the run is too short for its warm-up")
    latencies = [commands[s] - t for t, s in window if s in commands]
    misses = sum(1 for t, s in window if s not in commands or commands[s] - t > period)
    lat_ms = sorted(1e3 * x for x in latencies)

    def pct(q: float) -> float:
        return lat_ms[min(len(lat_ms) - 1, round(q * (len(lat_ms) - 1)))] if lat_ms else 0.0

    return {
        "loop_hz": (len(window) - 1) / (window[-1][0] - window[0][0]),
        "ticks": len(window),
        "deadline_misses": misses,
        "unanswered": len(window) - len(latencies),
        "state_to_command_ms": {"p50": pct(0.5), "p99": pct(0.99), "max": pct(1.0)},
    }


def lockstep_figures(probe: _Probe) -> dict[str, Any]:
    """Realtime factor (sim seconds per wall second) and wall time per tick of a lockstep run."""
    states = _first_receipts(probe.states, lambda p: decode(p, RobotState).stamp)
    if len(states) < 2:
        raise RuntimeError(f"only {len(states)} robot states received")
    (t0, s0), (t1, s1) = (
        min((t, s) for s, t in states.items()),
        max((t, s) for s, t in states.items()),
    )
    wall = t1 - t0
    return {
        "ticks": len(states),
        "sim_s": s1 - s0,
        "wall_s": wall,
        "realtime_factor": (s1 - s0) / wall,
        "wall_per_tick_us": 1e6 * wall / (len(states) - 1),
    }


def _start_listeners(count: int, endpoint: str, robot: str) -> list[subprocess.Popen[bytes]]:
    argv = [sys.executable, "-m", __name__, "--listen", endpoint, "--robot", robot]
    procs = [
        subprocess.Popen(argv, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)
        for _ in range(count)
    ]
    for proc in procs:
        assert proc.stdout is not None
        line = proc.stdout.readline()  # "ready" once subscribed; EOF if it died
        if line.strip() != b"ready":
            _stop_listeners(procs)
            raise RuntimeError(f"a listener did not start (exit code {proc.poll()})")
    return procs


def _stop_listeners(procs: Sequence[subprocess.Popen[bytes]]) -> None:
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_stack(
    scenario: Scenario,
    workdir: Path,
    mode: Literal["realtime", "lockstep"],
    duration_s: float,
    *,
    listeners: int = 0,
    zenoh_mode: Literal["client", "peer"] = "client",
    input_lag_periods: int = 0,
    deployment: Deployment = "processes",
    params: Mapping[str, Any] | None = None,
    clock_start_s: float = 0.0,
) -> dict[str, Any]:
    """Start the stack, run the sim for ``duration_s`` sim seconds and return the figures.

    sensor_io loads ``params`` (the bench's calibration; None: the nominal description's) and
    the world's clock starts at ``clock_start_s`` (where that calibration ended).

    ``deployment="composed"``: sensor_io, safety and the controller in the sim's process
    (``comanip up --composed``). Its state and command never cross a process boundary, so the
    realtime latency and misses are the loop's own (:mod:`comanip.services.composed.timing`);
    ``loop_hz`` and the CPU are measured from outside as for the processes.

    Returns:
        :func:`realtime_figures` or :func:`lockstep_figures`, plus ``rss_mb`` per process
        (read while the stack still runs) and the run's settings.
    """
    workdir.mkdir(parents=True, exist_ok=True)
    scenario_path = save_scenario(scenario, workdir / "scenario.toml")
    params_file = workdir / "sensor_params.json"
    write_json(params_file, nominal_params(scenario.tool) if params is None else dict(params))
    settings = service_settings(scenario, params_file, clock_start_s)
    settings["sim"].update({"autostart": False, "publish_truth": False})
    settings["controller"]["control"]["input_lag_periods"] = input_lag_periods
    endpoint, keys, probe = free_endpoint(), Keys(), _Probe()
    with Launcher(
        list(SERVICES),
        workdir=workdir,
        mode=mode,
        robot_rate_hz=scenario.robot_rate_hz,
        scenario_path=scenario_path,
        settings=settings,
        listen=endpoint,
        zenoh_mode=zenoh_mode,
        composed=deployment == "composed",
    ) as stack:
        extra = _start_listeners(listeners, endpoint, keys.robot)
        try:
            conf = client_config(endpoint)
            with zenoh.open(conf) as session:
                subscribers: list[Any] = [
                    session.declare_subscriber(keys.robot_state, probe.on_state),
                    session.declare_subscriber(keys.joint_velocity_cmd, probe.on_command),
                    session.declare_subscriber(keys.sim_status, probe.on_status),
                ]
                pids = stack.pids | {f"listener_{i}": p.pid for i, p in enumerate(extra)}
                cpu_before = {name: cpu_s(pid) for name, pid in pids.items()}
                session.put(keys.sim_run, encode(SimRun(stamp=0.0, seq=0, duration_s=duration_s)))
                expected = round(duration_s * scenario.robot_rate_hz)
                _wait_until_finished(probe, stack, expected, timeout_s=10.0 * duration_s + 60.0)
                cpu_after = {name: cpu_s(pid) for name, pid in pids.items()}
                rss = {name: rss_mb(pid) for name, pid in stack.pids.items()}
                rss.update({f"listener_{i}": rss_mb(p.pid) for i, p in enumerate(extra)})
                for subscriber in subscribers:
                    subscriber.undeclare()
        finally:
            _stop_listeners(extra)
    if probe.status is not None and probe.status.state == "failed":
        raise RuntimeError(f"the sim's run failed: {probe.status.detail} (logs in {workdir})")
    period = 1.0 / scenario.robot_rate_hz
    if mode == "realtime":
        figures = realtime_figures(probe, period, min(WARMUP_S, 0.25 * duration_s))
        if deployment == "composed":
            timing = workdir / "composed_timing.json"
            if not timing.is_file():
                raise RuntimeError(f"the composed loop wrote no {timing} (logs in {workdir})")
            figures = {"loop_hz": figures["loop_hz"], **json.loads(timing.read_text())}
    else:
        figures = lockstep_figures(probe)
    sim_ticks = (
        probe.status.ticks if probe.finished.is_set() and probe.status else len(probe.states)
    )
    return {
        **figures,
        "deployment": deployment,
        "cpu_us_per_tick": _cpu_per_tick_us(cpu_before, cpu_after, max(sim_ticks, 1)),
        "rate_hz": scenario.robot_rate_hz,
        "mode": mode,
        "listeners": listeners,
        "zenoh_mode": zenoh_mode,
        "input_lag_periods": input_lag_periods,
        "rss_mb": rss,
    }


def _listen(endpoint: str, robot: str) -> None:
    """A passive subscriber to every key of ``robot``: decodes each message, until SIGTERM."""
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    count = [0]

    def on_sample(sample: zenoh.Sample) -> None:
        msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        count[0] += 1

    conf = client_config(endpoint)
    with zenoh.open(conf) as session:
        subscriber: Any = session.declare_subscriber(f"{Keys(robot).prefix}/**", on_sample)
        os.write(sys.stdout.fileno(), b"ready\n")
        stop.wait()
        subscriber.undeclare()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="a passive bench listener")
    parser.add_argument("--listen", required=True, metavar="ENDPOINT")
    parser.add_argument("--robot", default="ur5")
    cli = parser.parse_args()
    _listen(cli.listen, cli.robot)
