"""One helper that builds the ``zenoh.Config`` of every comanip process.

A service, the router, the launcher and the tests all configure Zenoh the same way: an optional
JSON5 file (the full Zenoh format, see Zenoh's ``DEFAULT_CONFIG.json5``) as the base, then the
few fields of :class:`ZenohSettings` written over it with ``Config.insert_json5``, then the
free-form ``extra`` overrides.

Defaults, chosen so that a laptop runs the whole stack with nothing configured and nothing is
reachable from the network:

=========  ========================  ========================  ============================
mode       connect (default)         listen (default)          used by
=========  ========================  ========================  ============================
client     ``tcp/127.0.0.1:7447``    nothing                   every service (the default)
peer       ``tcp/127.0.0.1:7447``    ``tcp/127.0.0.1:0``       tests, router-less setups
router     nothing                   ``tcp/127.0.0.1:7447``    ``comanip.services.runtime.router``
=========  ========================  ========================  ============================

Multicast scouting is off in every mode: processes find each other through the endpoints
above, never by multicast (which leaks across a lab network and is often blocked anyway). With
it off, Zenoh's scouting delay (up to 500 ms spent in ``zenoh.open``) is set to 0.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Final, Literal

import zenoh
from pydantic import BaseModel, ConfigDict, Field, field_validator

from comanip.errors import ParameterError

DEFAULT_ROUTER_ENDPOINT: Final = "tcp/127.0.0.1:7447"
"""Where the comanip router listens and the services connect by default (loopback only)."""

DEFAULT_PEER_LISTEN: Final = "tcp/127.0.0.1:0"
"""A peer's default listener: loopback, a port chosen by the OS."""

DEFAULT_CONNECT_TIMEOUT: Final = 10.0
"""How long a client waits for its router when it opens its session, in [s]."""

ZenohMode = Literal["peer", "client", "router"]

_MS_PER_S: Final = 1000.0


class ZenohSettings(BaseModel):
    """How one process joins the Zenoh network.

    ``connect`` and ``listen`` left at None take the default of the mode (module docstring) when
    there is no ``config_file``, and the file's value when there is one; a tuple, even an empty
    one, always wins.

    Attributes:
        mode: Zenoh mode of the session: ``"client"`` (talks only to its router), ``"peer"``
            (talks to the peers it is connected to), ``"router"`` (routes for the others).
        connect: Endpoints to connect to, e.g. ``("tcp/10.0.0.2:7447",)``.
        listen: Endpoints to listen on, e.g. ``("tcp/0.0.0.0:7447",)``.
        multicast_scouting: Enable UDP multicast scouting (off: discovery by endpoints only).
        connect_timeout: Client mode only: how long opening the session waits for a router
            before it fails, in [s]; None keeps Zenoh's default (fail at once).
        config_file: A Zenoh JSON5 configuration file used as the base, or None.
        extra: Zenoh config paths and their values written last, e.g.
            ``{"transport/unicast/lowlatency": True}``; each value is JSON-encoded.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    mode: ZenohMode = Field("client", description="Zenoh mode: client, peer or router.")
    connect: tuple[str, ...] | None = Field(
        None, description="Endpoints to connect to; None: the mode's default or the file's."
    )
    listen: tuple[str, ...] | None = Field(
        None, description="Endpoints to listen on; None: the mode's default or the file's."
    )
    multicast_scouting: bool = Field(False, description="Enable UDP multicast scouting.")
    connect_timeout: float | None = Field(
        DEFAULT_CONNECT_TIMEOUT,
        gt=0.0,
        description="Client mode: how long opening waits for the router [s].",
    )
    config_file: Path | None = Field(None, description="Zenoh JSON5 config file used as base.")
    extra: dict[str, Any] = Field(
        default_factory=dict, description="Zenoh config path -> value, written last."
    )

    @field_validator("connect", "listen")
    @classmethod
    def _check_endpoints(cls, value: tuple[str, ...] | None) -> tuple[str, ...] | None:
        for endpoint in value or ():
            protocol, _, address = endpoint.partition("/")
            if not protocol or not address:
                raise ValueError(
                    f"{endpoint!r} is not a Zenoh endpoint (expected <protocol>/<address>, "
                    "e.g. 'tcp/127.0.0.1:7447')"
                )
        return value

    def resolved_connect(self) -> tuple[str, ...] | None:
        """The connect endpoints written into the config, or None to leave the base's."""
        if self.connect is not None or self.config_file is not None:
            return self.connect
        return () if self.mode == "router" else (DEFAULT_ROUTER_ENDPOINT,)

    def resolved_listen(self) -> tuple[str, ...] | None:
        """The listen endpoints written into the config, or None to leave the base's."""
        if self.listen is not None or self.config_file is not None:
            return self.listen
        return {
            "router": (DEFAULT_ROUTER_ENDPOINT,),
            "peer": (DEFAULT_PEER_LISTEN,),
            "client": (),
        }[self.mode]


def make_config(settings: ZenohSettings) -> zenoh.Config:
    """Build the Zenoh configuration of one process.

    Args:
        settings: Mode, endpoints, scouting, optional base file and extra overrides.

    Returns:
        A fresh ``zenoh.Config``, ready for ``zenoh.open``.

    Raises:
        ParameterError: If the file cannot be read or Zenoh rejects a value (the message
            names the config path).
    """
    if settings.config_file is not None:
        try:
            conf = zenoh.Config.from_file(str(settings.config_file))
        except (zenoh.ZError, OSError) as exc:
            raise ParameterError(
                f"zenoh.config_file: cannot load {settings.config_file}: {exc}"
            ) from None
    else:
        conf = zenoh.Config()
    _insert(conf, "mode", settings.mode)
    _insert(conf, "scouting/multicast/enabled", settings.multicast_scouting)
    if not settings.multicast_scouting:
        # Zenoh waits up to 500 ms in open() for scouting answers; without multicast none come.
        _insert(conf, "scouting/delay", 0)
    connect = settings.resolved_connect()
    if connect is not None:
        _insert(conf, "connect/endpoints", list(connect))
    listen = settings.resolved_listen()
    if listen is not None:
        _insert(conf, "listen/endpoints", list(listen))
    if settings.mode == "client" and settings.connect_timeout is not None:
        _insert(conf, "connect/timeout_ms", round(settings.connect_timeout * _MS_PER_S))
    for path, value in settings.extra.items():
        _insert(conf, path, value)
    return conf


def client_config(endpoint: str) -> zenoh.Config:
    """The config of a client of the router at ``endpoint``, all else the defaults: how the
    experiments, benches and commands join a stack they started or were pointed at."""
    return make_config(ZenohSettings(mode="client", connect=(endpoint,)))


def _insert(conf: zenoh.Config, path: str, value: Any) -> None:
    try:
        conf.insert_json5(path, json.dumps(value))
    except (zenoh.ZError, TypeError, ValueError) as exc:
        raise ParameterError(f"zenoh config {path!r} = {value!r} rejected: {exc}") from None
