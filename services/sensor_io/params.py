"""sensor_io's parameter file: read at start if it is there, else at a reset once it is.

The file is the one ``comanip calibrate`` writes (``{"tool": {...}, "handle": {...}}``, each
:meth:`comanip.tool_params.ToolParams.to_dict`). sensor_io publishes wrenches only once it has
loaded one (docs/running.md, "Arming").
"""

from __future__ import annotations

import json
from pathlib import Path

from comanip.keys import Sensor
from comanip.tool_params import ToolParams

from .core import load_params


def read_params_file(path: Path) -> dict[str, object]:
    """The parameter document in ``path``.

    Raises:
        OSError: If it cannot be read.
        ValueError: If it is not a JSON object (``json.JSONDecodeError`` is a ValueError).
    """
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object with 'tool' and 'handle'")
    return data


def load_params_file(path: Path) -> dict[Sensor, ToolParams]:
    """The parameters per sensor in ``path`` (:func:`~.core.load_params` of its document).

    Raises:
        OSError, ValueError, KeyError: Unreadable, not JSON, or not parameters (a
            ``ParameterError`` is a ValueError).
    """
    return load_params(read_params_file(path))


class ParameterFile:
    """Where sensor_io's parameters come from, and why it has none yet.

    Args:
        path: The ``params_file`` setting; None: none is configured, so none ever comes.
        endpoint: The router sensor_io is a client of, for the hint in :attr:`reason`.

    Attributes:
        reason: Why there are no parameters yet and what brings them; empty once loaded.
    """

    def __init__(self, path: Path | None, endpoint: str) -> None:
        self.path = path
        self._endpoint = endpoint
        self.loaded = False
        if path is None:
            self.reason = "no params_file in sensor_io's settings: set one and restart sensor_io"
        else:
            self.reason = (
                f"no parameter file at {path} yet: comanip calibrate --connect {endpoint} "
                f"--out {path}, then comanip reset"
            )

    def at_start(self) -> dict[Sensor, ToolParams] | None:
        """The parameters if the file is there, else None (waited for).

        Raises:
            OSError, ValueError, KeyError: The file exists but is not a parameter file: a
                clear stop at start, before anything moves.
        """
        if self.path is None or not self.path.exists():
            return None
        return self._loaded(load_params_file(self.path))

    def at_reset(self) -> dict[Sensor, ToolParams] | None:
        """The parameters if they were not loaded yet and the file is there now, else None.

        A file that is there but not a parameter file is not loaded; :attr:`reason` says why.
        """
        if self.loaded or self.path is None or not self.path.exists():
            return None
        try:
            params = load_params_file(self.path)
        except (OSError, ValueError, KeyError) as exc:
            self.reason = f"{self.path} is not a parameter file ({exc}); calibrate again"
            return None
        return self._loaded(params)

    def _loaded(self, params: dict[Sensor, ToolParams]) -> dict[Sensor, ToolParams]:
        self.loaded, self.reason = True, ""
        return params
