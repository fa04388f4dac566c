"""Reading a saved .rrd back in the view's tests (test-only), with whichever reader the
installed rerun-sdk has: ``rerun.chunk.RrdReader`` (0.47 on) or ``rerun.dataframe`` (before)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

TIMELINE = "stamp"


class SavedRecording:
    """The entities of an .rrd and the values of one component of each, in stamp order."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            from rerun.chunk import RrdReader
        except ImportError:
            self._chunks: list[Any] | None = None
            import rerun.dataframe as rdf

            self._loaded = rdf.load_recording(path)
            schema = self._loaded.schema()
        else:
            store = RrdReader(path).store()
            self._chunks = list(store.stream())
            schema = store.schema()
        self.entities = {column.entity_path for column in schema.component_columns()}

    def values(self, entity: str, component: str) -> list[Any]:
        """Each logged row's ``component`` (e.g. ``"Scalars:scalars"``) of ``entity``, in stamp
        order; static rows first."""
        if self._chunks is None:
            table = self._loaded.view(index=TIMELINE, contents=entity).select().read_all()
            return [v for v in table[f"{entity}:{component}"].to_pylist() if v is not None]
        rows: list[tuple[float, Any]] = []
        for chunk in self._chunks:
            if chunk.entity_path != entity:
                continue
            batch = chunk.to_record_batch()
            if component not in batch.schema.names:
                continue
            cells = batch.column(component).to_pylist()
            if TIMELINE in batch.schema.names:
                stamps = [s.total_seconds() for s in batch.column(TIMELINE).to_pylist()]
            else:
                stamps = [float("-inf")] * len(cells)
            rows += [(s, c) for s, c in zip(stamps, cells, strict=True) if c is not None]
        return [cell for _, cell in sorted(rows, key=lambda row: row[0])]
