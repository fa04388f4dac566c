"""docs/interfaces.md lists every setting of every service, with its default.

A field added to a service's settings without a line in the docs fails here: labs configure
the stack from that page and the config/*.toml files, not from the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from comanip.services.controller.__main__ import ControllerSettings
from comanip.services.controller.core import ControllerConfig
from comanip.services.runtime import ServiceSettings
from comanip.services.safety.__main__ import SafetySettings
from comanip.services.safety.core import SafetyConfig
from comanip.services.sensor_io.__main__ import SensorIOSettings
from comanip.services.sensor_io.config import SensorIOConfig
from comanip.services.sim.__main__ import SimSettings
from comanip.services.ur_bridge.__main__ import UrBridgeSettings
from pydantic import BaseModel

DOC = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"

#: The model, and the fields documented elsewhere (the common ones in running.md, the tool
#: description and the region in scenarios.md).
MODELS: list[tuple[type[BaseModel], frozenset[str]]] = [
    (ControllerSettings, frozenset(ServiceSettings.model_fields)),
    (ControllerConfig, frozenset({"tool"})),
    (SafetySettings, frozenset(ServiceSettings.model_fields)),
    (SafetyConfig, frozenset({"tool"})),
    (SensorIOSettings, frozenset(ServiceSettings.model_fields)),
    (SensorIOConfig, frozenset({"tool"})),
    (SimSettings, frozenset(ServiceSettings.model_fields)),
    (UrBridgeSettings, frozenset(ServiceSettings.model_fields)),
]


def _rows(text: str) -> dict[str, str]:
    """Every table row of the page: field name -> the row's default cell."""
    rows: dict[str, str] = {}
    for match in re.finditer(r"^\| `([A-Za-z_][A-Za-z0-9_]*)` \| ([^|]*) \|", text, re.M):
        rows.setdefault(match.group(1), match.group(2).strip())
    return rows


@pytest.mark.parametrize(("model", "elsewhere"), MODELS, ids=[m.__name__ for m, _ in MODELS])
def test_every_setting_is_documented(model: type[BaseModel], elsewhere: frozenset[str]) -> None:
    rows = _rows(DOC.read_text(encoding="utf-8"))
    missing = [name for name in model.model_fields if name not in elsewhere and name not in rows]
    assert not missing, f"{model.__name__}: not in docs/interfaces.md: {missing}"


def test_documented_numeric_defaults_are_the_code_s() -> None:
    rows = _rows(DOC.read_text(encoding="utf-8"))
    for model, elsewhere in MODELS:
        for name, field in model.model_fields.items():
            default = field.default
            if name in elsewhere or type(default) not in (int, float) or name not in rows:
                continue
            cell = rows[name].strip("`")
            assert float(cell) == pytest.approx(default), f"{model.__name__}.{name}: {cell}"
