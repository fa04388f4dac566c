"""The generated tables of ``docs/scenarios.md``: every scenario field, the recorded signals,
the world tolerances and the robustness judgements.

Regenerate them with ``python -m comanip.services.lab.scenario_docs --write-docs
docs/scenarios.md``; a test fails when the file is stale.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import types
import typing
from collections.abc import Callable, Iterator
from typing import Any, Literal, NamedTuple, get_args, get_origin

import annotated_types
from pydantic import BaseModel

from comanip.errors import ParameterError
from comanip.scenario import Scenario
from comanip.scenario_toml import dump_scenario as dump_scenario
from comanip.scenario_toml import load_scenario as load_scenario
from comanip.scenario_toml import parse_scenario as parse_scenario
from comanip.scenario_toml import save_scenario as save_scenario

from .recording import COMPENSATION_SIGNALS, ROBOT_SIGNALS, SignalSpec
from .world_tolerances import tolerances_markdown


class FieldDoc(NamedTuple):
    """One row of the field table: a dotted TOML path and what it means."""

    path: str  # e.g. "surface.angle_deg"
    type: str
    default: str
    unit: str
    valid: str
    meaning: str


_UNIT = re.compile(r"\[([^\[\]]*)\]")
_BOUNDS = (
    (annotated_types.Gt, "gt", ">"),
    (annotated_types.Ge, "ge", "≥"),
    (annotated_types.Lt, "lt", "<"),
    (annotated_types.Le, "le", "≤"),
)


def _type_name(annotation: Any) -> str:
    origin = get_origin(annotation)
    args = get_args(annotation)
    if origin is Literal:
        return "one of " + ", ".join(f"`{arg}`" for arg in args)
    if origin is tuple:
        return f"float[{len(args)}]" if all(arg is float for arg in args) else "tuple"
    if origin in (typing.Union, types.UnionType):
        return " or ".join("none" if arg is type(None) else _type_name(arg) for arg in args)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return f"table ({annotation.__name__})"
    return getattr(annotation, "__name__", str(annotation))


def _format_value(value: Any) -> str:
    if value is None:
        return "none (omit)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_format_value(item) for item in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, BaseModel):
        return "see below"
    return str(value)


def _valid(metadata: list[Any]) -> str:
    parts = []
    for item in metadata:
        for kind, attribute, symbol in _BOUNDS:
            if isinstance(item, kind):
                parts.append(f"{symbol} {_format_value(getattr(item, attribute))}")
    return ", ".join(parts) or "—"


def _cell(text: str) -> str:
    return " ".join(text.replace("|", "\\|").split())


def _walk(model: BaseModel, prefix: str) -> Iterator[FieldDoc]:
    for name, info in type(model).model_fields.items():
        path = f"{prefix}{name}"
        description = info.description or ""
        units = _UNIT.findall(description)
        value = getattr(model, name)
        yield FieldDoc(
            path=path,
            type=_type_name(info.annotation),
            default=_format_value(value),
            unit=units[-1] if units else "—",
            valid=_valid(info.metadata),
            meaning=description,
        )
        if isinstance(value, BaseModel):
            yield from _walk(value, f"{path}.")


def scenario_fields() -> list[FieldDoc]:
    """Every field of :class:`~comanip.scenario.Scenario`, nested ones included, in order.

    Defaults are those of ``Scenario()``: a nested field's default is its value in its parent's
    default (e.g. ``tool.handle_sensor_mount.xyz``), not the bare model's.
    """
    return list(_walk(Scenario(), ""))


def scenario_fields_markdown() -> str:
    """The field table of ``docs/scenarios.md`` (GitHub markdown)."""
    lines = [
        "| field | type | default | unit | valid | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for row in scenario_fields():
        cells = (f"`{row.path}`", row.type, row.default, row.unit, row.valid, row.meaning)
        lines.append("| " + " | ".join(_cell(cell) for cell in cells) + " |")
    return "\n".join(lines) + "\n"


def signals_markdown(signals: tuple[SignalSpec, ...]) -> str:
    """A table of recorded columns: name, CSV columns, unit, meaning."""
    lines = ["| column | CSV columns | unit | meaning |", "|---|---|---|---|"]
    for spec in signals:
        if spec.width == 0:
            csv = f"`{spec.name}`"
        elif spec.width == 3:
            csv = f"`{spec.name}_x, {spec.name}_y, {spec.name}_z`"
        else:
            csv = f"`{spec.name}_0 … {spec.name}_{spec.width - 1}`"
        cells = (f"`{spec.name}`", csv, spec.unit, spec.meaning)
        lines.append("| " + " | ".join(_cell(cell) for cell in cells) + " |")
    return "\n".join(lines) + "\n"


def _robot_signals_markdown() -> str:
    return signals_markdown(ROBOT_SIGNALS)


def _compensation_signals_markdown() -> str:
    return signals_markdown(COMPENSATION_SIGNALS)


def _judgements_markdown() -> str:
    # Imported here: the robustness module reads the report's bars, which read this module.
    from .judgements import judgements_markdown

    return judgements_markdown()


#: Generated blocks of docs/scenarios.md: marker name → generator.
GENERATED_BLOCKS: dict[str, Callable[[], str]] = {
    "scenario-fields": scenario_fields_markdown,
    "robot-signals": _robot_signals_markdown,
    "compensation-signals": _compensation_signals_markdown,
    "world-tolerances": tolerances_markdown,
    "robustness-judgements": _judgements_markdown,
}


def _markers(block: str) -> tuple[str, str]:
    return f"<!-- BEGIN GENERATED {block} -->\n", f"<!-- END GENERATED {block} -->"


def generated_block(text: str, block: str) -> str:
    """The content between the markers of ``block`` in ``text``.

    Raises:
        ParameterError: If the markers are missing.
    """
    begin, end = _markers(block)
    start = text.find(begin)
    stop = text.find(end, start + len(begin))
    if start < 0 or stop < 0:
        raise ParameterError(f"no generated block {block!r} (markers {begin.strip()} … {end})")
    return text[start + len(begin) : stop]


def update_docs(text: str) -> str:
    """``text`` with every generated block replaced by its generator's current output."""
    for block, generate in GENERATED_BLOCKS.items():
        old = generated_block(text, block)
        begin, end = _markers(block)
        text = text.replace(begin + old + end, begin + generate() + end)
    return text


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--write-docs FILE`` regenerates its tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument(
        "--write-docs", type=pathlib.Path, required=True, help="regenerate this markdown file"
    )
    args = parser.parse_args(argv)
    args.write_docs.write_text(update_docs(args.write_docs.read_text(encoding="utf-8")))


if __name__ == "__main__":
    main()
