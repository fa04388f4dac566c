"""JSON files of a run: ``metrics.json`` and the others, with NaN and ±inf written as null.

JSON has no NaN, so every non-finite float is written as ``null`` and its dotted path listed
under the key :data:`NONFINITE_KEY` (e.g. ``"settle_time_s"`` when the run never settled);
:func:`read_metrics` turns them back into NaN.
"""

from __future__ import annotations

import json
import math
import pathlib
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from comanip.errors import ParameterError

#: File name of the experiment's numbers in a run directory.
METRICS_FILE = "metrics.json"

#: Key of ``metrics.json`` listing the dotted paths of values that were not finite (now null).
NONFINITE_KEY = "nonfinite_written_as_null"


def _sanitize(value: Any, path: str, nonfinite: list[str]) -> Any:
    """JSON-ready copy of ``value``: numpy to Python, non-finite floats to None (path noted)."""
    if isinstance(value, Mapping):
        return {
            str(key): _sanitize(item, f"{path}.{key}" if path else str(key), nonfinite)
            for key, item in value.items()
        }
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return [_sanitize(item, f"{path}[{i}]", nonfinite) for i, item in enumerate(value)]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        number = float(value)
        if not math.isfinite(number):
            nonfinite.append(path)
            return None
        return number
    if value is None or isinstance(value, str):
        return value
    raise ParameterError(f"{path}: cannot write a {type(value).__name__} to JSON")


def write_json(target: str | pathlib.Path, data: Mapping[str, Any]) -> list[str]:
    """Write ``data`` as indented JSON with NaN and ±inf replaced by ``null``.

    Args:
        target: File to write (its directory is created if needed).
        data: Nested mappings, lists, numpy arrays, numbers, bools, strings and None.

    Returns:
        The dotted paths (``"a.b[2]"``) of the values written as null because not finite; if any,
        they are also stored in the file under :data:`NONFINITE_KEY`.

    Raises:
        ParameterError: If a value has a type JSON cannot hold, or ``data`` already uses the key
            :data:`NONFINITE_KEY`.
    """
    if NONFINITE_KEY in data:
        raise ParameterError(f"the key {NONFINITE_KEY!r} is reserved")
    nonfinite: list[str] = []
    clean = _sanitize(data, "", nonfinite)
    if nonfinite:
        clean[NONFINITE_KEY] = nonfinite
    path = pathlib.Path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(clean, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return nonfinite


def write_metrics(directory: str | pathlib.Path, metrics: Mapping[str, Any]) -> list[str]:
    """Write ``metrics.json`` into ``directory``; see :func:`write_json` for NaN handling.

    Returns:
        The dotted paths of the values written as null.
    """
    return write_json(pathlib.Path(directory) / METRICS_FILE, metrics)


def read_metrics(directory: str | pathlib.Path) -> dict[str, Any]:
    """Read ``metrics.json`` back; the nulls listed under :data:`NONFINITE_KEY` become NaN."""
    data: dict[str, Any] = json.loads(
        (pathlib.Path(directory) / METRICS_FILE).read_text(encoding="utf-8")
    )
    for dotted in data.pop(NONFINITE_KEY, []):
        _set_nan(data, dotted)
    return data


_PATH_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _set_nan(data: Any, dotted: str) -> None:
    parts: list[str | int] = [
        key if key else int(index) for key, index in _PATH_PART.findall(dotted)
    ]
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = math.nan
