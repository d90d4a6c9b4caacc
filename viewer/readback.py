"""Read a recording back with Rerun's own chunk reader (``rr.chunk.RrdReader``): what was logged, where, when.

Used by the tests (boxes per frame equal the result file's rows, ...) and handy in notebooks::

    counts = instance_counts("seq.rrd")            # DataFrame: entity, frame, instances
    labels = entity_values("seq.rrd", "video/events/recovered_low", "labels")
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import rerun as rr

#: The component that counts an archetype's instances (one per box, arrow, strip, scalar, text line, image).
PRIMARY_COMPONENT = {
    "Boxes2D": "half_sizes",
    "Arrows2D": "vectors",
    "LineStrips2D": "strips",
    "Points2D": "positions",
    "Scalars": "scalars",
    "TextLog": "text",
    "EncodedImage": "blob",
    "Image": "buffer",
}


def recordings(path: str | Path) -> list[str]:
    """Recording ids in the file (one per sequence), in file order."""
    return [e.recording_id for e in rr.chunk.RrdReader(str(path)).recordings()]


def _chunks(path: str | Path, recording: int = 0):
    reader = rr.chunk.RrdReader(str(path))
    return reader.store(store=reader.recordings()[recording]).stream()


def _norm(entity: str) -> str:
    return entity if entity.startswith("/") else "/" + entity


def entity_paths(path: str | Path, recording: int = 0) -> set[str]:
    """Every entity path in the recording (without the leading ``/``), static ones included."""
    return {c.entity_path.lstrip("/") for c in _chunks(path, recording)}


def instance_counts(path: str | Path, timeline: str = "frame", recording: int = 0) -> pd.DataFrame:
    """``DataFrame(entity, archetype, frame, instances)``: instances logged per entity and frame (summed over rows
    of the same frame; an empty log counts 0). Static data has ``frame = -1``."""
    records = []
    for chunk in _chunks(path, recording):
        batch = chunk.to_record_batch().to_pydict()
        frames = batch.get(timeline)
        for column, values in batch.items():
            if ":" not in column:
                continue
            archetype, component = column.split(":", 1)
            if PRIMARY_COMPONENT.get(archetype) != component:
                continue
            for i, v in enumerate(values):
                t = -1 if frames is None else frames[i]
                n = 0 if v is None else (len(v) if isinstance(v, (list, tuple)) else 1)
                records.append((chunk.entity_path.lstrip("/"), archetype, t, n))
    df = pd.DataFrame(records, columns=["entity", "archetype", "frame", "instances"])
    return df.groupby(["entity", "archetype", "frame"], as_index=False)["instances"].sum()


def entity_values(path: str | Path, entity: str, component: str, timeline: str = "frame",
                  recording: int = 0) -> pd.DataFrame:
    """``DataFrame(frame, value)`` of one component (e.g. ``labels``, ``text``, ``scalars``) of one entity, one row
    per logged value (lists are exploded: one row per instance). ``recording``: index into :func:`recordings`."""
    entity = _norm(entity)
    rows = []
    for chunk in _chunks(path, recording):
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch().to_pydict()
        frames = batch.get(timeline)
        for column, values in batch.items():
            if column.split(":", 1)[-1] != component or ":" not in column:
                continue
            for i, v in enumerate(values):
                t = -1 if frames is None else frames[i]
                for item in (v if isinstance(v, (list, tuple)) else [v]):
                    rows.append((t, item))
    return pd.DataFrame(rows, columns=["frame", "value"]).sort_values("frame", kind="stable").reset_index(drop=True)
