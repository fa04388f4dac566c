"""The command-line entry of every service: settings, logging, signals, then ``main()``."""

from __future__ import annotations

import gc
import threading
from collections.abc import Callable
from typing import TypeVar

import zenoh

from comanip.keys import Service

from .process import configure_logging, stop_on_signal
from .settings import ServiceSettings, load_settings, parse_service_args
from .zenoh_config import make_config

S = TypeVar("S", bound=ServiceSettings)


def run_service(
    settings_cls: type[S],
    service: Service,
    main: Callable[[zenoh.Config, S, threading.Event], None],
) -> None:
    """Load ``--config`` (environment over file over defaults), set up logging, and run
    ``main(conf, settings, stop)`` with SIGINT/SIGTERM setting ``stop``. The signal handlers are
    installed before ``zenoh.open``, so a signal during start-up ends the service cleanly too."""
    settings = load_settings(settings_cls, parse_service_args(service).config)
    configure_logging(settings.log_level)
    freeze_imports()
    with stop_on_signal(threading.Event()) as stop:
        main(make_config(settings.zenoh), settings, stop)


def freeze_imports() -> None:
    """Exclude every object alive now from the cyclic garbage collector's passes (``gc.freeze``).

    By the time a service starts, its imports (numpy, Pinocchio, MuJoCo, pydantic, Zenoh and,
    in the controller, numba) have made 50 000 to 130 000 objects that live as long as the
    process. A full collection walks all of them with the GIL held, stopping every thread of
    the service: 10 ms without numba, 35 ms with it on the development machine, several robot
    periods. Frozen, they are skipped (the same collection right after takes under 0.1 ms), and
    only what the service allocates afterwards is collected.
    """
    gc.collect()
    gc.freeze()
