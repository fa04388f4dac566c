"""Settings of ``comanip calibrate`` (``--config FILE``) and what they derive from a scenario."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from comanip.calibration import FitMethod, FitThresholds, SensorNoise
from comanip.errors import ComanipError
from comanip.keys import Sensor
from comanip.pose_plan import MotionLimits, WorkspaceLimits
from comanip.scenario import Scenario
from comanip.tool import ToolDescription


class DeclaredNoise(BaseModel):
    """The sensors' noise σ per reading; None: the scenario's sensor model."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    tool: SensorNoise | None = Field(None, description="Sensor II (tool).")
    handle: SensorNoise | None = Field(None, description="Sensor I (handle).")


class CalibrationConfig(BaseModel):
    """Settings of ``comanip calibrate`` (``--config FILE``, TOML or JSON; all optional)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    motion: MotionLimits = Field(default_factory=MotionLimits, description="Speeds, dwells.")
    workspace: WorkspaceLimits = Field(
        default_factory=WorkspaceLimits, description="Where the end structure may go."
    )
    fit: FitThresholds = Field(default_factory=FitThresholds, description="Refusal bounds.")
    noise: DeclaredNoise = Field(default_factory=DeclaredNoise, description="Declared σ.")
    tool: ToolDescription | None = Field(
        None,
        description="The end structure (masses, frames, k_s); None: the scenario's. Use the one "
        "the services run with.",
    )
    handle_method: FitMethod = Field(
        "full",
        description="Handle: full (its load too, as a real handle's mass is known to a "
        "tolerance) or offsets only (load from the tool description).",
    )
    state_timeout_s: float = Field(
        5.0, gt=0.0, description="connect: longest wait for the first robot state [s]."
    )
    liveliness_timeout_s: float = Field(
        2.0,
        gt=0.0,
        description="connect: longest wait for the controller's token query, and then for its "
        "status saying whether it is armed [s].",
    )


def load_config(path: Path | None) -> CalibrationConfig:
    """The settings in ``path`` (``.json``: JSON, else TOML), defaults for what it omits."""
    if path is None:
        return CalibrationConfig()
    text = path.read_text(encoding="utf-8")
    data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    return CalibrationConfig.model_validate(data)


def effective_scenario(scenario: Scenario, config: CalibrationConfig) -> Scenario:
    """The scenario with the config's tool description, if it gives one."""
    if config.tool is None:
        return scenario
    return scenario.model_copy(update={"tool": config.tool})


def declared_noise(scenario: Scenario, config: CalibrationConfig) -> dict[Sensor, SensorNoise]:
    """σ per sensor: the config's, else the scenario's sensor model (which must be > 0)."""
    models = {Sensor.TOOL: scenario.tool_sensor, Sensor.HANDLE: scenario.handle_sensor}
    out = {}
    for sensor in Sensor:
        declared = getattr(config.noise, sensor.value)
        if declared is None:
            model = models[sensor]
            if model.noise_force <= 0.0 or model.noise_torque <= 0.0:
                raise ComanipError(
                    f"{sensor.value} sensor: its noise must be declared > 0 (noise.{sensor.value} "
                    f"in --config, or the scenario's {sensor.value}_sensor.noise_*)"
                )
            declared = SensorNoise(force=model.noise_force, torque=model.noise_torque)
        out[sensor] = declared
    return out
