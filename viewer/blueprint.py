"""The layout a recording opens on.

::

    +------------------------------------------+----------------------+
    |                                          |  counts per frame    |
    |   video: image, GT, detections, tracks,  |  (detections, tracks,|
    |   trajectories, events, errors           |   gt)                |
    |   (2D view, toggle entities in the       +----------------------+
    |    left panel)                           |  cumulative FP / FN /|
    |                                          |  IDSW                |
    +------------------------------------------+----------------------+
    |  tracker events (text)                   |  ID switches (text)  |
    +------------------------------------------+----------------------+

Every entity is shown at first except ``video/events/matched`` (every track, every frame: add it back from the
streams panel) and, with ``ViewerConfig.ground_trails``, the raw ``video/trajectories`` (the camera-compensated
``video/trajectories_ground`` are shown instead); the blueprint panel's entity tree (left) toggles each one on and off (``video/events/recovered_low``
alone, say, or the GT).
"""

from __future__ import annotations

import rerun.blueprint as rrb

from viewer import entities as ent
from viewer.config import ViewerConfig

#: Relative widths of the video column and the plot column; heights of the views row and the log row.
COLUMN_SHARES = (3.0, 1.0)
ROW_SHARES = (4.0, 1.0)


def video_contents(config: ViewerConfig | None = None) -> list[str]:
    """The video view's entity filter: everything, less the hidden event kinds, and less the raw trails where the
    ground trails (``config.ground_trails``) are shown instead."""
    config = config or ViewerConfig()
    contents = ["+ $origin/**", *(f"- /{ent.event_path(k)}" for k in config.hidden_event_kinds)]
    if config.ground_trails:
        contents.append(f"- /{ent.TRAJECTORIES}")
    return contents


def build_blueprint(config: ViewerConfig | None = None, title: str | None = None) -> rrb.Blueprint:
    """The default layout (see the module docstring)."""
    config = config or ViewerConfig()
    video = rrb.Spatial2DView(origin=ent.ROOT, name=title or "video", contents=video_contents(config))
    counts = rrb.TimeSeriesView(origin=ent.STATS_COUNTS, name="counts per frame")
    errors = rrb.TimeSeriesView(origin=ent.STATS_ERRORS, name="cumulative errors")
    event_log = rrb.TextLogView(origin=ent.EVENT_LOG, name="tracker events")
    error_log = rrb.TextLogView(origin=ent.ERROR_LOG, name="ID switches")
    top = rrb.Horizontal(video, rrb.Vertical(counts, errors), column_shares=list(COLUMN_SHARES))
    bottom = rrb.Horizontal(event_log, error_log, column_shares=list(COLUMN_SHARES))
    return rrb.Blueprint(
        rrb.Vertical(top, bottom, row_shares=list(ROW_SHARES)),
        rrb.TimePanel(state="expanded", timeline=ent.TIMELINE),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )
