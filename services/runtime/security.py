"""The secure lab profile's Zenoh configurations: mutual TLS and a default-deny ACL by CN.

The router authenticates every client by its TLS certificate (mutual TLS, one lab CA) and
filters every message by the certificate's common name (CN), the *identity*. Each service has
its own identity (CN = its name); ``operator`` is the person's tools. An identity may do only
what :data:`GRANTS` lists; everything else is denied (``default_permission: "deny"``). The
ACL runs in the router, so the services must be its clients: two peers linked directly
would bypass it. See ``docs/security.md``.

Zenoh 1.10 ACL terms (``access_control`` of Zenoh's ``DEFAULT_CONFIG.json5``): a *rule* allows
some ``messages`` in some ``flows`` on some ``key_exprs``; a rule's key expression must
include the message's. ``ingress`` is what the router receives from a client, ``egress`` what
it sends to one. A put from A to B needs A's ingress ``put`` and B's egress ``put``, B's
ingress ``declare_subscriber``, and A's egress ``declare_subscriber`` (so A's publisher sees a
matching subscriber and sends at all).

Everything here is pure (no I/O): ``comanip certs`` writes the files, and
``config/secure/router.json5`` is :func:`router_config` rendered for the container paths
(tests/test_security.py checks that it is up to date).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

ANY_ROBOT: Final = "comanip/*"
"""Prefix of every ACL key expression: the rules hold for every robot name."""

CONTAINER_CERT_DIR: Final = Path("/etc/comanip/certs")
"""Where the containers find the certificates (config/secure/)."""

ROUTER_IDENTITY: Final = "router"
"""CN of the router's certificate (the server side of every TLS link)."""

OPERATOR_IDENTITY: Final = "operator"
"""CN of the person's tools: watch everything, query settings, reset, start a sim run."""

DEFAULT_SECURE_LISTEN: Final = "tls/127.0.0.1:7447"
"""Where the secure router listens by default (loopback only, as the plain profile)."""

DEFAULT_SECURE_CONNECT: Final = "tls/localhost:7447"
"""Where the clients connect by default; ``localhost`` is in the router certificate's names."""

CA_CERT: Final = "ca.crt"
CA_KEY: Final = "ca.key"


@dataclass(frozen=True)
class Grants:
    """What one identity may do; key tails are under ``comanip/<any robot>/``.

    Attributes:
        publishes: Keys it may put (and delete) on.
        subscribes: Keys it may subscribe to and receive.
        queries: Keys it may query and receive replies from.
        service: True for a comanip service: it also owns the liveliness token
            ``alive/<name>``, the queryables ``config/<name>`` and ``reset`` (answering the
            operator's ``comanip reset``) and may put ``fault/<name>``; it may watch every
            ``fault/<service>``.
        serves: Keys it may declare queryables on and reply from, and query itself (the
            operator's launcher answers ``launcher/*``: ``comanip status`` and
            ``comanip restart`` ask it, with the same identity).
    """

    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]
    queries: tuple[str, ...] = ()
    service: bool = True
    serves: tuple[str, ...] = ()


GRANTS: Final[dict[str, Grants]] = {
    "sim": Grants(
        publishes=("robot/state", "ft/*/raw", "sim/truth", "sim/status"),
        subscribes=("cmd/joint_velocity", "sim/run"),
    ),
    "ur_bridge": Grants(
        publishes=("robot/state", "robot/command_sent"),
        subscribes=("cmd/joint_velocity",),
    ),
    "sensor_io": Grants(
        # It republishes a device's readings on ft/*/raw (publish_raw) and reads them back.
        publishes=("ft/*/wrench", "ft/*/raw"),
        subscribes=("robot/state", "ft/*/raw"),
    ),
    "safety": Grants(
        publishes=("safety/command",),
        subscribes=("robot/state", "ft/*/wrench"),
    ),
    "controller": Grants(
        publishes=("cmd/joint_velocity",),
        # ft/*/raw: `comanip calibrate --connect` drives the arm in the controller's place (it
        # refuses while the controller is armed) and so runs with the controller's identity.
        # cmd/joint_velocity: a controller that is not armed listens for another publisher of
        # joint velocity and does not arm while one commands the arm (controller/arming.py).
        subscribes=(
            "robot/state",
            "ft/*/wrench",
            "safety/command",
            "ft/*/raw",
            "cmd/joint_velocity",
        ),
    ),
    OPERATOR_IDENTITY: Grants(
        publishes=("sim/run",),
        subscribes=("**",),
        queries=("config/*", "reset"),
        service=False,
        serves=("launcher/*",),
    ),
}
"""Every identity the ACL knows and what it may do; any other CN may do nothing."""

IDENTITIES: Final = tuple(GRANTS)
"""The client identities (CNs) of the profile, services first."""

_SERVICE_SUBSCRIBES: Final = ("fault/*",)
"""Every service follows every service's fault status (runtime.faults)."""


def _keys(tails: Sequence[str]) -> list[str]:
    return [f"{ANY_ROBOT}/{tail}" for tail in tails]


def allow_rule(
    rule_id: str, messages: Sequence[str], flow: str, tails: Sequence[str]
) -> dict[str, Any]:
    """An ACL rule allowing ``messages`` in one ``flow`` on ``comanip/*/<tail>`` keys."""
    return {
        "id": rule_id,
        "messages": list(messages),
        "flows": [flow],
        "permission": "allow",
        "key_exprs": _keys(tails),
    }


def identity_rules(name: str, grants: Grants) -> list[dict[str, Any]]:
    """The ACL rules of one identity (ids ``<name>-...``), from its :class:`Grants`."""
    publishes = list(grants.publishes)
    subscribes = list(grants.subscribes)
    if grants.service:
        publishes.append(f"fault/{name}")
        subscribes.extend(_SERVICE_SUBSCRIBES)
    rules = [
        allow_rule(f"{name}-put", ("put", "delete"), "ingress", publishes),
        allow_rule(f"{name}-put-matching", ("declare_subscriber",), "egress", publishes),
        allow_rule(f"{name}-subscribe", ("declare_subscriber",), "ingress", subscribes),
        allow_rule(f"{name}-receive", ("put", "delete"), "egress", subscribes),
    ]
    if grants.service:
        alive, config = [f"alive/{name}"], [f"config/{name}"]
        rules += [
            allow_rule(f"{name}-alive", ("liveliness_token",), "ingress", alive),
            allow_rule(f"{name}-config", ("declare_queryable", "reply"), "ingress", config),
            # A query reaches the queryable with the querier's key, e.g. config/* (status).
            allow_rule(f"{name}-config-query", ("query",), "egress", ["config/*"]),
            # comanip reset: every service answers the operator's query on reset.
            allow_rule(f"{name}-reset", ("declare_queryable", "reply"), "ingress", ["reset"]),
            allow_rule(f"{name}-reset-query", ("query",), "egress", ["reset"]),
        ]
    if grants.serves:
        serving = ("declare_queryable", "reply")
        rules += [
            allow_rule(f"{name}-serve", serving, "ingress", grants.serves),
            allow_rule(f"{name}-serve-query", ("query",), "egress", grants.serves),
            allow_rule(f"{name}-ask", ("query",), "ingress", grants.serves),
            allow_rule(f"{name}-ask-reply", serving, "egress", grants.serves),
        ]
    if grants.queries:
        rules += [
            allow_rule(f"{name}-query", ("query",), "ingress", grants.queries),
            allow_rule(f"{name}-reply", ("reply", "declare_queryable"), "egress", grants.queries),
        ]
    return rules


_WATCH_ALIVE: Final = "watch-alive"


def access_control() -> dict[str, Any]:
    """The ``access_control`` section of the router: default deny, one policy per identity."""
    rules = [
        # Every identity sees who is up (AliveWatcher, liveliness get); each one declares
        # only its own token (rule <name>-alive).
        allow_rule(
            _WATCH_ALIVE,
            ("declare_liveliness_subscriber", "liveliness_query"),
            "ingress",
            ["alive/*"],
        ),
        allow_rule(f"{_WATCH_ALIVE}-tokens", ("liveliness_token",), "egress", ["alive/*"]),
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for name, grants in GRANTS.items():
        own = identity_rules(name, grants)
        rules += own
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append(
            {
                "id": name,
                "rules": [rule["id"] for rule in own] + [_WATCH_ALIVE, f"{_WATCH_ALIVE}-tokens"],
                "subjects": [name],
            }
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _common(mode: str) -> dict[str, Any]:
    return {
        "mode": mode,
        # Endpoints only: no multicast on the lab network, no gossip of locators.
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }


def _tls_transport(cert_dir: Path, side: str, stem: str, check: str) -> dict[str, Any]:
    """The TLS-only, mutual-TLS link section of one end: ``side`` is ``"listen"`` (the router)
    or ``"connect"`` (a client), ``stem`` its key and certificate's file stem, ``check`` the
    one extra TLS flag that end turns on."""
    return {
        "link": {
            "protocols": ["tls"],
            "tls": {
                "root_ca_certificate": str(cert_dir / CA_CERT),
                f"{side}_private_key": str(cert_dir / f"{stem}.key"),
                f"{side}_certificate": str(cert_dir / f"{stem}.crt"),
                "enable_mtls": True,
                check: True,
            },
        }
    }


def router_config(
    cert_dir: Path, listen: Sequence[str] = (DEFAULT_SECURE_LISTEN,)
) -> dict[str, Any]:
    """The router's Zenoh configuration: TLS only, client certificates required, the ACL.

    Args:
        cert_dir: Folder with ``ca.crt``, ``router.key`` and ``router.crt``.
        listen: TLS endpoints to listen on.
    """
    config = _common("router")
    config["listen"] = {"endpoints": list(listen)}
    config["connect"] = {"endpoints": []}
    config["transport"] = _tls_transport(
        cert_dir, "listen", ROUTER_IDENTITY, "close_link_on_expiration"
    )
    config["access_control"] = access_control()
    return config


def client_config(
    cert_dir: Path,
    identity: str,
    connect: Sequence[str] = (DEFAULT_SECURE_CONNECT,),
) -> dict[str, Any]:
    """One client's Zenoh configuration: TLS only, its own certificate, the router verified.

    Args:
        cert_dir: Folder with ``ca.crt`` and ``<identity>.key``, ``<identity>.crt``.
        identity: File stem of the key and certificate: the CN, e.g. ``"controller"``
            (``"service"`` in the container template, where each container mounts its own).
        connect: The router's TLS endpoints.
    """
    config = _common("client")
    config["connect"] = {"endpoints": list(connect)}
    config["transport"] = _tls_transport(cert_dir, "connect", identity, "verify_name_on_connect")
    return config


_LINE_WIDTH: Final = 100
"""Longest line of a rendered config: a value that fits after its key stays on one line."""


def _dump(value: Any, indent: int, column: int) -> str:
    """``value`` as JSON starting at ``column``; blocks indented by ``indent`` + 2."""
    flat = json.dumps(value)
    if not isinstance(value, dict | list) or not value or column + len(flat) <= _LINE_WIDTH:
        return flat
    inner = " " * (indent + 2)
    if isinstance(value, list):
        items = [inner + _dump(item, indent + 2, indent + 2) for item in value]
    else:
        items = [
            f"{inner}{json.dumps(key)}: "
            + _dump(item, indent + 2, indent + 2 + len(json.dumps(key)) + 2)
            for key, item in value.items()
        ]
    brackets = "[]" if isinstance(value, list) else "{}"
    return brackets[0] + "\n" + ",\n".join(items) + "\n" + " " * indent + brackets[1]


def render_json5(config: dict[str, Any], header: Sequence[str]) -> str:
    """``config`` as JSON (valid JSON5) under ``//`` comment lines, ending in a newline; a
    value that fits on one line is written on one line."""
    lines = [f"// {line}".rstrip() for line in header]
    return "\n".join([*lines, _dump(config, 0, 0)]) + "\n"


CONTAINER_LISTEN: Final = ("tls/0.0.0.0:7447",)
"""The router's endpoint in its container (published on the host's loopback by compose)."""

CONTAINER_CONNECT: Final = ("tls/zenohd:7447",)
"""The services' endpoint in their containers: the router by its compose name."""

CONTAINER_IDENTITY: Final = "service"
"""File stem of the key and certificate a service's container mounts (its own, renamed)."""

ROUTER_HEADER: Final = (
    "comanip secure lab profile: the Zenoh router (docs/security.md).",
    "GENERATED from services/runtime/security.py; do not edit by hand. Regenerate with",
    "  python -m comanip.services.commands.certs --print-router-config > THIS_FILE",
    "Containers mount the certificates under /etc/comanip/certs; `comanip certs DIR`",
    "writes this file with DIR's paths and a loopback listener to DIR/zenoh/router.json5.",
)

CLIENT_HEADER: Final = (
    "comanip secure lab profile: one service's Zenoh configuration (docs/security.md).",
    "GENERATED from services/runtime/security.py; do not edit by hand. Regenerate with",
    "  python -m comanip.services.commands.certs --print-client-config > THIS_FILE",
    "Each container mounts ca.crt and its OWN key and certificate as service.key and",
    "service.crt under /etc/comanip/certs; `comanip certs DIR` writes one file per",
    "identity with DIR's paths to DIR/zenoh/<identity>.json5.",
)


def container_router_json5() -> str:
    """The text of ``config/secure/router.json5``."""
    config = router_config(CONTAINER_CERT_DIR, CONTAINER_LISTEN)
    return render_json5(config, ROUTER_HEADER)


def container_client_json5() -> str:
    """The text of ``config/secure/client.json5``."""
    config = client_config(CONTAINER_CERT_DIR, CONTAINER_IDENTITY, CONTAINER_CONNECT)
    return render_json5(config, CLIENT_HEADER)
