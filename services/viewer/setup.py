"""What the view knows of how the stack is set up: the safe region, θ_r, f_d and the surface.

None of it is in the messages: the region and θ_r are the safety service's settings, f_d the
controller's, the surface the sim's scenario. The view finds them

* live, by asking each service's ``config/<service>`` queryable (:func:`query_setup`): the
  settings in force; the sim answers with its scenario's path, read if this machine can; a
  view that hears no answer asks again every ``SETUP_RETRY_S``;
* for a recording, in the run folder beside it (:func:`setup_of_run_folder`): the launcher's
  ``safety.json``, ``controller.json`` and the run's ``scenario.toml``;
* from a scenario file (``comanip view --scenario FILE``, :func:`setup_of_scenario`): its task
  and surface, for what the two above do not give.

A setting that cannot be found stays None, and the view does not draw it.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Final

from comanip.keys import Keys, Service
from comanip.scenario import Region, Scenario
from comanip.scenario_surface import Surface

log = logging.getLogger("comanip.view")

QUERY_TIMEOUT_S: Final = 1.0
"""How long a live view waits for a service's settings [s]."""

SETUP_RETRY_S: Final = 5.0
"""A live view that found no settings asks again this often [s] (the stack may start later)."""

RUN_SCENARIO: Final = "scenario.toml"
"""The scenario file a run folder holds (``services.experiments.runner``)."""


@dataclass(frozen=True)
class StackSetup:
    """The settings the view draws; None where unknown.

    Attributes:
        region: The safe region y_r (safety's ``safety.region``), if one is set.
        theta_r: The cone's half-angle θ_r [rad] (safety's ``safety.theta_r_deg``).
        setpoint_N: The contact force setpoint f_d [N] (controller's ``control.setpoint_N``).
        surface: The sim's surface (its scenario's ``surface``).
        sources: Where the values came from, for people.
    """

    region: Region | None = None
    theta_r: float | None = None
    setpoint_N: float | None = None
    surface: Surface | None = None
    sources: tuple[str, ...] = ()

    def over(self, fallback: StackSetup) -> StackSetup:
        """This setup, with ``fallback``'s values where this one has none."""
        values = {}
        for f in fields(self):
            if f.name != "sources":
                own = getattr(self, f.name)
                values[f.name] = getattr(fallback, f.name) if own is None else own
        return replace(self, **values, sources=self.sources + fallback.sources)

    def is_empty(self) -> bool:
        """Nothing is known."""
        return all(getattr(self, f.name) is None for f in fields(self) if f.name != "sources")

    def describe(self) -> str:
        """One line: what is known, and from where."""
        names = [f.name for f in fields(self) if f.name != "sources"]
        known = [name for name in names if getattr(self, name) is not None]
        missing = [name for name in names if name not in known]
        text = f"known {', '.join(known) or 'nothing'}"
        if missing:
            text += f"; not found: {', '.join(missing)}"
        return text + (f" (from {', '.join(self.sources)})" if self.sources else "")


def setup_of_settings(
    safety: Mapping[str, Any] | None,
    controller: Mapping[str, Any] | None,
    sim: Mapping[str, Any] | None,
    source: str,
) -> StackSetup:
    """The setup in the services' settings (``model_dump(mode="json")`` maps, or the
    launcher's ``<service>.json``, which hold only what differs from the defaults)."""
    from ..controller.core import ControllerConfig
    from ..safety.core import SafetyConfig

    setup = StackSetup(sources=(source,))
    if safety is not None:
        config = SafetyConfig.model_validate(safety.get("safety", {}))
        region = config.region if config.region.type != "none" else None
        setup = replace(setup, region=region, theta_r=math.radians(config.theta_r_deg))
    if controller is not None:
        control = ControllerConfig.model_validate(controller.get("control", {}))
        setup = replace(setup, setpoint_N=control.setpoint_N)
    scenario_path = (sim or {}).get("scenario")
    if scenario_path:
        scenario = _read_scenario(Path(scenario_path))
        if scenario is not None:
            setup = replace(setup, surface=scenario.surface)
    return setup


def setup_of_scenario(scenario: Scenario, source: str) -> StackSetup:
    """The setup a scenario hands its services: its task's region, θ_r and f_d, its surface."""
    task = scenario.task
    region = task.region if task.region.type != "none" else None
    return StackSetup(
        region=region,
        theta_r=math.radians(task.theta_r_deg),
        setpoint_N=task.force_setpoint,
        surface=scenario.surface,
        sources=(source,),
    )


def setup_of_run_folder(folder: Path) -> StackSetup:
    """The setup of the run whose files are in ``folder`` (beside its ``run.mcap``)."""

    def settings(service: Service) -> dict[str, Any] | None:
        path = folder / f"{service.value}.json"
        try:
            loaded = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return loaded if isinstance(loaded, dict) else None

    sim = settings(Service.SIM) or {}
    if not sim.get("scenario") and (folder / RUN_SCENARIO).is_file():
        sim = {**sim, "scenario": str(folder / RUN_SCENARIO)}
    return setup_of_settings(
        settings(Service.SAFETY), settings(Service.CONTROLLER), sim, str(folder)
    )


def query_setup(session: Any, keys: Keys, timeout_s: float = QUERY_TIMEOUT_S) -> StackSetup:
    """The setup of the running stack, from its services' ``config/<service>`` queryables."""
    import msgpack

    answers: dict[Service, dict[str, Any]] = {}
    for service in (Service.SAFETY, Service.CONTROLLER, Service.SIM):
        for reply in session.get(keys.config(service), timeout=timeout_s):
            if reply.ok is not None:
                answer = msgpack.unpackb(reply.ok.payload.to_bytes())
                if isinstance(answer, dict):
                    answers[service] = answer
                break
    return setup_of_settings(
        answers.get(Service.SAFETY),
        answers.get(Service.CONTROLLER),
        answers.get(Service.SIM),
        f"{keys.prefix}/config/*",
    )


def _read_scenario(path: Path) -> Scenario | None:
    from comanip.errors import ParameterError
    from comanip.scenario_toml import load_scenario

    try:
        return load_scenario(path)
    except (OSError, ParameterError) as exc:
        log.info("the view draws no surface: cannot read the sim's scenario %s: %s", path, exc)
        return None
