"""FaultMonitor: the latch survives a restart, the reset clears it, and closing while other
threads publish is safe (CI once saw zenoh's "Already borrowed" when a liveliness callback
latched a fault while the service closed)."""

from __future__ import annotations

import threading
from pathlib import Path

import zenoh
from comanip.services.runtime import Arming, FaultMonitor, Node, make_config
from comanip.services.runtime.faults import FaultLatch
from comanip.services.sim.__main__ import SimSettings
from runtime_support import free_tcp_port, listening_peer

from comanip.codec import decode
from comanip.keys import Keys, Service
from comanip.messages import FaultStatus


def test_latched_codes_survive_a_restart_and_clear_selectively(tmp_path: Path) -> None:
    path = tmp_path / "sim.faults.json"
    latch = FaultLatch(path)
    assert latch.latch("command_lost", "no command for 0.2 s")
    assert not latch.latch("command_lost", "again")  # once
    latch.latch("peer_lost_controller", "token lost")
    again = FaultLatch(path)  # the restarted service
    assert again.codes == ("command_lost", "peer_lost_controller")
    assert again.detail == "no command for 0.2 s"
    assert again.clear(lambda code: code.startswith("peer_lost_")) == ("command_lost",)
    assert FaultLatch(path).codes == ("peer_lost_controller",)


def test_reset_query_clears_and_closing_while_publishing_is_safe(tmp_path: Path) -> None:
    settings = SimSettings(zenoh=listening_peer(free_tcp_port()))
    keys = Keys("faultunit")
    with (
        zenoh.open(make_config(settings.zenoh)) as session,
        Node(session, keys, Service.SIM, settings) as node,
    ):
        monitor = FaultMonitor(session, node, Service.SIM, tmp_path / "sim.faults.json")
        monitor.latch("command_lost", "test")
        assert monitor.blocked == "command_lost"
        replies = [
            decode(bytes(r.ok.payload), FaultStatus)
            for r in session.get(keys.reset, timeout=5.0)
            if r.ok is not None
        ]
        assert [(r.service, r.faults) for r in replies] == [("sim", ())]
        assert monitor.blocked is None
        stop = threading.Event()
        errors: list[BaseException] = []

        def hammer() -> None:
            while not stop.is_set():
                try:
                    monitor.publish()
                except BaseException as exc:  # reported below
                    errors.append(exc)
                    return

        threads = [threading.Thread(target=hammer) for _ in range(3)]
        for thread in threads:
            thread.start()
        monitor.close()
        stop.set()
        for thread in threads:
            thread.join(5.0)
        assert not any(t.is_alive() for t in threads), "a publish hung across the close"
        assert not errors, errors


def test_every_reset_runs_on_reset_and_the_reply_says_whether_the_service_is_armed(
    tmp_path: Path,
) -> None:
    """A reset that clears nothing still runs ``on_reset`` (sensor_io loads a parameter file
    there), and the reply is built after it: it carries the arming that the reset brought."""
    settings = SimSettings(zenoh=listening_peer(free_tcp_port()))
    keys = Keys("armunit")
    armed = [False]
    resets: list[tuple[str, ...]] = []

    def on_reset(cleared: tuple[str, ...]) -> None:
        resets.append(cleared)
        armed[0] = True

    def arming() -> Arming:
        return Arming(armed[0], "" if armed[0] else "no parameters yet")

    with (
        zenoh.open(make_config(settings.zenoh)) as session,
        Node(session, keys, Service.SENSOR_IO, settings) as node,
        FaultMonitor(session, node, Service.SENSOR_IO, None, on_reset=on_reset, arming=arming) as m,
    ):
        before = m.status()
        assert (before.armed, before.unarmed_reason) == (False, "no parameters yet")
        replies = [
            decode(bytes(r.ok.payload), FaultStatus)
            for r in session.get(keys.reset, timeout=5.0)
            if r.ok is not None
        ]
        assert resets == [()]
        assert [(r.service, r.armed, r.unarmed_reason) for r in replies] == [
            ("sensor_io", True, "")
        ]
    with (
        zenoh.open(make_config(settings.zenoh)) as session,
        Node(session, keys, Service.SIM, settings) as node,
        FaultMonitor(session, node, Service.SIM, None) as sim,
    ):
        assert sim.status().armed is None  # the robot side does not arm


def test_a_latch_judged_before_a_reset_does_not_land_after_it(tmp_path: Path) -> None:
    """The sim judges its commands, then latches; a reset in between forgot those commands,
    so the latch must not land (it did: command_lost stood again 4 ms after the reset)."""
    settings = SimSettings(zenoh=listening_peer(free_tcp_port()))
    keys = Keys("sincereset")
    with (
        zenoh.open(make_config(settings.zenoh)) as session,
        Node(session, keys, Service.SIM, settings) as node,
        FaultMonitor(session, node, Service.SIM, None) as monitor,
    ):
        before = monitor.resets
        list(session.get(keys.reset, timeout=5.0))  # the reset lands between look and latch
        assert monitor.resets == before + 1
        monitor.latch("command_lost", "judged before the reset", since_reset=before)
        assert monitor.faults == ()
        monitor.latch("command_lost", "judged after it", since_reset=monitor.resets)
        assert monitor.faults == ("command_lost",)


def test_a_latch_judged_while_a_reset_runs_does_not_land_after_it(tmp_path: Path) -> None:
    """The loop may read ``resets`` while a reset is still clearing and forgetting (the reset
    holds the node's lock; the loop's read takes none). What it judged then is from before the
    reset's forget, so a latch on it must not land. The count used to go up first: the sim read
    the new count and the old command, and command_lost stood again right after the reset
    (test_lab_flow's known race)."""
    settings = SimSettings(zenoh=listening_peer(free_tcp_port()))
    keys = Keys("duringreset")
    seen: list[int] = []
    with (
        zenoh.open(make_config(settings.zenoh)) as session,
        Node(session, keys, Service.SIM, settings) as node,
        FaultMonitor(
            session, node, Service.SIM, None, on_reset=lambda cleared: seen.append(monitor.resets)
        ) as monitor,
    ):
        before = monitor.resets
        list(session.get(keys.reset, timeout=5.0))
        assert seen == [before]  # read in the middle of the reset: not yet counted
        assert monitor.resets == before + 1
        monitor.latch("command_lost", "judged during the reset", since_reset=seen[0])
        assert monitor.faults == ()
