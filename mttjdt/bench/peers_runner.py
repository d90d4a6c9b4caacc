"""Runs peer trackers (boxmot, roboflow ``trackers``) on exported detections; executed in the peers' own environment.

    PEERS_PYTHON mttjdt/bench/peers_runner.py JOB.json

This file is run by path with the interpreter of the peers' virtual environment (``scripts/peers_venv.sh``): it
imports numpy and the peer libraries only, never ``mttjdt`` (whose requirements clash with theirs). The caller,
:mod:`mttjdt.bench.peers`, writes the job and reads the results.

JOB.json: ``{"sequences": [{"name", "npz", "out"}], "trackers": [{"name", "file", "lib", "cls", "kwargs", "cmc"}],
"max_ms_per_frame": float | null, "check_after": int, "botsort_repo": str | null}``. ``lib`` ``"botsort"`` is the
original BoT-SORT (NirAharon/BoT-SORT's ``tracker/bot_sort.py``, MIT licence; not on PyPI) imported from the checkout
``botsort_repo``: its ``tools/track.py`` defaults, ReID off, with the shims it needs on numpy 2 (``np.float``,
``np.float_``), ``cython_bbox.bbox_overlaps`` (the same +1-pixel IoU, in numpy) and an unused ReID module; its
output is taken as ``update`` returns it, without ``tools/track.py``'s MOT17 pedestrian filter (boxes wider than 1.6x
their height dropped), which would drop every car. It keeps no class: each output box takes the class of the
frame's detection it overlaps most (IoU > 0.3), else its track's last one.
Each sequence's npz holds ``frame`` (N,) 1-based, ``boxes_xyxy`` (N, 4), ``scores`` (N,), ``classes`` (N,)
1-based, ``affines`` (F, 2, 3) (row t-1 maps frame t-1's pixels into frame t; row 0 unused), ``width``,
``height``. ``cmc``: ``"none"`` (compensation off), ``"true"`` (the tracker's compensation hook is given the true
per-frame affine instead of estimating it: the ceiling of any compensation; both libraries use the same
previous -> current convention). ``kwargs`` override the tracker's published defaults (boxmot: the ``default`` of
each field of its ``configs/trackers/<name>.yaml``; trackers: the constructor's defaults).

A run whose median update time exceeds ``max_ms_per_frame`` once ``check_after`` frames are tracked is stopped
and recorded as too slow, and that tracker is skipped on the job's later sequences (recorded the same way): a
tracker that cannot keep the budget by itself is no real-time peer, and one too slow here (boxmot 25.0's HybridSort
warps its whole observation history on every frame) would hold the benchmark for hours.

Writes ``out/<file>.txt`` (MOTChallenge rows ``frame,id,x,y,w,h,score,class,-1,-1``) and
``out/<file>.json`` (per-frame update times: median and mean ms, frames, detections). Prints one line per run.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

#: boxmot class -> (module, YAML config name, how to switch its compensation off).
BOXMOT = {
    "BotSort": ("boxmot.trackers.box.botsort.tracker", "botsort", {"use_cmc": False}),
    "OcSort": ("boxmot.trackers.box.ocsort.tracker", "ocsort", None),
    "DeepOcSort": ("boxmot.trackers.box.deepocsort.tracker", "deepocsort", {"cmc_off": True}),
    "HybridSort": ("boxmot.trackers.box.hybridsort.tracker", "hybridsort", {"cmc_method": None}),
    "BoostTrack": ("boxmot.trackers.box.boosttrack.tracker", "boosttrack", {"use_cmc": False}),
    "ByteTrack": ("boxmot.trackers.box.bytetrack.tracker", "bytetrack", None),
}
#: Constructor arguments that would load appearance (ReID) weights: always off here (detections only).
NO_REID = {"BotSort": {"use_embeddings": False}, "DeepOcSort": {"use_embeddings": False},
           "HybridSort": {"use_embeddings": False, "with_longterm_reid": False,
                          "with_longterm_reid_correction": False},
           "BoostTrack": {"use_embeddings": False}}
#: Compensation hooks on when the true motion is given.
CMC_ON = {"BotSort": {"use_cmc": True}, "DeepOcSort": {"cmc_off": False}, "HybridSort": {"cmc_method": "ecc"},
          "BoostTrack": {"use_cmc": True}}


class TrueMotion:
    """A compensation object that returns the benchmark's known affine of the current frame (2, 3), previous ->
    current; ``apply`` is boxmot's hook, ``estimate`` roboflow trackers'."""

    def __init__(self):
        self.warp = np.eye(2, 3, dtype=np.float32)

    def apply(self, img, dets=None):
        return self.warp.copy()

    def estimate(self, frame, dets_xyxy=None):
        return self.warp.copy()

    def reset(self):
        self.warp = np.eye(2, 3, dtype=np.float32)


def boxmot_defaults(config_name: str) -> dict:
    """The published defaults of a boxmot tracker: ``default`` of every field of its YAML config."""
    import importlib.resources as res

    import yaml

    text = (res.files("boxmot") / "configs" / "trackers" / f"{config_name}.yaml").read_text()
    return {k: v["default"] for k, v in (yaml.safe_load(text) or {}).items() if isinstance(v, dict) and "default" in v}


def make_boxmot(spec: dict):
    import importlib
    import inspect

    module, config_name, off = BOXMOT[spec["cls"]]
    cls = getattr(importlib.import_module(module), spec["cls"])
    kwargs = {**boxmot_defaults(config_name), **NO_REID.get(spec["cls"], {})}
    if spec["cmc"] == "true":
        kwargs.update(CMC_ON.get(spec["cls"], {}))
    elif off:
        kwargs.update(off)
    kwargs.update(spec.get("kwargs") or {})
    accepted = set(inspect.signature(cls.__init__).parameters)
    for base in cls.__mro__[1:]:
        if base.__init__ is not object.__init__:
            accepted |= set(inspect.signature(base.__init__).parameters)
    kwargs = {k: v for k, v in kwargs.items() if k in accepted}  # YAML fields the constructor does not take
    tracker = cls(**kwargs)
    motion = None
    if spec["cmc"] == "true":
        if off is None:
            raise ValueError(f"{spec['cls']} has no camera-motion compensation to give the true motion to")
        motion = TrueMotion()
        tracker.cmc = motion
    return tracker, motion, kwargs


#: The original BoT-SORT's tracker arguments as its tools/track.py defaults them (ReID and the file/pixel
#: compensation off: the true motion, when given, replaces its GMC object).
BOTSORT_DEFAULTS = {"track_high_thresh": 0.6, "track_low_thresh": 0.1, "new_track_thresh": 0.7, "track_buffer": 30,
                    "match_thresh": 0.8, "proximity_thresh": 0.5, "appearance_thresh": 0.25, "with_reid": False,
                    "cmc_method": "none", "name": "sequence", "ablation": False, "mot20": False}


def _bbox_overlaps(boxes, query):
    """cython_bbox.bbox_overlaps in numpy: IoU (N, K) of x1y1x2y2 boxes with the +1-pixel area convention."""
    a = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(query, dtype=np.float64).reshape(-1, 4)
    area_a = (a[:, 2] - a[:, 0] + 1) * (a[:, 3] - a[:, 1] + 1)
    area_b = (b[:, 2] - b[:, 0] + 1) * (b[:, 3] - b[:, 1] + 1)
    iw = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]) + 1
    ih = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]) + 1
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    return np.where(inter > 0, inter / (area_a[:, None] + area_b[None, :] - inter), 0.0)


def make_botsort(spec: dict, repo: str | None):
    import types

    if not repo or not (Path(repo) / "tracker" / "bot_sort.py").is_file():
        raise ValueError(f"the original BoT-SORT needs a checkout of NirAharon/BoT-SORT (got {repo!r})")
    for name, value in (("float", float), ("int", int), ("float_", np.float64)):
        if name not in np.__dict__:
            setattr(np, name, value)  # names numpy 2 removed, used by the 2022 code
    if "cython_bbox" not in sys.modules:
        sys.modules["cython_bbox"] = types.SimpleNamespace(bbox_overlaps=_bbox_overlaps)
    if "fast_reid.fast_reid_interfece" not in sys.modules:  # imported at module level, used only with ReID on
        sys.modules["fast_reid"] = types.ModuleType("fast_reid")
        sys.modules["fast_reid.fast_reid_interfece"] = types.SimpleNamespace(FastReIDInterface=None)
    if str(repo) not in sys.path:
        sys.path.insert(0, str(repo))
    from tracker.bot_sort import BoTSORT

    kwargs = {**BOTSORT_DEFAULTS, **(spec.get("kwargs") or {})}
    tracker = BoTSORT(types.SimpleNamespace(**kwargs), frame_rate=30)
    motion = None
    if spec["cmc"] == "true":
        motion = TrueMotion()
        tracker.gmc = motion
    return tracker, motion, kwargs


def make_trackers(spec: dict):
    import trackers

    cls = getattr(trackers, spec["cls"])
    kwargs = dict(spec.get("kwargs") or {})
    motion = None
    if spec["cls"] == "BoTSORTTracker":
        kwargs["enable_cmc"] = spec["cmc"] == "true"
    elif spec["cmc"] == "true":
        raise ValueError(f"{spec['cls']} has no camera-motion compensation to give the true motion to")
    tracker = cls(**kwargs)
    if spec["cmc"] == "true":
        motion = TrueMotion()
        tracker.cmc = motion
    return tracker, motion, kwargs


class TooSlow(RuntimeError):
    """A run over the job's per-frame time budget."""


def run_one(spec: dict, data: dict, max_ms_per_frame: float | None = None,
            check_after: int = 30, botsort_repo: str | None = None) -> tuple[np.ndarray, dict]:
    """Track one sequence; rows (R, 10) and timing. TooSlow once the median update time of the first
    ``check_after`` or more frames exceeds ``max_ms_per_frame`` (None: no budget; the median, not the mean, so that
    a few frames slowed by other work on the machine do not stop a peer)."""
    lib = spec["lib"]
    if lib == "boxmot":
        tracker, motion, kwargs = make_boxmot(spec)
    elif lib == "botsort":
        tracker, motion, kwargs = make_botsort(spec, botsort_repo)
    else:
        tracker, motion, kwargs = make_trackers(spec)
    frame_idx = data["frame"].astype(np.int64)
    boxes, scores, classes = data["boxes_xyxy"], data["scores"], data["classes"].astype(np.int64)
    affines = data["affines"]
    n_frames = int(data["num_frames"])
    h, w = int(data["height"]), int(data["width"])
    image = np.zeros((h, w, 3), dtype=np.uint8)  # detections only: no pixels (compensation is given or off)
    order = np.argsort(frame_idx, kind="stable")
    bounds = np.searchsorted(frame_idx[order], np.arange(1, n_frames + 2))
    rows, times = [], []
    track_class: dict[int, float] = {}  # the original BoT-SORT's track id -> class
    if lib == "trackers":
        import supervision as sv
    for t in range(1, n_frames + 1):
        sel = order[bounds[t - 1]:bounds[t]]
        if motion is not None:
            motion.warp = (affines[t - 1] if t > 1 else np.eye(2, 3)).astype(np.float32)
        if lib == "boxmot":
            dets = np.column_stack([boxes[sel], scores[sel], classes[sel] - 1]).astype(np.float64).reshape(-1, 6)
            t0 = time.perf_counter()
            out = tracker.update(dets, image)
            times.append(time.perf_counter() - t0)
            out = np.asarray(out, dtype=np.float64).reshape(-1, 8)  # x1, y1, x2, y2, id, conf, cls, det_ind
            b, ids, sc, cl = out[:, :4], out[:, 4], out[:, 5], out[:, 6] + 1
        elif lib == "botsort":
            dets = np.column_stack([boxes[sel], scores[sel]]).astype(np.float64).reshape(-1, 5)
            t0 = time.perf_counter()
            out = tracker.update(dets, image)
            times.append(time.perf_counter() - t0)
            b = np.array([s.tlbr for s in out], dtype=np.float64).reshape(-1, 4)
            ids = np.array([s.track_id for s in out], dtype=np.float64)
            sc = np.array([float(s.score) for s in out], dtype=np.float64)
            # the original keeps no class: each output box takes the class of the frame's detection it overlaps
            # most (the one it was updated with), else its track's last one
            iou = _bbox_overlaps(b, boxes[sel])  # (K, N)
            cl = np.empty(len(out))
            for k, tid in enumerate(ids.tolist()):
                if iou.shape[1] and iou[k].max() > 0.3:
                    track_class[tid] = float(classes[sel][int(np.argmax(iou[k]))])
                cl[k] = track_class.get(tid, 1.0)
        else:
            dets = sv.Detections(xyxy=boxes[sel].astype(np.float32).reshape(-1, 4),
                                 confidence=scores[sel].astype(np.float32), class_id=classes[sel])
            t0 = time.perf_counter()
            out = tracker.update(dets, image if motion is not None else None)  # only BoT-SORT's hook reads it
            times.append(time.perf_counter() - t0)
            keep = out.tracker_id >= 0
            b, ids = out.xyxy[keep].astype(np.float64), out.tracker_id[keep]
            sc, cl = out.confidence[keep], out.class_id[keep]
        if max_ms_per_frame is not None and len(times) >= check_after and len(times) % check_after == 0:
            median_ms = 1e3 * float(np.median(times))
            if median_ms > max_ms_per_frame:
                raise TooSlow(f"{median_ms:.0f} ms/frame median over the first {len(times)} frames, over the budget "
                              f"of {max_ms_per_frame:g}")
        k = len(ids)
        rows.append(np.column_stack([np.full(k, t), ids, b[:, :2], b[:, 2:] - b[:, :2], sc, cl,
                                     -np.ones((k, 2))]).reshape(-1, 10))
    res = np.concatenate(rows) if rows else np.zeros((0, 10))
    ms = np.asarray(times) * 1e3
    timing = {"median_ms": float(np.median(ms)) if len(ms) else 0.0, "mean_ms": float(ms.mean()) if len(ms) else 0.0,
              "frames": n_frames, "detections": int(len(frame_idx)),
              "kwargs": {k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v))
                         for k, v in kwargs.items()}}
    return res, timing


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: peers_runner.py JOB.json", file=sys.stderr)
        return 2
    job = json.loads(Path(argv[1]).read_text())
    budget, check_after = job.get("max_ms_per_frame"), int(job.get("check_after", 30))
    botsort_repo = job.get("botsort_repo")
    too_slow: dict[str, str] = {}  # spec file -> where and how it first went over the budget
    for seq in job["sequences"]:
        with np.load(seq["npz"]) as z:
            data = {k: z[k] for k in z.files}
        out = Path(seq["out"])
        out.mkdir(parents=True, exist_ok=True)
        for spec in job["trackers"]:
            txt, meta = out / f"{spec['file']}.txt", out / f"{spec['file']}.json"
            if txt.is_file() and meta.is_file():
                continue  # finished before (resumable)
            if meta.is_file():
                err = json.loads(meta.read_text()).get("error", "")
                if err.startswith("too slow"):
                    too_slow.setdefault(spec["file"], err)
                    continue  # over the budget before: not rerun
            if spec["file"] in too_slow:
                meta.write_text(json.dumps({"error": f"too slow, skipped: {too_slow[spec['file']]}"[:600]}) + "\n")
                continue
            try:
                res, timing = run_one(spec, data, budget, check_after, botsort_repo)
            except TooSlow as exc:
                too_slow[spec["file"]] = f"{seq['name']}: {exc}"
                meta.write_text(json.dumps({"error": f"too slow: {seq['name']}: {exc}"[:600]}) + "\n")
                print(f"{seq['name']} {spec['name']}: too slow ({exc}); skipped on the later sequences", flush=True)
                continue
            except Exception as exc:  # noqa: BLE001 - one failing peer is recorded, the others still run
                meta.write_text(json.dumps({"error": f"{type(exc).__name__}: {exc}"[:600]}) + "\n")
                print(f"{seq['name']} {spec['name']}: failed ({type(exc).__name__}: {exc})", flush=True)
                continue
            tmp = txt.with_suffix(".txt.tmp")
            np.savetxt(tmp, res, fmt=["%d", "%d", "%.3f", "%.3f", "%.3f", "%.3f", "%.4f", "%d", "%d", "%d"],
                       delimiter=",")
            tmp.replace(txt)
            meta.write_text(json.dumps(timing) + "\n")
            print(f"{seq['name']} {spec['name']}: {len(res)} rows, {timing['median_ms']:.2f} ms/frame", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
