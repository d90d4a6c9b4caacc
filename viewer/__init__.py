"""Rerun recordings of tracking runs: the only package of the workbench that imports ``rerun``.

Nothing in :mod:`mttjdt` imports this package (the ``mttjdt view`` command imports it lazily inside ``run``);
detector and tracker classes never log. Everything here takes plain arrays and DataFrames, so the same code
records from files (``mttjdt view``) and live while tracking (``mttjdt track --rrd``).

Entity paths: see :mod:`viewer.entities`. Layout: :mod:`viewer.blueprint`. Settings: :class:`ViewerConfig`.

From files::

    from mttjdt.data.visdrone import open_split, read_result_rows
    import viewer
    seq = open_split("data/val")["seq_0001"]
    viewer.record_sequence("seq_0001.rrd", seq, read_result_rows("runs/track/seq_0001.txt"),
                           events_df=pd.read_csv("runs/track/seq_0001.events.csv"))

Live::

    with viewer.LiveRecorder("live.rrd", name=seq.name) as rec:   # or target="spawn"
        for image, out in track_source(src, online):
            rec.log_frame(out.frame, image, detections=out.detections, tracks=out.tracks,
                          events=out.tracks.events)
"""

from __future__ import annotations

from viewer.blueprint import build_blueprint
from viewer.config import EVAL_ERROR_KINDS, TRACKER_EVENT_KINDS, ViewerConfig
from viewer.frames import FrameDetections
from viewer.recording import LiveRecorder, Recorder, merge_rrds, record_sequence, result_rows_to_tracks
from viewer.web import open_native, serve_web, web_viewer_command

__all__ = [
    "EVAL_ERROR_KINDS",
    "TRACKER_EVENT_KINDS",
    "FrameDetections",
    "LiveRecorder",
    "Recorder",
    "ViewerConfig",
    "build_blueprint",
    "merge_rrds",
    "open_native",
    "record_sequence",
    "result_rows_to_tracks",
    "serve_web",
    "web_viewer_command",
]
