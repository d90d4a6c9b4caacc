"""Recordings inside Jupyter: the rerun-notebook widget (``rerun-sdk[notebook]``).

Set ``RERUN_NOTEBOOK_ASSET=serve-local`` before the first import of ``rerun`` in a notebook on a machine without
internet: the widget's JavaScript and wasm are then served from the installed package on localhost instead of
app.rerun.io. Under nbval (no browser) the widget renders nothing and the cell still runs.
"""

from __future__ import annotations

from pathlib import Path

#: Widget size in pixels (height) and the width ("auto" = the cell's width).
DEFAULT_HEIGHT = 720
DEFAULT_WIDTH = "auto"


def show_rrd(path: str | Path, width: int | str = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT):
    """Show an ``.rrd`` file (with its blueprint) in the notebook; returns the widget."""
    from IPython.display import display
    from rerun_notebook import Viewer

    data = Path(path).read_bytes()
    widget = Viewer(width=width, height=height)
    display(widget)
    widget.send_rrd(data)  # queued by the widget until its frontend is ready
    return widget
