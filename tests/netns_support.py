"""Lab PCs as network namespaces on one machine, and a fault link between them.

:func:`lab_hosts` makes one namespace per host (``ip netns``), each linked to this machine's
own namespace by a veth pair: host ``k`` is ``10.<net>.<k>.2``, this side of its link
``10.<net>.<k>.1``. Nothing routes between the hosts: what one host sends another goes through
a :class:`FaultLink` of the test's own, a TCP relay in this namespace that can delay, stall,
or lose (see below) what crosses it; a link can also be taken down for real
(:func:`set_link`, ``ip link set … down``).

This kernel has no netem qdisc (and no iptables), so faults are made in the relay. Zenoh runs
over TCP here, and TCP turns a lost segment into a retransmission: the bytes behind it wait
(head-of-line) for the retransmission timeout. :attr:`FaultLink.loss` is exactly that: each
chunk relayed is, with that probability, held ``RTO_S`` together with everything behind it.
Reordering and duplication cannot happen to a TCP stream's bytes; they are tested on the robot
side's command filter directly (tests/test_sim_command_filter.py).
"""

from __future__ import annotations

import os
import random
import shutil
import socket
import subprocess
import threading
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass

RTO_S = 0.2  # [s]: Linux's minimum TCP retransmission timeout, what one lost segment costs


def netns_unavailable() -> str | None:
    """Why namespaces cannot be made here, or None."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "not root: network namespaces need CAP_NET_ADMIN"
    probe = f"cmprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"`ip netns add` failed: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


@dataclass(frozen=True)
class Host:
    """One lab PC: its namespace, its address, and this side's address of its link."""

    netns: str
    address: str
    gateway: str
    veth: str  # this side's end of its link

    def command(self, *argv: str) -> tuple[str, ...]:
        """``argv`` run on this host."""
        return ("ip", "netns", "exec", self.netns, *argv)


def _ip(*argv: str) -> None:
    subprocess.run(["ip", *argv], check=True, capture_output=True)


@contextmanager
def lab_hosts(names: tuple[str, ...], net: int) -> Iterator[dict[str, Host]]:
    """Namespaces ``cm<pid>-<name>``, each linked to this namespace; removed on exit."""
    tag = f"cm{os.getpid() % 100000}"
    hosts: dict[str, Host] = {}
    try:
        for k, name in enumerate(names, start=1):
            host = Host(f"{tag}-{name}", f"10.{net}.{k}.2", f"10.{net}.{k}.1", f"{tag}{k}a")
            _ip("netns", "add", host.netns)
            hosts[name] = host
            _ip("link", "add", host.veth, "type", "veth", "peer", "name", f"{tag}{k}b")
            _ip("link", "set", f"{tag}{k}b", "netns", host.netns)
            _ip("addr", "add", f"{host.gateway}/24", "dev", host.veth)
            _ip("link", "set", host.veth, "up")
            inside = ("-n", host.netns)
            _ip(*inside, "addr", "add", f"{host.address}/24", "dev", f"{tag}{k}b")
            _ip(*inside, "link", "set", f"{tag}{k}b", "up")
            _ip(*inside, "link", "set", "lo", "up")
        yield hosts
    finally:
        for host in hosts.values():
            subprocess.run(["ip", "link", "del", host.veth], capture_output=True)
            subprocess.run(["ip", "netns", "del", host.netns], capture_output=True)


def set_link(host: Host, up: bool) -> None:
    """Take the host's link down (or up again), on this side: ``ip link set … down``."""
    _ip("link", "set", host.veth, "up" if up else "down")


class FaultLink:
    """A TCP relay from ``listen`` to ``target``, with faults on both directions.

    Attributes:
        delay: Added to every chunk, each way [s].
        loss: Probability that a chunk is "lost": it and what follows wait :data:`RTO_S`.
        stalled: While set, nothing crosses (bytes wait, as on a frozen link).
        first_fault: Monotonic time of the first chunk a fault held up, since :meth:`heal`.
    """

    def __init__(self, listen: tuple[str, int], target: tuple[str, int], seed: int = 1) -> None:
        self.delay = 0.0
        self.loss = 0.0
        self.stalled = threading.Event()
        self.first_fault: float | None = None
        self._target = target
        self._random = random.Random(seed)
        self._lock = threading.Lock()
        self._closing = False
        self._server = socket.create_server(listen, reuse_port=False)
        self._server.settimeout(0.2)
        self._sockets: list[socket.socket] = [self._server]
        threading.Thread(target=self._accept, daemon=True).start()

    def heal(self) -> None:
        """No fault any more."""
        self.delay, self.loss = 0.0, 0.0
        self.stalled.clear()
        self.first_fault = None

    def _faulted(self, now: float) -> None:
        with self._lock:
            if self.first_fault is None:
                self.first_fault = now

    def _accept(self) -> None:
        while not self._closing:
            try:
                client, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            try:
                upstream = socket.create_connection(self._target, timeout=2.0)
            except OSError:
                client.close()
                continue
            upstream.settimeout(None)
            for sock in (client, upstream):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._sockets += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                self._pump(a, b)

    def _pump(self, source: socket.socket, sink: socket.socket) -> None:
        queue: deque[tuple[float, bytes]] = deque()
        ready = threading.Condition()

        def receive() -> None:
            held_until = 0.0
            while True:
                try:
                    chunk = source.recv(65536)
                except OSError:
                    chunk = b""
                now = time.monotonic()
                if self.loss and self._random.random() < self.loss:
                    held_until = max(held_until, now + RTO_S)
                    self._faulted(now)
                if self.delay:
                    self._faulted(now)
                with ready:
                    queue.append((max(now + self.delay, held_until), chunk))
                    ready.notify()
                if not chunk:
                    return

        def send() -> None:
            while True:
                with ready:
                    ready.wait_for(lambda: bool(queue))
                    due, chunk = queue[0]
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                    continue
                if self.stalled.is_set():
                    self._faulted(time.monotonic())
                    time.sleep(0.002)
                    continue
                with ready:
                    queue.popleft()
                try:
                    if not chunk:
                        sink.shutdown(socket.SHUT_WR)
                        return
                    sink.sendall(chunk)
                except OSError:
                    return

        threading.Thread(target=receive, daemon=True).start()
        threading.Thread(target=send, daemon=True).start()

    def close(self) -> None:
        """Stop relaying; close every connection."""
        self._closing = True
        for sock in self._sockets:
            with suppress(OSError):
                sock.close()
