"""The secure lab profile (docs/security.md): mutual TLS and a default-deny ACL by certificate CN.

Real processes and sessions over loopback TLS: ``comanip certs`` makes the certificates (in
process, with ``cryptography``; the openssl CLI checks them here), a ``python -m
comanip.services.runtime.router --config`` process routes, and the real sim runs as an OS
process under the Launcher's secure profile. Shown: only the controller's certificate moves the
(simulated) arm; the operator's, an unknown CN's and a foreign CA's do not; no TLS or a foreign
CA cannot even connect.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
import zenoh
from comanip.services.commands import certs as certs_command
from comanip.services.commands import up
from comanip.services.runtime import Launcher, ZenohSettings, make_config, security
from integration_support import perfect_calibration
from runtime_support import free_tcp_port
from security_support import (
    Inbox,
    command,
    identity_settings,
    open_identity,
    router_process,
    tls_endpoint,
    wait_matching,
)

from comanip.cli import build_parser, discover_commands
from comanip.cli import main as comanip_main
from comanip.codec import decode
from comanip.errors import ParameterError
from comanip.keys import Keys, Sensor
from comanip.messages import JointVelocityCommand, RobotState
from comanip.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]

TIMEOUT = 10.0
"""Longest wait for anything that must happen over loopback, [s]; generous for a loaded
2-core machine (it takes milliseconds when idle)."""

SETTLE = 0.5
"""How long a message that must NOT arrive is given after a later one did arrive, [s].
Everything sent earlier on another loopback link was routed within milliseconds."""

REFUSED_WITHIN = 1.0
"""Connect timeout of a client the router must refuse, [s] (it never gets in: a longer
timeout would only make the test slower)."""

BENCH = Keys("bench")
"""Keys of the session-level tests: a robot name the sim process does not use."""

CONTAINER_KEY = "/etc/comanip/certs/service.key"
"""Where a service container finds its own key (config/secure/client.json5)."""

INTRUDER = "intruder"
"""A CN the lab CA signed but the ACL does not know."""


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The lab certificates (``comanip certs``), plus an ``intruder`` signed by the same CA."""
    cert_dir = tmp_path_factory.mktemp("certs") / "lab"
    certs_command.make_lab_certs(cert_dir)
    certs_command.issue(cert_dir, cert_dir, INTRUDER, 30)
    client = security.client_config(cert_dir, INTRUDER)
    (cert_dir / "zenoh" / f"{INTRUDER}.json5").write_text(json.dumps(client))
    return cert_dir


@pytest.fixture(scope="module")
def foreign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete set from ANOTHER CA (a stranger's laptop running `comanip certs` itself)."""
    cert_dir = tmp_path_factory.mktemp("certs") / "foreign"
    certs_command.make_lab_certs(cert_dir)
    return cert_dir


@pytest.fixture(scope="module")
def port(lab: Path) -> Iterator[int]:
    """The port of a secure router process with the lab's config."""
    router_port = free_tcp_port()
    with router_process(lab / "zenoh" / "router.json5", router_port, TIMEOUT):
        yield router_port


def test_certs_have_the_identity_as_cn_private_keys_and_are_never_silently_replaced(
    lab: Path, tmp_path: Path
) -> None:
    for name in (security.ROUTER_IDENTITY, *security.IDENTITIES):
        subject = subprocess.run(
            ["openssl", "x509", "-in", lab / f"{name}.crt", "-noout", "-subject"],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        assert subject.strip().endswith(f"CN = {name}")
        subprocess.run(
            ["openssl", "verify", "-CAfile", lab / "ca.crt", lab / f"{name}.crt"],
            capture_output=True, check=True,
        )  # fmt: skip
        assert stat.S_IMODE(os.stat(lab / f"{name}.key").st_mode) == 0o600
    assert stat.S_IMODE(os.stat(lab / "ca.key").st_mode) == 0o600

    out = tmp_path / "certs"
    assert comanip_main(["certs", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert comanip_main(["certs", str(out)]) == certs_command.EXIT_USAGE  # no --force
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    # Rotation: new identities from the same CA; ca.crt (what every party trusts) unchanged.
    assert comanip_main(["certs", str(out), "--force", "--reuse-ca"]) == 0
    assert (out / "ca.crt").read_bytes() == before["ca.crt"]
    assert (out / "controller.crt").read_bytes() != before["controller.crt"]


def test_the_repository_configs_are_what_the_code_generates() -> None:
    secure = ROOT / "config" / "secure"
    assert (secure / "router.json5").read_text() == security.container_router_json5()
    assert (secure / "client.json5").read_text() == security.container_client_json5()


def test_the_compose_override_gives_each_service_container_only_its_own_key() -> None:
    base = yaml.safe_load((ROOT / "compose.yaml").read_text())["services"]
    override = yaml.safe_load((ROOT / "config/secure/compose.secure.yaml").read_text())
    services = [name for name in base if name in security.IDENTITIES]
    assert sorted(services) == sorted(n for n in security.IDENTITIES if n != "operator")
    for name in services:
        entry = override["services"][name]
        env = f"COMANIP_{name.upper()}_ZENOH__"
        assert entry["environment"][f"{env}CONNECT"] == '["tls/zenohd:7447"]'
        assert entry["environment"][f"{env}CONFIG_FILE"] == "/etc/comanip/client.json5"
        mounts = [volume.rsplit(":", 2) for volume in entry["volumes"]]  # source:target:ro
        keys = [(source, target) for source, target, _ in mounts if target.endswith(".key")]
        assert keys == [(f"${{COMANIP_CERT_DIR:-./certs}}/{name}.key", CONTAINER_KEY)]
    assert override["services"]["zenohd"]["command"] == ["-c", "/etc/zenoh/secure.json5"]


def test_no_tls_no_client_certificate_or_a_foreign_ca_cannot_even_connect(
    lab: Path, foreign: Path, port: int
) -> None:
    attempts = {
        "plain tcp": ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)),
        "tls, no client certificate": ZenohSettings(
            connect=(tls_endpoint(port),),
            extra={"transport/link/tls/root_ca_certificate": str(lab / "ca.crt")},
        ),
        "foreign CA's controller": identity_settings(foreign, "controller", port, REFUSED_WITHIN),
    }
    for what, settings in attempts.items():
        settings = settings.model_copy(update={"connect_timeout": REFUSED_WITHIN})
        with pytest.raises(zenoh.ZError):
            zenoh.open(make_config(settings)).close()
            pytest.fail(f"{what}: connected")
    open_identity(lab, "controller", port, TIMEOUT).close()  # the lab's own certificate does


def test_only_the_controller_certificate_reaches_the_sim_on_the_command_key(
    lab: Path, port: int
) -> None:
    key = BENCH.joint_velocity_cmd
    sessions = {
        name: open_identity(lab, name, port, TIMEOUT)
        for name in ("sim", "controller", "operator", INTRUDER, "safety", "ur_bridge")
    }
    try:
        inbox = Inbox()
        sessions["sim"].declare_subscriber(key, inbox.on_sample)
        controller = sessions["controller"].declare_publisher(key)
        assert wait_matching(controller, TIMEOUT)  # the sim's subscription reached the router
        for seq, name in enumerate(("operator", INTRUDER, "safety", "ur_bridge")):
            for _ in range(5):
                sessions[name].put(key, command(seq + 1, 1.0))
        controller.put(command(0, 0.25))
        assert inbox.wait_for(lambda got: len(got) >= 1, TIMEOUT)
        assert not inbox.wait_for(lambda got: len(got) > 1, SETTLE)
        assert decode(inbox.payloads[0], JointVelocityCommand).qd[0] == 0.25
    finally:
        for session in sessions.values():
            session.close()


def test_the_router_drops_an_unauthorised_put_even_from_a_client_that_sends_it(
    lab: Path, tmp_path: Path
) -> None:
    """A client that ignores writer-side filtering (here: one the ACL lets SEE the sim's
    subscription, so its Zenoh does send) still cannot reach the sim: the router's ingress
    rule drops its put."""
    config = security.router_config(lab)
    leak = security.allow_rule("leak", ("declare_subscriber",), "egress", ["cmd/joint_velocity"])
    config["access_control"]["rules"].append(leak)
    operator_policy = next(p for p in config["access_control"]["policies"] if p["id"] == "operator")
    operator_policy["rules"].append("leak")
    (tmp_path / "leaky.json5").write_text(json.dumps(config))
    leaky_port = free_tcp_port()
    with (
        router_process(tmp_path / "leaky.json5", leaky_port, TIMEOUT),
        open_identity(lab, "sim", leaky_port, TIMEOUT) as sim,
        open_identity(lab, "operator", leaky_port, TIMEOUT) as operator,
        open_identity(lab, "controller", leaky_port, TIMEOUT) as controller,
    ):
        inbox = Inbox()
        sim.declare_subscriber(BENCH.joint_velocity_cmd, inbox.on_sample)
        intruding = operator.declare_publisher(BENCH.joint_velocity_cmd)
        commanding = controller.declare_publisher(BENCH.joint_velocity_cmd)
        assert wait_matching(intruding, TIMEOUT)  # so the operator's Zenoh sends its puts
        assert wait_matching(commanding, TIMEOUT)
        for seq in range(20):
            intruding.put(command(seq, 1.0))
        commanding.put(command(0, 0.25))
        assert inbox.wait_for(lambda got: len(got) >= 1, TIMEOUT)
        assert not inbox.wait_for(lambda got: len(got) > 1, SETTLE)


def test_an_unknown_cn_can_neither_fake_a_service_nor_read_anything(lab: Path, port: int) -> None:
    with (
        open_identity(lab, INTRUDER, port, TIMEOUT) as intruder,
        open_identity(lab, "controller", port, TIMEOUT) as controller,
        open_identity(lab, "operator", port, TIMEOUT) as operator,
        open_identity(lab, "sim", port, TIMEOUT) as sim,
    ):
        stolen, seen = Inbox(), Inbox()
        intruder.declare_subscriber(BENCH.robot_state, stolen.on_sample)
        operator.declare_subscriber(BENCH.robot_state, seen.on_sample)
        fake = intruder.liveliness().declare_token(BENCH.alive("safety"))
        real = controller.liveliness().declare_token(BENCH.alive("controller"))
        state = sim.declare_publisher(BENCH.robot_state)
        assert wait_matching(state, TIMEOUT)
        state.put(b"state")
        assert seen.wait_for(lambda got: len(got) == 1, TIMEOUT)
        # The intruder's token was declared before the controller's, on its own link.
        alive = operator.liveliness().get(BENCH.alive_all, timeout=TIMEOUT)
        assert [str(r.ok.key_expr) for r in alive if r.ok is not None] == [
            BENCH.alive("controller")
        ]
        assert not stolen.wait_for(lambda got: len(got) > 0, SETTLE)
        fake.undeclare()
        real.undeclare()


def test_the_sim_process_moves_for_the_controller_certificate_only(
    lab: Path, tmp_path: Path
) -> None:
    """The real sim as an OS process (Launcher, secure profile, router started by it)."""
    keys = Keys()
    stack_port = free_tcp_port()
    with Launcher(
        ["sim"], workdir=tmp_path / "stack", router="python", listen=tls_endpoint(stack_port),
        settings={"sim": {"wait_for": [], "start_timeout_s": 30.0}}, secure_dir=lab,
        start_timeout=30.0,
    ) as stack:  # fmt: skip
        assert stack.service_settings("sim")["zenoh"]["config_file"].endswith("sim.json5")
        states: list[RobotState] = []
        changed = threading.Condition()

        def on_state(sample: zenoh.Sample) -> None:
            msg = decode(sample.payload.to_bytes(), RobotState)
            with changed:
                states.append(msg)
                changed.notify_all()

        with (
            open_identity(lab, "operator", stack_port, TIMEOUT) as watcher,
            open_identity(lab, INTRUDER, stack_port, TIMEOUT) as intruder,
            open_identity(lab, "controller", stack_port, TIMEOUT) as controller,
        ):
            watcher.declare_subscriber(keys.robot_state, on_state)
            for sensor in Sensor:  # the sim starts once its raw wrenches have a subscriber too
                watcher.declare_subscriber(keys.ft_raw(sensor), lambda sample: None)
            with changed:
                assert changed.wait_for(lambda: len(states) > 0, TIMEOUT)
                q0 = states[-1].q[0]

            done = threading.Event()

            def drive(session: zenoh.Session, seconds: float) -> None:
                """0.5 rad/s on joint 0 for ``seconds`` [s] or until ``done``."""
                publisher = session.declare_publisher(keys.joint_velocity_cmd)
                deadline, seq = time.monotonic() + seconds, 0
                # Pacing, not waiting for something: a command every 4 ms (>= 125 Hz).
                while time.monotonic() < deadline and not done.wait(0.004):
                    with changed:
                        newest = states[-1].stamp
                    publisher.put(command(seq, 0.5, newest))
                    seq += 1
                publisher.undeclare()

            for session in (watcher, intruder):  # operator, then the unknown CN: 1 s each
                drive(session, 1.0)
            with changed:
                n_before = len(states)
                assert changed.wait_for(lambda: len(states) > n_before, TIMEOUT)
                still = [s.q[0] for s in states]
            assert max(abs(q - q0) for q in still) < 1e-6, "the arm moved for an intruder"

            driver = threading.Thread(target=drive, args=(controller, TIMEOUT))
            driver.start()
            with changed:
                moved = changed.wait_for(lambda: states[-1].q[0] - q0 > 0.05, TIMEOUT)
            done.set()
            driver.join()
            assert moved, "the arm did not move for the controller"


def test_the_whole_stack_runs_under_the_acl(lab: Path, tmp_path: Path) -> None:
    """sim, sensor_io, safety and controller with their own certificates, as
    ``comanip up --secure``: every link of the loop is allowed, every config answers."""
    keys = Keys()
    services = ["sim", "sensor_io", "safety", "controller"]
    stack_port = free_tcp_port()
    params = tmp_path / "params.json"  # sensor_io publishes wrenches only with parameters
    params.write_text(json.dumps(perfect_calibration(Scenario())))
    with (
        Launcher(
            services, workdir=tmp_path / "stack", router="python",
            listen=tls_endpoint(stack_port), secure_dir=lab, start_timeout=30.0,
            settings={"sensor_io": {"params_file": str(params)}},
        ),
        open_identity(lab, "operator", stack_port, TIMEOUT) as operator,
    ):  # fmt: skip
        inboxes = {
            key: Inbox()
            for key in (
                keys.robot_state, keys.ft_wrench(Sensor.TOOL), keys.safety_command,
                keys.joint_velocity_cmd,
            )
        }  # fmt: skip
        for key, inbox in inboxes.items():
            operator.declare_subscriber(key, inbox.on_sample)
        for key, inbox in inboxes.items():  # 25 messages: the loop runs (0.2 s at 125 Hz)
            assert inbox.wait_for(lambda got: len(got) >= 25, TIMEOUT), key
        replies = operator.get(f"{keys.prefix}/config/*", timeout=TIMEOUT)
        answered = sorted(str(r.ok.key_expr).rsplit("/", 1)[1] for r in replies if r.ok)
        assert answered == sorted(services)


def test_comanip_up_secure_gives_each_service_its_own_identity(lab: Path, tmp_path: Path) -> None:
    parser = build_parser(discover_commands())
    launcher = up.build_launcher(parser.parse_args(["up", "--secure", str(lab)]), tmp_path)
    for service in launcher.services:
        assert launcher.service_settings(service)["zenoh"] == {
            "mode": "client",
            "connect": [up.SECURE_ENDPOINT],
            "config_file": str(lab.resolve() / "zenoh" / f"{service}.json5"),
        }
    peer = parser.parse_args(["up", "--secure", str(lab), "--zenoh-mode", "peer"])
    with pytest.raises(ParameterError, match="client"):  # peers would bypass the router's ACL
        up.build_launcher(peer, tmp_path)
