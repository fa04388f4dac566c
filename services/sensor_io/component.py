"""sensor_io as a component: raw wrenches and robot state in, compensated wrenches out, no I/O.

:class:`SensorIOComponent` wraps :class:`.core.SensorIOLogic` (gravity, inertia, bias and
drift compensation, the filter) with what the service decides around it: it is *armed* only
with identified parameters (a ``params_file`` that may appear later and is then loaded on a
``comanip reset``), it latches ``ft_saturated_<sensor>`` on a reading near a sensor's range,
and it clears that latch on a reset. The service's own process (``__main__``) and the composed
deployment (:mod:`comanip.services.composed`) both run it.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Final

from comanip.keys import Keys, Sensor, Service
from comanip.messages import CompensatedWrench, Message, RawWrench, RobotState

from ..runtime.component import Faults
from ..runtime.faults import Arming
from .config import SensorIOConfig
from .core import SensorIOLogic
from .params import ParameterFile

log = logging.getLogger("comanip.sensor_io")


class SensorIOComponent:
    """sensor_io's step: one raw wrench or state in, the compensated wrenches it releases out.

    Args:
        config: Filter, thresholds, tool description; ``config.clock`` is the deployment's mode.
        params_file: The identified parameters (``comanip calibrate`` writes them), or None.
        endpoint: The router's endpoint, for the advice when the file is missing.
    """

    service: Final = Service.SENSOR_IO

    def __init__(self, config: SensorIOConfig, params_file: Path | None, endpoint: str) -> None:
        self._fault_fraction = config.fault_fraction
        self.params_file = ParameterFile(params_file, endpoint)
        params = self.params_file.at_start()
        if params is None:
            log.warning("not armed, no wrench is published: %s", self.params_file.reason)
        else:
            log.info("parameters from %s: armed", self.params_file.path)
        self.logic = SensorIOLogic(config, params)

    def inputs(self, keys: Keys) -> list[tuple[str, type[Message]]]:
        """The robot state; the raw readings come from its sources (``sources.py``)."""
        return [(keys.robot_state, RobotState)]

    def output_keys(self, keys: Keys) -> list[str]:
        return [keys.ft_wrench(s) for s in Sensor]

    def output_key(self, keys: Keys, msg: Message) -> str:
        assert isinstance(msg, CompensatedWrench)
        return keys.ft_wrench(msg.sensor)

    def arming(self, faults: Faults) -> Arming:
        """Armed once it has identified parameters; else why not."""
        del faults
        return Arming(self.logic.calibrated, self.params_file.reason)

    def still_faulty(self, code: str) -> bool:
        """A saturation latch clears on a reset (the next reading near the range latches it
        again)."""
        del code
        return False

    def on_reset(self, cleared: tuple[str, ...]) -> None:
        """A reset: forget the saturation latches it cleared, load a file that has appeared."""
        for sensor, channel in self.logic.channels.items():
            if f"ft_saturated_{sensor.value}" in cleared:
                channel.saturated = False
        loaded = self.params_file.at_reset()
        if loaded is not None:
            self.logic.set_params(loaded)
            log.warning("parameters from %s loaded on the reset: armed", self.params_file.path)
        elif not self.logic.calibrated:
            log.warning("still not armed: %s", self.params_file.reason)

    def step(
        self, msg: RawWrench | RobotState, t_receive: float, faults: Faults
    ) -> list[CompensatedWrench]:
        """Take one input; the wrenches to publish (on a state, once armed)."""
        logic = self.logic
        wrenches = logic.update(msg, t_receive)
        for wrench in wrenches:
            faults.count_output()
            if wrench.saturated:
                # A reading near the sensor's range: latched until a reset (design.md).
                faults.latch(
                    f"ft_saturated_{wrench.sensor}",
                    f"{wrench.sensor} sensor: a reading beyond "
                    f"{self._fault_fraction:.0%} of its range or flagged",
                )
        if isinstance(msg, RobotState):
            faults.set_input_ages(
                {
                    f"raw_{s.value}": t_receive - c.t_receive
                    for s, c in logic.channels.items()
                    if math.isfinite(c.t_receive)
                }
            )
        return wrenches
