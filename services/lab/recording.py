"""A columnar store of the signals an experiment records each robot tick, and its files.

The runner calls :meth:`Recording.append` once per robot tick with the time and every column;
the first call fixes the columns and their widths (a scalar, or a vector of fixed length), every
later call must give the same columns with the same widths. :meth:`Recording.column` returns a
column as a numpy array, (N,) for a scalar and (N, k) for a k-vector.

Files of one run, in one directory:

* ``signals.csv``: one row per tick, one header line. A 3-vector ``name`` becomes the three
  columns ``name_x, name_y, name_z``, any other k-vector ``name_0 … name_{k-1}``; a boolean is
  written as 0/1 and a missing value as ``nan``. :meth:`Recording.load` groups the columns back,
  which is why a column's own name may not end in ``_x``, ``_y``, ``_z`` or ``_<digits>``.
* ``metrics.json``: the numbers of the experiment (:mod:`.json_files`).

The columns the runner records are :data:`ROBOT_SIGNALS` and :data:`COMPENSATION_SIGNALS`; they
are listed in ``docs/scenarios.md`` (section "Recorded signals"), generated from these tuples.
Experiment 1 also writes ``tool_params.json`` (:data:`TOOL_PARAMS_FILE`): ``{"identified": …,
"true": …}``, each :meth:`comanip.tool_params.ToolParams.to_dict`.
"""

from __future__ import annotations

import pathlib
import re
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray
from comanip.errors import ParameterError, ShapeError

#: File name of the recorded signals in a run directory.
SIGNALS_FILE = "signals.csv"

#: Name of the time column, required in every recording [s].
TIME_COLUMN = "t"

#: Significant digits written to ``signals.csv``: 1 µm in 1 km, far below any signal's noise.
CSV_SIGNIFICANT_DIGITS = 12

#: File name of the identified vs true tool parameters of experiment 1.
TOOL_PARAMS_FILE = "tool_params.json"


class SignalSpec(NamedTuple):
    """One column the runner records: its name, width (0: scalar), unit and meaning."""

    name: str
    width: int
    unit: str
    meaning: str


#: Columns recorded each robot tick in experiments 2–4 (and 1, where they apply).
ROBOT_SIGNALS: tuple[SignalSpec, ...] = (
    SignalSpec("t", 0, "s", "Time of the robot tick (the sim's clock)."),
    SignalSpec("q", 6, "rad", "Joint positions."),
    SignalSpec("qd", 6, "rad/s", "Joint velocities, measured."),
    SignalSpec("qd_cmd", 6, "rad/s", "Joint velocity command in force at the tick."),
    SignalSpec("p_contact", 3, "m", "True contact point (the tool tip {C2}), world."),
    SignalSpec("tool_axis", 3, "-", "True z axis of sensor II (sensor toward tip), world, unit."),
    SignalSpec("f_contact", 3, "N", "True contact force of the surface on the tool, world."),
    SignalSpec("in_contact", 0, "0/1", "True contact (the sim's truth)."),
    SignalSpec(
        "surface_normal",
        3,
        "-",
        "True unit normal out of the surface at (or nearest to) the contact point, world; "
        "NaN without a surface.",
    ),
    SignalSpec(
        "f_tool_est", 3, "N", "Compensated, filtered tool force, world (sensor_io's output)."
    ),
    SignalSpec("normal_est", 3, "-", "Estimated contact normal n of Eq. 28; NaN when none."),
    SignalSpec("f_handle_est", 6, "N, N·m", "Compensated handle wrench [f; τ], world."),
    SignalSpec(
        "f_handle_true", 6, "N, N·m", "The operator's applied wrench at sensor I, world (truth)."
    ),
    SignalSpec("target", 3, "m", "The operator's target, world; NaN when the hand is off."),
    SignalSpec("W", 6, "-", "Weights w₁…w₆ of Eq. 33 from the safety service."),
    SignalSpec("signed_distance", 0, "m", "Safety's signed distance to the region; NaN: none."),
    SignalSpec(
        "tool_angle_est", 0, "rad", "Safety's tool angle to the estimated normal; NaN: none."
    ),
    SignalSpec(
        "edge_weight", 0, "-", "Safety's w_edge, in W (1: no workspace edge felt); NaN: none."
    ),
)

#: Columns recorded each sample of the calibration pose sequence of experiment 1.
COMPENSATION_SIGNALS: tuple[SignalSpec, ...] = (
    SignalSpec("t", 0, "s", "Time of the sample."),
    SignalSpec("R_world_tool_sensor", 9, "-", "R_world_S2 of sensor II, row-major."),
    SignalSpec("raw_tool", 6, "N, N·m", "Raw reading of sensor II [f; τ], sensor frame."),
    SignalSpec("comp_tool", 6, "N, N·m", "The same, compensated with the identified parameters."),
    SignalSpec(
        "true_contact", 6, "N, N·m", "True contact wrench, sensor frame (zeros: no contact)."
    ),
)

_AXIS_SUFFIXES = ("x", "y", "z")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_RESERVED_SUFFIX = re.compile(r"_(x|y|z|\d+)$")
_INDEX_SUFFIX = re.compile(r"^(?P<base>.+)_(?P<index>\d+)$")
_AXIS_SUFFIX = re.compile(r"^(?P<base>.+)_(?P<axis>[xyz])$")


def _check_name(name: str) -> None:
    if not _NAME.match(name):
        raise ParameterError(
            f"column {name!r}: a name must start with a letter and hold only letters, "
            "digits and '_'"
        )
    if _RESERVED_SUFFIX.search(name):
        raise ParameterError(
            f"column {name!r}: a name may not end in _x, _y, _z or _<digits>, which "
            f"{SIGNALS_FILE} uses for the components of vector columns"
        )


def _expand(name: str, width: int) -> list[str]:
    """CSV header names of a column of ``width`` (0: scalar)."""
    if width == 0:
        return [name]
    if width == len(_AXIS_SUFFIXES):
        return [f"{name}_{axis}" for axis in _AXIS_SUFFIXES]
    return [f"{name}_{i}" for i in range(width)]


def _group_header(header: Sequence[str]) -> list[tuple[str, int]]:
    """Inverse of :func:`_expand` over a whole header: (name, width) per column, in order."""
    columns: list[tuple[str, int]] = []
    i = 0
    while i < len(header):
        field = header[i]
        axis = _AXIS_SUFFIX.match(field)
        index = _INDEX_SUFFIX.match(field)
        if axis and axis["axis"] == "x":
            base = axis["base"]
            if list(header[i : i + 3]) != _expand(base, 3):
                raise ShapeError(f"{SIGNALS_FILE}: {field!r} is not followed by {base}_y, {base}_z")
            columns.append((base, 3))
            i += 3
        elif index and index["index"] == "0":
            base = index["base"]
            width = 0
            while i + width < len(header) and header[i + width] == f"{base}_{width}":
                width += 1
            columns.append((base, width))
            i += width
        elif axis or index:
            raise ShapeError(f"{SIGNALS_FILE}: component {field!r} without its first component")
        else:
            columns.append((field, 0))
            i += 1
    return columns


class Recording:
    """Named signals appended once per tick; every column has one value per tick.

    Example:
        >>> rec = Recording()
        >>> rec.append(t=0.0, q=[0.0] * 6, in_contact=False)
        >>> rec.append(t=0.008, q=[0.1] * 6, in_contact=True)
        >>> rec.column("q").shape
        (2, 6)
    """

    def __init__(self) -> None:
        """An empty recording; the first :meth:`append` fixes its columns."""
        self._widths: dict[str, int] = {}
        self._rows: dict[str, list[FloatArray]] = {}
        self._cache: dict[str, FloatArray] = {}

    @classmethod
    def from_columns(cls, columns: Mapping[str, npt.ArrayLike]) -> Recording:
        """A recording from whole columns: (N,) arrays for scalars, (N, k) for vectors.

        Raises:
            ParameterError: If ``t`` is missing or a name is not allowed.
            ShapeError: If the columns differ in length or have more than two dimensions.
        """
        # Copies: the recording must not change when the caller's arrays do.
        arrays = {name: np.array(value, dtype=np.float64) for name, value in columns.items()}
        if TIME_COLUMN not in arrays:
            raise ParameterError(f"a recording needs the time column {TIME_COLUMN!r}")
        lengths = {name: arr.shape[0] if arr.ndim else -1 for name, arr in arrays.items()}
        n = lengths[TIME_COLUMN]
        for name, arr in arrays.items():
            if arr.ndim not in (1, 2) or lengths[name] != n or (arr.ndim == 2 and not arr.shape[1]):
                raise ShapeError(
                    f"column {name!r}: expected shape ({n},) or ({n}, k) like {TIME_COLUMN!r}, "
                    f"got {arr.shape}"
                )
        rec = cls()
        for name, arr in arrays.items():
            _check_name(name)
            rec._widths[name] = 0 if arr.ndim == 1 else arr.shape[1]
            rec._rows[name] = list(arr)
        return rec

    def append(self, t: float, **columns: float | bool | npt.ArrayLike) -> None:
        """Add one tick.

        Args:
            t: Time of the tick [s].
            **columns: Every column of the recording: a float or bool, or a fixed-length vector
                (NaN allowed, e.g. no normal out of contact).

        Raises:
            ParameterError: If the columns differ from those of the first tick, or a name is not
                allowed (see the module docstring).
            ShapeError: If a value is not a number or not of the column's width.
        """
        row: dict[str, FloatArray] = {TIME_COLUMN: np.asarray(float(t), dtype=np.float64)}
        for name, value in columns.items():
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ShapeError(f"column {name!r}: not a number or vector ({exc})") from exc
            if arr.ndim > 1:
                raise ShapeError(f"column {name!r}: expected a scalar or vector, got {arr.shape}")
            row[name] = arr
        if not self._widths:
            for name in row:
                _check_name(name)
            self._widths = {name: (arr.shape[0] if arr.ndim else 0) for name, arr in row.items()}
            self._rows = {name: [] for name in row}
        elif row.keys() != self._widths.keys():
            missing = sorted(self._widths.keys() - row.keys())
            unknown = sorted(row.keys() - self._widths.keys())
            raise ParameterError(
                f"tick {len(self)}: columns differ from the first tick's; "
                f"missing {missing}, unknown {unknown}"
            )
        for name, arr in row.items():
            width = arr.shape[0] if arr.ndim else 0
            if width != self._widths[name]:
                raise ShapeError(
                    f"column {name!r}: expected width {self._widths[name]} (0: scalar), got {width}"
                )
        for name, arr in row.items():
            self._rows[name].append(arr)
        self._cache.clear()

    def __len__(self) -> int:
        """Number of ticks."""
        return len(self._rows[TIME_COLUMN]) if self._rows else 0

    @property
    def names(self) -> tuple[str, ...]:
        """Column names in the order of the first tick."""
        return tuple(self._widths)

    def width(self, name: str) -> int:
        """Width of a column: 0 for a scalar, k for a k-vector."""
        self._require(name)
        return self._widths[name]

    def has(self, name: str) -> bool:
        """Whether the recording has the column ``name``."""
        return name in self._widths

    def _require(self, name: str) -> None:
        if name not in self._widths:
            known = ", ".join(self._widths) or "none (empty recording)"
            raise ParameterError(f"no column {name!r} in the recording; columns: {known}")

    def column(self, name: str) -> FloatArray:
        """A column as a read-only float array: (N,) for a scalar, (N, k) for a k-vector.

        Raises:
            ParameterError: If there is no such column.
        """
        self._require(name)
        if name not in self._cache:
            width = self._widths[name]
            rows = self._rows[name]
            shape = (len(rows), width) if width else (len(rows),)
            arr = np.array(rows, dtype=np.float64).reshape(shape)
            arr.setflags(write=False)
            self._cache[name] = arr
        return self._cache[name]

    @property
    def t(self) -> FloatArray:
        """The time column [s], shape (N,)."""
        return self.column(TIME_COLUMN)

    def save(self, directory: str | pathlib.Path) -> pathlib.Path:
        """Write ``signals.csv`` into ``directory`` (created if needed); returns its path.

        Raises:
            ParameterError: If the recording is empty (a ``ValueError``).
        """
        if not len(self):
            raise ParameterError("an empty recording has nothing to save")
        header: list[str] = []
        blocks: list[FloatArray] = []
        for name, width in self._widths.items():
            header.extend(_expand(name, width))
            arr = self.column(name)
            blocks.append(arr if width else arr[:, None])
        path = pathlib.Path(directory)
        path.mkdir(parents=True, exist_ok=True)
        target = path / SIGNALS_FILE
        np.savetxt(
            target,
            np.hstack(blocks),
            delimiter=",",
            header=",".join(header),
            comments="",
            fmt=f"%.{CSV_SIGNIFICANT_DIGITS}g",
        )
        return target

    @classmethod
    def load(cls, directory: str | pathlib.Path) -> Recording:
        """Read ``signals.csv`` from ``directory`` (inverse of :meth:`save`).

        Raises:
            FileNotFoundError: If there is no ``signals.csv``.
            ShapeError: If the header cannot be grouped into columns or a row has the wrong
                number of fields.
        """
        target = pathlib.Path(directory) / SIGNALS_FILE
        lines = target.read_text(encoding="utf-8").splitlines()
        if not lines:
            raise ShapeError(f"{target}: empty file, no header")
        header = [field.strip() for field in lines[0].split(",")]
        grouped = _group_header(header)
        body = [line for line in lines[1:] if line.strip()]
        try:
            data = np.loadtxt(body, delimiter=",", ndmin=2) if body else np.zeros((0, len(header)))
        except ValueError as exc:
            raise ShapeError(f"{target}: {exc}") from exc
        if data.shape[1] != len(header):
            raise ShapeError(f"{target}: {data.shape[1]} fields a row, header has {len(header)}")
        columns: dict[str, FloatArray] = {}
        start = 0
        for name, width in grouped:
            stop = start + max(width, 1)
            columns[name] = data[:, start:stop] if width else data[:, start]
            start = stop
        return cls.from_columns(columns)
