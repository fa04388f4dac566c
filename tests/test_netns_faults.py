"""Three lab PCs as network namespaces; the link between them fails in each way in turn.

* host ``robot``: the router, the sim, sensor_io;
* host ``ctrl``: safety and the controller, whose Zenoh sessions reach the router only through
  a :class:`~netns_support.FaultLink` (a TCP relay of the test's own, in this namespace);
* host ``op``: the operator's ``comanip status``, through a clean relay.

Realtime at 125 Hz, experiment 4's scenario (the operator drags the tool on the inclined
plane). For each fault — latency of 50 ms, TCP-level loss of 1 % and 20 % (netns_support: each
loss costs a retransmission timeout), a stall, the ctrl host's link taken down (``ip link set …
down``); each lasting until the arm has been at rest for ``HOLD_S`` — the test checks:

* the arm is at rest within 3 periods plus the deceleration (``fault_support.rest_bound``),
  counted in the sim's time from the last state before the fault first held a byte up;
* it stays at rest while the fault lasts and after it heals, until a reset: ``command_lost``
  is latched by the sim (commands that stopped, or that answer states older than 3 periods:
  a late command is never applied, whenever it arrives);
* ``comanip status``, run on the op host, says so (exit code 1, the sim's ``command_lost``);
* after the reset the arm moves again.

Skipped, with the reason, where namespaces cannot be made (not root, no ``ip``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest
import zenoh
from comanip.services.commands.reset import send_reset
from comanip.services.runtime import (
    AliveWatcher,
    Launcher,
    ServiceSpec,
    ZenohSettings,
    make_config,
)
from fault_support import (
    REST_QD,
    States,
    at_rest,
    reset_until_moving,
    rest_bound,
    write_stack_files,
)
from netns_support import FaultLink, Host, lab_hosts, netns_unavailable, set_link

from comanip.keys import Keys

UNAVAILABLE = netns_unavailable()
pytestmark = pytest.mark.skipif(UNAVAILABLE is not None, reason=f"netns: {UNAVAILABLE}")

ROBOT = "lab"
PORT = 7447
LINK_PORT = 17447  # the relays' port, on this side of each host's link
ON_ROBOT_HOST = ("sim", "sensor_io")
ON_CTRL_HOST = ("safety", "controller")
HOLD_S = 0.5  # [s, sim time]: at rest while the fault lasts, and again after it heals


class Lab:
    """The running lab: hosts, relays, the launcher, the test's session and the states."""

    def __init__(self, hosts: dict[str, Host], link: FaultLink, launcher: Launcher) -> None:
        self.hosts, self.link, self.launcher = hosts, link, launcher
        self.keys = Keys(ROBOT)
        self.states = States()
        self.session: zenoh.Session | None = None

    def reset(self) -> dict[str, tuple[str, ...]]:
        assert self.session is not None
        return {n: s.faults for n, s in send_reset(self.session, self.keys, 2.0).items()}

    def status_from_op_host(self) -> tuple[int, str]:
        op = self.hosts["op"]
        argv = op.command(
            sys.executable,
            "-m",
            "comanip.cli",
            "status",
            "--connect",
            f"tcp/{op.gateway}:{LINK_PORT}",
            "--robot",
            ROBOT,
        )
        done = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        return done.returncode, done.stdout + done.stderr


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    folder = tmp_path_factory.mktemp("netns")
    files = write_stack_files(folder / "files")
    with lab_hosts(("robot", "ctrl", "op"), net=77) as hosts:
        robot, ctrl, op = hosts["robot"], hosts["ctrl"], hosts["op"]
        router_at = f"tcp/{robot.address}:{PORT}"
        router = subprocess.Popen(
            robot.command(
                sys.executable, "-m", "comanip.services.runtime.router", "--listen", router_at
            ),
            stdout=(folder / "router.log").open("wb"),
            stderr=subprocess.STDOUT,
        )
        link = FaultLink((ctrl.gateway, LINK_PORT), (robot.address, PORT))
        clean = FaultLink((op.gateway, LINK_PORT), (robot.address, PORT))
        settings: dict[str, dict[str, Any]] = {
            name: json.loads(files[name].read_text()) for name in ON_ROBOT_HOST + ON_CTRL_HOST
        }
        for name in ON_CTRL_HOST:
            settings[name]["zenoh"] = {"connect": [f"tcp/{ctrl.gateway}:{LINK_PORT}"]}
        specs = [
            ServiceSpec(
                name,
                command=(robot if name in ON_ROBOT_HOST else ctrl).command(
                    sys.executable, "-m", f"comanip.services.{name}"
                ),
            )
            for name in ON_ROBOT_HOST + ON_CTRL_HOST
        ]
        try:
            with Launcher(
                specs,
                workdir=folder / "stack",
                robot=ROBOT,
                robot_rate_hz=125.0,
                scenario_path=files["scenario"],
                settings=settings,
                router="none",
                listen=router_at,
                keep_going=True,
                start_timeout=90.0,
            ) as launcher:
                result = Lab(hosts, link, launcher)
                conf = ZenohSettings(mode="client", connect=(router_at,), connect_timeout=30.0)
                with zenoh.open(make_config(conf)) as session:
                    result.session = session
                    session.declare_subscriber(result.keys.robot_state, result.states.on_sample)
                    with AliveWatcher(session, result.keys) as watcher:
                        everyone = set(ON_ROBOT_HOST + ON_CTRL_HOST)
                        assert watcher.wait_alive(everyone, 60.0) == everyone
                    yield result
        finally:
            link.close()
            clean.close()
            router.terminate()
            router.wait(10)


def _inject(lab: Lab, fault: str) -> None:
    link = lab.link
    if fault.startswith("latency"):
        link.delay = float(fault.removeprefix("latency_").removesuffix("ms")) / 1e3
    elif fault.startswith("loss"):
        link.loss = float(fault.removeprefix("loss_").removesuffix("pct")) / 100
    elif fault == "stall":
        link.stalled.set()
    elif fault == "link_down":
        # The fault is on once `ip` has taken the link down: its netlink call is the end of a
        # process that takes 5-50 ms to start on a loaded machine, which counted against the
        # stack when the time was taken before it.
        set_link(lab.hosts["ctrl"], up=False)
        link.first_fault = time.monotonic()


def _heal(lab: Lab, fault: str) -> None:
    if fault == "link_down":
        set_link(lab.hosts["ctrl"], up=True)
    lab.link.heal()


FAULTS = ["latency_50ms", "loss_20pct", "loss_1pct", "stall", "link_down"]


@pytest.mark.parametrize("fault", FAULTS)
def test_a_link_fault_between_hosts_brings_the_arm_to_rest_until_a_reset(
    lab: Lab, fault: str
) -> None:
    states = lab.states
    reset_until_moving(states, lab.reset)
    t_inject = time.monotonic()
    _inject(lab, fault)
    states.wait(lambda rows: at_rest([r for r in rows if r[0] > t_inject]) is not None)
    first = lab.link.first_fault
    assert first is not None, "the fault never held anything up"
    before = [r for r in states.since(t_inject - 1.0) if r[0] <= first]
    _, stamp_before, qd_at_fault, _ = before[-1]
    first_rest = at_rest([r for r in states.since(t_inject) if r[1] > stamp_before])
    assert first_rest is not None
    took, bound = first_rest[1] - stamp_before, rest_bound(qd_at_fault)
    print(f"\n{fault}: at rest {1e3 * took:.0f} ms (sim) after the fault; bound {1e3 * bound:.0f}")
    assert took <= bound, (took, bound)
    states.wait(lambda rows: rows[-1][1] > first_rest[1] + HOLD_S)
    _heal(lab, fault)
    t_heal, stamp_heal = time.monotonic(), states.last()[1]
    states.wait(lambda rows: rows[-1][1] > stamp_heal + HOLD_S)
    held = states.since(first_rest[0])
    assert max(r[2] for r in held) < REST_QD, f"moved before a reset, healed at {t_heal}"
    code, out = lab.status_from_op_host()
    sim_line = next((s for s in out.splitlines() if s.startswith("sim ")), "")
    assert code == 1 and "command_lost" in sim_line, out
    # The reset clears it (the first answer), and the arm moves again.
    assert lab.reset()
    reset_until_moving(states, lab.reset)
