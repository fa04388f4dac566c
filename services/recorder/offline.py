"""A service's logic run offline against a recording: what sensor_io would have published.

:func:`rerun_sensor_io` feeds a recording's raw wrenches and robot states to a fresh
:class:`~comanip.services.sensor_io.core.SensorIOLogic` and returns the compensated wrenches it
answers with. sensor_io takes raw readings and states on separate Zenoh callbacks, so the order
in which it *processed* them is not always the order in which the recorder received them: a
state may be handled before a reading that arrived just ahead of it. Its published wrenches
say which reading each answer held (``stamp`` is the raw reading's stamp), and with
``order="published"`` (the default) the rerun processes the inputs in that same order: with
the run's own settings and parameters it reproduces the recorded ``ft/*/wrench`` messages bit
for bit, and with another filter cut-off (or other parameters) it shows what they would have
given on the very same inputs. ``order="received"`` feeds them in the recorder's order (for a
recording that holds no published wrenches).
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict, deque
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Literal

from comanip.codec import decode
from comanip.keys import Keys, Sensor
from comanip.messages import CompensatedWrench, RawWrench, RobotState
from comanip.tool_params import ToolParams

from ..sensor_io.config import SensorIOConfig
from ..sensor_io.core import SensorIOLogic
from ..sensor_io.params import load_params_file
from .mcap_reader import RecordedMessage

Order = Literal["published", "received"]


def sensor_io_from_run(workdir: Path) -> tuple[SensorIOConfig, dict[Sensor, ToolParams]]:
    """The config and parameters sensor_io ran with, from a run's ``sensor_io.json`` (written
    by the launcher) and the parameter file it names."""
    settings = json.loads((workdir / "sensor_io.json").read_text())
    config = SensorIOConfig.model_validate({**settings["sensors"], "clock": settings["mode"]})
    return config, load_params_file(Path(settings["params_file"]))


def _answers(
    messages: list[RecordedMessage], keys: Keys
) -> dict[float, deque[dict[Sensor, float]]]:
    """Per state stamp, each answer sensor_io published: the raw stamp of each sensor's wrench."""
    wrench_keys = {keys.ft_wrench(s): s for s in Sensor}
    answers: dict[float, list[dict[Sensor, float]]] = defaultdict(list)
    for message in messages:
        sensor = wrench_keys.get(message.key)
        if sensor is None:
            continue
        wrench = decode(message.payload, CompensatedWrench)
        rows = answers[wrench.state_stamp]
        if not rows or sensor in rows[-1]:
            rows.append({})
        rows[-1][sensor] = wrench.stamp
    return {stamp: deque(rows) for stamp, rows in answers.items()}


def rerun_sensor_io(
    messages: Iterable[RecordedMessage],
    config: SensorIOConfig,
    params: Mapping[Sensor, ToolParams],
    keys: Keys | None = None,
    order: Order = "published",
) -> list[CompensatedWrench]:
    """Run sensor_io's logic on the raw wrenches and robot states of ``messages``.

    Args:
        messages: A recording's messages in receive order (other keys are skipped).
        config: sensor_io's settings (e.g. :func:`sensor_io_from_run`, with another
            ``filter_cutoff_hz``).
        params: The identified parameters of both sensors.
        keys: The robot's keys (default robot ``ur5``).
        order: ``published``: process readings and states in the order sensor_io did, as its
            recorded wrenches tell (a state it never answered while others of its stamp were
            answered, e.g. one sent before its subscription arrived, is skipped);
            ``received``: in the recorder's order.

    Returns:
        The compensated wrenches, in the order sensor_io would have published them.
    """
    keys = keys or Keys()
    recorded = list(messages)
    raw_keys = {keys.ft_raw(s): s for s in Sensor}
    logic = SensorIOLogic(config, params)
    answers = _answers(recorded, keys) if order == "published" else {}
    states = Counter(m.publish_time for m in recorded if m.key == keys.robot_state)
    pending: dict[Sensor, deque[tuple[RawWrench, float]]] = {s: deque() for s in Sensor}
    out: list[CompensatedWrench] = []
    for message in recorded:
        now = message.log_time * 1e-9
        sensor = raw_keys.get(message.key)
        if sensor is not None:
            raw = decode(message.payload, RawWrench)
            if order == "received":
                logic.update(raw, now)
            else:
                pending[sensor].append((raw, now))
            continue
        if message.key != keys.robot_state:
            continue
        state = decode(message.payload, RobotState)
        if order == "received":
            out.extend(logic.update(state, now))
            continue
        rows = answers.get(state.stamp)
        states[message.publish_time] -= 1
        if rows is not None and states[message.publish_time] >= len(rows):
            continue  # more states of this stamp left than answers: sensor_io missed this one
        answer = rows.popleft() if rows else {}
        for channel, queue in pending.items():
            last = answer.get(channel)
            while queue and (last is None or queue[0][0].stamp <= last):
                logic.update(*queue.popleft())
        out.extend(logic.update(state, now))
    return out
