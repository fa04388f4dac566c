"""The deployment: compose.yaml, config/, the Dockerfile and its entry point, `comanip up --real`.

Docker does not run here, so the files are checked by parsing them and by running what can run
without it: the settings each container would load (its /config file under its environment),
the router's configuration in a real Zenoh router, the entry script with ``sh``.

Compared with ``comanip up``, every setting must be equal except ``zenoh.connect``: the
launcher's services reach the router on the host's loopback (tcp/127.0.0.1:7447), while in a
container 127.0.0.1 is the container itself, so compose connects them to tcp/zenohd:7447.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import subprocess
import threading
import tomllib
from collections.abc import Iterator
from functools import cache
from importlib.metadata import version
from pathlib import Path
from typing import Any

import pytest
import yaml
import zenoh
from comanip.services.commands import up
from comanip.services.runtime import (
    DEFAULT_ROUTER_ENDPOINT,
    ServiceSettings,
    load_settings,
    make_config,
)
from runtime_support import endpoint, free_tcp_port

from comanip.keys import Service

ROOT = Path(__file__).resolve().parents[1]
CONTAINER_ROUTER = "tcp/zenohd:7447"
SHARED = ("sensor_io", "safety", "controller")
CLASSES = {
    "sim": "SimSettings",
    "ur_bridge": "UrBridgeSettings",
    "sensor_io": "SensorIOSettings",
    "safety": "SafetySettings",
    "controller": "ControllerSettings",
}


def settings_class(service: str) -> type[ServiceSettings]:
    cls: type[ServiceSettings] = getattr(
        importlib.import_module(f"comanip.services.{service}.__main__"), CLASSES[service]
    )
    return cls


@cache
def compose() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((ROOT / "compose.yaml").read_text())
    return data


def interpolate(text: str) -> str:
    """Compose's ``${VAR:-default}`` / ``${VAR}`` as a shell with none of them set resolves it."""
    return re.sub(r"\$\{(\w+)(?::?-([^}]*))?\}", lambda m: m.group(2) or "", text)


def active(profile: str) -> list[str]:
    return [n for n, s in compose()["services"].items() if profile in s.get("profiles", [profile])]


def comanip_services(profile: str | None = None) -> list[str]:
    """The comanip services of ``profile`` (None: of every profile)."""
    names = active(profile) if profile else list(compose()["services"])
    return [n for n in names if compose()["services"][n].get("command", [""])[0] in CLASSES]


def host_path(service: str, container_path: str) -> Path:
    """The file on the host that ``container_path`` is inside ``service``'s container."""
    for volume in compose()["services"][service]["volumes"]:
        source, target, *mode = interpolate(volume).split(":")
        if container_path == target or container_path.startswith(target.rstrip("/") + "/"):
            assert mode == ["ro"], f"{service}: {volume} must be read-only"
            return (ROOT / source / container_path[len(target) :].lstrip("/")).resolve()
    raise AssertionError(f"{service}: nothing mounted at {container_path}")


def config_file(service: str) -> Path:
    """The host file behind /config/<service>.toml, the file the entry script passes."""
    return host_path(service, f"/config/{service}.toml")


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    for name in list(os.environ):
        if name.startswith("COMANIP_"):
            monkeypatch.delenv(name)
    yield


def compose_settings(service: str, monkeypatch: pytest.MonkeyPatch) -> ServiceSettings:
    """What the container loads: its config file under compose's environment (no shell vars)."""
    environment = compose()["services"][service].get("environment", {})
    with monkeypatch.context() as env:
        for name, value in environment.items():
            if value is not None:  # no value: the shell's, and the shell sets none here
                env.setenv(name, interpolate(str(value)))
        return load_settings(settings_class(service), config_file(service))


def up_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    up.add_arguments(parser)
    return parser.parse_args(argv)


def launcher_settings(argv: list[str], service: str, tmp_path: Path) -> ServiceSettings:
    """What ``comanip up <argv>`` hands ``service`` (its --config file), loaded."""
    launcher = up.build_launcher(up_args(argv), tmp_path / "up")
    path = tmp_path / f"{service}.json"
    path.write_text(json.dumps(launcher.service_settings(service)))
    return load_settings(settings_class(service), path)


def without_connect(settings: ServiceSettings, service: str) -> dict[str, Any]:
    """The settings but the router address and the folders of the fault file and of sensor_io's
    parameter file, which differ by design (container host names; the container's /state
    volume and /config folder against the launcher's workdir)."""
    data = settings.model_dump(mode="json")
    data["zenoh"].pop("connect")
    fault_file = data.pop("fault_file")
    assert fault_file is not None and fault_file.endswith(f"/{service}.faults.json")
    if service == "sensor_io":
        params_file = data.pop("params_file")
        assert params_file is not None and params_file.endswith("/params.json")
    return data


def up_services(argv: list[str], tmp_path: Path) -> list[str]:
    return up.build_launcher(up_args(argv), tmp_path).services


def with_config_files(services: list[str]) -> list[str]:
    return [f"--settings={s}={ROOT / 'config' / f'{s}.toml'}" for s in services]


# -- the router --------------------------------------------------------------------------------


def test_zenohd_image_is_the_zenoh_of_the_python_wheel() -> None:
    assert compose()["services"]["zenohd"]["image"] == f"eclipse/zenoh:{version('eclipse-zenoh')}"


def test_router_config_has_multicast_off_and_explicit_endpoints() -> None:
    router = compose()["services"]["zenohd"]
    config_path = router["command"][router["command"].index("-c") + 1]
    mounted = host_path("zenohd", config_path)
    assert mounted == ROOT / "config" / "zenohd.json5"
    conf = zenoh.Config.from_file(str(mounted))
    assert json.loads(conf.get_json("mode")) == "router"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/0.0.0.0:7447"]
    assert json.loads(conf.get_json("connect/endpoints")) == []
    assert router["ports"] == ["127.0.0.1:7447:7447"]  # the host reaches it on loopback only


def test_router_config_routes_between_two_services_settings(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A real router from config/zenohd.json5 (on a free loopback port) relays a put between
    clients built from two services' compose settings (their endpoint moved to that port)."""
    listen = endpoint(free_tcp_port())
    conf = zenoh.Config.from_file(str(ROOT / "config" / "zenohd.json5"))
    conf.insert_json5("listen/endpoints", json.dumps([listen]))
    clients = [
        make_config(
            compose_settings(s, monkeypatch).zenoh.model_copy(update={"connect": (listen,)})
        )
        for s in ("controller", "safety")
    ]
    got = threading.Event()
    with zenoh.open(conf), zenoh.open(clients[0]) as sub, zenoh.open(clients[1]) as pub:
        subscriber = sub.declare_subscriber("comanip/test/deploy", lambda _sample: got.set())
        # Put until one arrives: the subscription's propagation through the router takes a
        # moment. 10 s (generous on a loaded 2-core machine); it takes milliseconds normally.
        for _ in range(100):
            pub.put("comanip/test/deploy", b"x")
            if got.wait(0.1):
                break
        subscriber.undeclare()
    assert got.is_set()


# -- settings ----------------------------------------------------------------------------------


@pytest.mark.parametrize("service", sorted(CLASSES))
def test_every_config_file_validates_and_leaves_the_endpoints_to_the_caller(service: str) -> None:
    path = ROOT / "config" / f"{service}.toml"
    settings = load_settings(settings_class(service), path)
    assert settings.zenoh.connect is None and settings.zenoh.listen is None
    assert "zenoh" not in tomllib.loads(path.read_text())  # compose or the launcher sets them


def test_profile_sim_runs_the_services_of_comanip_up(tmp_path: Path) -> None:
    assert (
        set(comanip_services("sim")) == set(up_services([], tmp_path)) == set(up.DEFAULT_SERVICES)
    )
    assert "zenohd" in active("sim")


def test_profile_real_is_profile_sim_with_ur_bridge_for_sim(tmp_path: Path) -> None:
    sim, real = set(comanip_services("sim")), set(comanip_services("real"))
    assert real == (sim - {"sim"}) | {"ur_bridge"}
    assert up_services(["--real"], tmp_path) == ["ur_bridge", *SHARED]
    assert "zenohd" in active("real")
    services = compose()["services"]
    for name in SHARED:  # one definition serves both profiles
        assert set(services[name]["profiles"]) == {"sim", "real"}
    ignore = {"command", "environment", "restart", "profiles"}
    robot_side = [
        {k: v for k, v in services[n].items() if k not in ignore} for n in ("sim", "ur_bridge")
    ]
    assert robot_side[0] == robot_side[1]  # same image, build, mounts, init, router dependency


@pytest.mark.parametrize("files", [False, True], ids=["defaults", "config-files"])
@pytest.mark.parametrize("service", ["sim", *SHARED])
def test_profile_sim_settings_equal_comanip_up_apart_from_router_and_fault_folder(
    service: str, files: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    argv = with_config_files(list(up.DEFAULT_SERVICES)) if files else []
    ours = compose_settings(service, monkeypatch)
    theirs = launcher_settings(argv, service, tmp_path)
    assert without_connect(ours, service) == without_connect(theirs, service)
    assert ours.zenoh.connect == (CONTAINER_ROUTER,)
    assert theirs.zenoh.connect == (DEFAULT_ROUTER_ENDPOINT,)


@pytest.mark.parametrize("service", ["ur_bridge", *SHARED])
def test_profile_real_settings_equal_comanip_up_real_with_the_config_files(
    service: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    argv = ["--real", *with_config_files(["ur_bridge", *SHARED])]
    ours = compose_settings(service, monkeypatch)
    theirs = launcher_settings(argv, service, tmp_path)
    assert without_connect(ours, service) == without_connect(theirs, service)
    assert ours.zenoh.connect == (CONTAINER_ROUTER,)


def test_ur_bridge_host_comes_from_the_shell_when_set(monkeypatch: pytest.MonkeyPatch) -> None:
    assert compose()["services"]["ur_bridge"]["environment"]["COMANIP_UR_BRIDGE_HOST"] is None
    monkeypatch.setenv("COMANIP_UR_BRIDGE_HOST", "ursim")  # compose passes the shell's value on
    assert load_settings(settings_class("ur_bridge"), config_file("ur_bridge")).host == "ursim"


def test_multicast_scouting_is_off_in_every_service(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in comanip_services():
        settings = compose_settings(name, monkeypatch)
        assert settings.zenoh.multicast_scouting is False, name
        enabled = make_config(settings.zenoh).get_json("scouting/multicast/enabled")
        assert json.loads(enabled) is False, name


# -- restart policies ----------------------------------------------------------------------------


def test_restart_policies_never_resume_motion_by_themselves() -> None:
    services = compose()["services"]
    for name, service in services.items():
        policy = service.get("restart")
        assert isinstance(policy, str), f"{name}: restart must be set, as a quoted string"
        assert policy == "no" or re.fullmatch(r"on-failure(:\d+)?", policy), (name, policy)
    for name in ("zenohd", *SHARED):  # their restart would let the controller move the arm again
        assert services[name]["restart"] == "no", name
    lines = (ROOT / "compose.yaml").read_text().splitlines()
    for i, line in enumerate(lines):
        if line.strip().startswith("restart:"):  # each choice is justified just above it
            assert lines[i - 1].strip().startswith("#"), f"compose.yaml:{i + 1}: say why"


def test_no_peer_takes_the_robot_side_with_it_and_the_robot_side_stops_first() -> None:
    services = compose()["services"]
    for name, service in services.items():
        for dependency, how in service.get("depends_on", {}).items():
            # restart: true would restart (stop) the dependent with its dependency.
            assert not how.get("restart", False), (name, dependency)
            assert how.get("condition") == "service_started", (name, dependency)
    for robot_side in ("sim", "ur_bridge"):
        # Compose stops dependents first: the robot side before the services that drive it.
        assert set(services[robot_side]["depends_on"]) >= set(SHARED), robot_side
    for name in SHARED:
        assert set(services[name]["depends_on"]) == {"zenohd"}, name


# -- the image -----------------------------------------------------------------------------------


def dockerfile() -> list[tuple[str, str]]:
    text = (ROOT / "Dockerfile").read_text().replace("\\\n", " ")
    lines = [line.strip() for line in text.splitlines()]
    return [
        (words[0].upper(), words[1] if len(words) > 1 else "")
        for words in (line.split(None, 1) for line in lines if line and not line.startswith("#"))
    ]


def dockerignored(path: str) -> bool:
    """Docker's .dockerignore rule for ``path``: the last pattern matching it or a parent wins."""
    patterns = [p.strip() for p in (ROOT / ".dockerignore").read_text().splitlines()]
    parts = path.split("/")
    candidates = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    excluded = False
    for pattern in (p for p in patterns if p and not p.startswith("#")):
        negate, pattern = pattern.startswith("!"), pattern.lstrip("!")
        regex = re.escape(pattern).replace(r"\*\*/", "(.*/)?").replace(r"\*", "[^/]*")
        if any(re.fullmatch(regex, c) for c in candidates):
            excluded = not negate
    return excluded


def test_dockerfile_installs_the_real_extra_as_a_non_root_user() -> None:
    steps = dockerfile()
    assert steps[0] == ("FROM", "python:3.11-slim")
    pip = [i for i, (op, arg) in enumerate(steps) if op == "RUN" and "pip install" in arg]
    assert len(pip) == 1 and "'.[real]'" in steps[pip[0]][1]
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "ur-rtde==1.6.5" in project["optional-dependencies"]["real"]
    users = [(i, arg) for i, (op, arg) in enumerate(steps) if op == "USER"]
    assert users and users[-1][0] > pip[0] and users[-1][1] not in ("root", "0")
    assert ("COPY", "config /config") in steps
    entry = json.loads(dict(steps)["ENTRYPOINT"])
    assert ("COPY", f"docker/entrypoint.sh /usr/local/bin/{entry[0]}") in steps


def test_dockerfile_copies_only_what_the_build_context_holds() -> None:
    for op, arg in dockerfile():
        if op != "COPY":
            continue
        for source in arg.split()[:-1]:
            path = ROOT / source
            assert path.exists(), source
            files = [path] if path.is_file() else [p for p in path.rglob("*") if p.is_file()]
            kept = [f for f in files if not dockerignored(f.relative_to(ROOT).as_posix())]
            assert kept and all("__pycache__" not in f.parts for f in kept), source
    assert dockerignored("tests/test_deployment.py") and dockerignored(".git/HEAD")


def test_entrypoint_runs_each_service_with_its_config(tmp_path: Path) -> None:
    """The real script under sh, with a stand-in ``python`` (a test double) that echoes."""
    (tmp_path / "python").write_text('#!/bin/sh\necho "$@"\n')
    (tmp_path / "python").chmod(0o755)
    env = {**os.environ, "PATH": f"{tmp_path}{os.pathsep}{os.environ['PATH']}"}
    script = str(ROOT / "docker" / "entrypoint.sh")

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(["sh", script, *args], env=env, capture_output=True, text=True)

    assert set(comanip_services()) == {s.value for s in Service} == set(CLASSES)
    for name in comanip_services():  # each container runs its service on its own file
        out = run(*compose()["services"][name]["command"]).stdout.split()
        assert out == ["-m", f"comanip.services.{name}", "--config", f"/config/{name}.toml"]
        assert config_file(name) == ROOT / "config" / f"{name}.toml"
    assert run("echo", "calibrate").stdout == "calibrate\n"  # any other command runs as is
    assert run().returncode == 64


def test_profile_composed_runs_the_four_services_in_one_container(tmp_path: Path) -> None:
    """The composed profile: the router and one process for sim, sensor_io, safety and the
    controller, each on its own config file, with what real-time priority needs."""
    assert set(active("composed")) == {"zenohd", "composed"}
    service = compose()["services"]["composed"]
    assert set(service["cap_add"]) == {"SYS_NICE", "IPC_LOCK"}
    assert service["ulimits"]["memlock"] == -1 and service["restart"] == "no"
    env = service["environment"]
    assert env["COMANIP_SIM_ZENOH__CONNECT"] == '["tcp/zenohd:7447"]'
    for name in ("sim", *SHARED):  # latches survive a restart, as in the sim profile
        assert env[f"COMANIP_{name.upper()}_FAULT_FILE"] == f"/state/{name}.faults.json"
    (tmp_path / "python").write_text('#!/bin/sh\necho "$@"\n')
    (tmp_path / "python").chmod(0o755)
    env_path = {**os.environ, "PATH": f"{tmp_path}{os.pathsep}{os.environ['PATH']}"}
    script = str(ROOT / "docker" / "entrypoint.sh")
    for name, robot in (("composed", "sim"), ("composed_real", "ur_bridge")):
        service = compose()["services"][name]
        out = subprocess.run(
            ["sh", script, *service["command"]], env=env_path, capture_output=True, text=True
        ).stdout.split()
        assert out[:2] == ["-m", "comanip.services.composed"]
        files = dict(zip(out[2::2], out[3::2], strict=True))
        assert files == {
            "--robot": robot,
            "--config": f"/config/{robot}.toml",
            "--sensor-io": "/config/sensor_io.toml",
            "--safety": "/config/safety.toml",
            "--controller": "/config/controller.toml",
        }
        assert set(service["cap_add"]) == {"SYS_NICE", "IPC_LOCK"}
        for config in (robot, *SHARED):
            assert host_path(name, f"/config/{config}.toml") == ROOT / "config" / f"{config}.toml"
    assert set(active("composed-real")) == {"zenohd", "composed_real"}


# -- comanip up --real ---------------------------------------------------------------------------


def test_up_real_swaps_sim_for_ur_bridge_and_refuses_sim_only_options(tmp_path: Path) -> None:
    assert up_services(["--real", "--services", "sim,controller"], tmp_path) == [
        "ur_bridge",
        "controller",
    ]
    assert up_services(["--services", "sim,controller"], tmp_path) == ["sim", "controller"]
    for extra in (["--lockstep"], ["--scenario", "s.toml"]):
        args = up_args(["--real", "--workdir", str(tmp_path), *extra])
        assert up.run(args) == up.EXIT_USAGE  # refused before anything starts


def test_every_package_folder_is_in_the_wheel() -> None:
    """A package missing from pyproject's list imports in an editable install and is absent
    from the image's (non-editable) one."""
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        "comanip." + ".".join(p.parent.relative_to(ROOT / "src" / "comanip").parts)
        for p in (ROOT / "src" / "comanip").rglob("__init__.py")
    } | {
        "comanip.services." + ".".join(p.parent.relative_to(ROOT / "services").parts)
        for p in (ROOT / "services").rglob("__init__.py")
    }
    found = {name.rstrip(".") for name in found}
    assert found == listed
