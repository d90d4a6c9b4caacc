"""Property tests of the whole tracker on random detections: invariants that hold whatever the input."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mttjdt.tracking import CHAIN_MODES, ChainingXTracker, preset


@st.composite
def sequences(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    n_frames = draw(st.integers(1, 12))
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n_frames):
        n = int(rng.integers(0, 15))
        xy = rng.uniform(0, 150, (n, 2))
        wh = rng.uniform(1, 40, (n, 2))
        b = np.concatenate([xy, xy + wh], 1)
        prev = b + rng.normal(0, 5, b.shape)
        prev[rng.random(n) < 0.3] = np.nan
        frames.append((b, rng.uniform(0, 1, n), rng.integers(1, 4, n), prev))
    return frames


@settings(max_examples=60, deadline=None)
@given(sequences(), st.sampled_from(["mttjdt", "bytetrack"]), st.sampled_from(CHAIN_MODES), st.booleans())
def test_tracker_invariants(frames, name, mode, class_aware):
    cfg = preset(name, chain_mode=mode, class_aware=class_aware)
    tr = ChainingXTracker(cfg)
    ever_output, last_born = set(), 0
    for k, (b, s, c, p) in enumerate(frames, start=1):
        out = tr.update(b, s, c, p)
        assert out.frame == k
        assert len(set(out.ids.tolist())) == len(out)  # one box per id
        assert len(out) <= int(np.sum(s > cfg.low_score_thresh))  # every output track used a detection this frame
        assert set(np.round(out.scores, 12).tolist()) <= set(np.round(s, 12).tolist())
        if class_aware:
            assert set(out.classes.tolist()) <= set(c.tolist())
        born = [e.track_id for e in out.events if e.kind == "born"]
        assert all(i > last_born for i in born) and born == sorted(born)  # ids are fresh and increasing
        last_born = max(born, default=last_born)
        for e in out.events:
            assert e.frame == k and e.box_xyxy.shape == (4,)
        matched = {e.track_id for e in out.events if e.kind in ("born", "matched", "recovered_low", "chain_linked",
                                                                 "refound")}
        assert set(out.ids.tolist()) <= matched  # an output track is one that was matched or born this frame
        ever_output |= set(out.ids.tolist())
        assert np.all(np.isfinite(out.boxes_xyxy))


@settings(max_examples=40, deadline=None)
@given(sequences())
def test_chain_mode_none_never_reads_paired_boxes(frames):
    a = ChainingXTracker(preset("mttjdt", chain_mode="none"))
    b = ChainingXTracker(preset("mttjdt", chain_mode="none"))
    for boxes, s, c, p in frames:
        oa, ob = a.update(boxes, s, c, p), b.update(boxes, s, c, None)
        np.testing.assert_array_equal(oa.ids, ob.ids)
        np.testing.assert_array_equal(oa.boxes_xyxy, ob.boxes_xyxy)
