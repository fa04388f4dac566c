"""Scenarios as TOML: the files a lab edits and every run writes beside its results.

TOML has no null, so a field that is None (e.g. ``operator.centre``: "the contact point at the
start") is left out, which reads back as its default None. The sim reads its scenario with
:func:`load_scenario`; the default scenarios of the experiments are
``comanip.services.lab.scenario_io``'s.
"""

from __future__ import annotations

import pathlib
import tomllib

import tomli_w
from pydantic import ValidationError

from comanip.errors import ParameterError
from comanip.scenario import Scenario


def dump_scenario(scenario: Scenario) -> str:
    """The scenario as TOML; fields that are None are left out (TOML has no null)."""
    return tomli_w.dumps(scenario.model_dump(mode="json", exclude_none=True))


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """A scenario from TOML text.

    Raises:
        ParameterError: If the text is not TOML or not a valid scenario; the message names
            ``source`` and, for a bad value, the field (e.g. ``surface.angle_deg``).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: not valid TOML: {exc}") from exc
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ParameterError(f"{source}: not a valid scenario: {exc}") from exc


def load_scenario(path: str | pathlib.Path) -> Scenario:
    """Read a scenario from a TOML file.

    Raises:
        FileNotFoundError: If there is no such file.
        ParameterError: See :func:`parse_scenario`; the message names the file.
    """
    file = pathlib.Path(path)
    return parse_scenario(file.read_text(encoding="utf-8"), str(file))


def save_scenario(scenario: Scenario, path: str | pathlib.Path) -> pathlib.Path:
    """Write :func:`dump_scenario` to ``path`` (its directory created if needed)."""
    file = pathlib.Path(path)
    file.parent.mkdir(parents=True, exist_ok=True)
    file.write_text(dump_scenario(scenario), encoding="utf-8")
    return file
