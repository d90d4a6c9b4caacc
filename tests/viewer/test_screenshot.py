"""The recording rendered by Rerun's web viewer in headless Chromium (skipped where Chromium is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import viewer
from mttjdt.data.visdrone import read_result_rows
from viewer.screenshot import ScreenshotConfig, find_chromium, screenshot_rrd
from viewer_fixtures import eval_events, paired_dets  # noqa: E402

pytestmark = pytest.mark.slow

#: Where to keep the PNG for a person to look at (MTTJDT_SCREENSHOT_DIR), else the test's tmp folder.
SHOT_DIR_ENV = "MTTJDT_SCREENSHOT_DIR"


@pytest.mark.skipif(find_chromium() is None, reason="chromium not installed (apt-get install chromium)")
def test_web_viewer_renders_the_frame_with_boxes(tmp_path, split, results_dir):
    pytest.importorskip("websocket", reason="websocket-client not installed")
    from PIL import Image

    rows = read_result_rows(results_dir / "seq_a.txt")
    rrd = viewer.record_sequence(tmp_path / "shot.rrd", split["seq_a"], rows, eval_events_df=eval_events(),
                                 dets=paired_dets())
    out_dir = Path(os.environ.get(SHOT_DIR_ENV, tmp_path))
    png = screenshot_rrd(rrd, out_dir / "web_viewer.png", ScreenshotConfig(width=1280, height=720, settle_s=25))
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (720, 1280, 3)
    # the viewer drew something beyond its chrome: many distinct colours (frame, boxes, plots), not a blank page
    colours = np.unique(img.reshape(-1, 3)[:: 7], axis=0)
    assert len(colours) > 200
    # the track colour of id 11 (car#11) appears somewhere in the picture (its box or trajectory)
    from viewer.colors import id_color

    target = np.asarray(id_color(11))
    assert (np.abs(img.astype(int) - target).sum(axis=2) < 40).sum() > 20
