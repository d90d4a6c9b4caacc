"""Why each error happened, and what it costs (``mttjdt analyze --errors``): every FN, FP and ID switch of a results
folder gets a cause (:mod:`mttjdt.eval.attribution`), and for each cause the MOTA and IDF1 the run would reach with
those errors fixed, scored by the evaluator itself (as TIDE reports the dAP of each detection error type).

The evidence, per sequence, is gathered here (the evaluation layer stays free of the network):

* the tracker's input detections and its events: ``<seq>.dets.npz`` and ``<seq>.events.csv`` beside the results
  (what ``mttjdt track`` and the demo write) or in ``det_dir``;
* the network's candidates before suppression and class thresholds, when ``weights`` are given: the model runs once
  more over the sequence (the same engine choice as ``mttjdt track``) and each frame is decoded twice;
* the true camera motion (``camera_motion/GMC-<seq>.txt``, synthetic splits and the real ones that ship it);
* the images, for the luminance of never-detected objects.

Writes ``errors.csv`` (one row per error: sequence, frame, kind, cause, ids, box, detail), ``errors_by_cause.csv``
(one row per (kind, cause): ``kind``, ``cause``, ``count``, ``share`` of its kind, ``dMOTA``, ``dIDF1``, then one
row per kind with every error of it fixed, cause ``(all)``), ``errors_by_cause.md`` and ``errors_by_cause.png``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mttjdt.errors import InputError
from mttjdt.eval.attribution import AttributionConfig, SequenceEvidence, attribute_errors, fix_errors

__all__ = ["ErrorAnalysisConfig", "ErrorAnalysis", "analyze_errors", "gather_evidence", "cost_of_causes",
           "format_causes_md", "write_causes_plot"]


@dataclass(frozen=True)
class ErrorAnalysisConfig:
    """Settings of an error analysis."""

    protocol: Literal["visdrone", "mot"] = "visdrone"
    classes: Literal["all", "challenge"] = "all"
    #: The rules' thresholds (match IoU, tiny, dark, crowd, jerk, the tracker's score thresholds).
    attribution: AttributionConfig = field(default_factory=AttributionConfig)
    #: Network precision when ``weights`` are given ("auto": mttjdt.precision's choice).
    precision: Literal["auto", "fp32", "bf16"] = "auto"
    #: torch threads (0 = torch's default).
    threads: int = 0

    def __post_init__(self):
        if self.protocol not in ("visdrone", "mot") or self.classes not in ("all", "challenge"):
            raise ValueError("protocol must be visdrone|mot and classes all|challenge")
        if self.threads < 0:
            raise ValueError("threads must be >= 0")


@dataclass
class ErrorAnalysis:
    """What :func:`analyze_errors` found and wrote."""

    errors: Any  # pandas.DataFrame, one row per error (with a ``sequence`` column)
    by_cause: Any  # pandas.DataFrame, one row per (kind, cause)
    base: dict[str, float]  # MOTA, IDF1 of the results as they are
    files: list[Path]


def _luminance_reader(seq):
    cache: dict[int, np.ndarray] = {}

    def lum(frame: int, box_xyxy) -> float:
        if frame not in cache:
            cache.clear()  # one frame at a time: the errors come sorted by frame
            img = seq.image(frame).astype(np.float32)  # (H, W, 3) RGB
            cache[frame] = img @ np.array([0.299, 0.587, 0.114], np.float32)  # (H, W)
        y = cache[frame]
        x1, y1 = max(int(np.floor(box_xyxy[0])), 0), max(int(np.floor(box_xyxy[1])), 0)
        x2, y2 = min(int(np.ceil(box_xyxy[2])), y.shape[1]), min(int(np.ceil(box_xyxy[3])), y.shape[0])
        return float(y[y1:y2, x1:x2].mean()) if x2 > x1 and y2 > y1 else float("nan")

    return lum


def _camera_shift(split_dir: Path, name: str, num_frames: int) -> np.ndarray | None:
    """Per-frame camera translation (px), index = frame (1-based; frame 1 = 0), from the split's GMC file."""
    from mttjdt.data.camera_motion import motion_statistics, read_gmc_file

    path = split_dir / "camera_motion" / f"GMC-{name}.txt"
    if not path.is_file():
        return None
    tr = motion_statistics(read_gmc_file(path))["translation"]  # (n-1,): 0-based frames 1.. -> 1-based 2..
    out = np.zeros(num_frames + 1)
    n = min(len(tr), num_frames - 1)
    out[2:2 + n] = tr[:n]
    return out


class _CandidateRunner:
    """The model once more over a sequence: per frame the tracker's input detections and every candidate before
    suppression and class thresholds (with whether it reaches its class threshold)."""

    def __init__(self, weights, cfg: ErrorAnalysisConfig):
        from mttjdt.infer.stream import OnlineTracker, TorchBackend
        from mttjdt.model import load_checkpoint, postprocess_config_for
        from mttjdt.model.zoo import resolve_weights
        from mttjdt.precision import choose_torch
        from mttjdt.studies.ablate.stages import _RecordingBackend
        from mttjdt.tracking.config import preset

        path = resolve_weights(weights)
        model, model_cfg, extra = load_checkpoint(path)
        self.choice = choose_torch(cfg.precision, model, model_cfg)
        backend = TorchBackend(model, model_cfg, precision=self.choice.precision, threads=cfg.threads or None,
                               tuned_postprocess=extra.get("postprocess"))
        self.tee = _RecordingBackend(backend)
        self.post = postprocess_config_for(model_cfg, tuned=backend.tuned_postprocess)
        # every candidate above the score floor: no suppression (an IoU over 1 never happens), no class thresholds
        self.all_post = dataclasses.replace(self.post, nms="hard", nms_iou_threshold=1.0, class_score_thresholds=(),
                                            max_detections=self.post.pre_nms_top_k)
        self.thr = np.asarray(self.post.class_score_thresholds, dtype=np.float64)
        self.online = OnlineTracker(self.tee, self.post, preset("mttjdt"))

    def run(self, seq, progress: bool):
        from tqdm.auto import tqdm

        from mttjdt.model.postprocess import decode_paired

        self.online.reset()
        dets, cands = {}, {}
        for t in tqdm(range(1, seq.num_frames + 1), desc=f"candidates {seq.name}", disable=not progress,
                      leave=False):
            d, _ = self.online.detect(seq.image(t))
            dets[t] = (np.asarray(d.boxes_xyxy)[:, 1], np.asarray(d.scores), np.asarray(d.classes))
            a = decode_paired(self.tee.raw, *self.tee.loc, self.all_post, self.tee.meta)
            cls = np.asarray(a.classes)
            passes = np.ones(len(cls), dtype=bool) if self.thr.size == 0 else a.scores >= self.thr[cls - 1]
            cands[t] = (np.asarray(a.boxes_xyxy)[:, 1], np.asarray(a.scores), cls, passes)
        return dets, cands


def _cached_detections(path: Path):
    from mttjdt.infer.stream import load_detection_cache

    out = {}
    for t, d in load_detection_cache(path):
        out[int(t)] = (np.asarray(d.boxes_xyxy)[:, 1], np.asarray(d.scores), np.asarray(d.classes))  # t boxes
    return out


def gather_evidence(seq, split_dir: Path, pred_dir: Path, det_dir: Path | None, runner: _CandidateRunner | None,
                    progress: bool) -> SequenceEvidence:
    """The evidence of one sequence (module docstring); what is not there stays None."""
    import pandas as pd

    from mttjdt.data.visdrone import read_result_rows

    res_path = pred_dir / f"{seq.name}.txt"
    res = read_result_rows(res_path) if res_path.is_file() else np.zeros((0, 10))
    detections = candidates = None
    for d in ([det_dir] if det_dir is not None else []) + [pred_dir]:
        if (d / f"{seq.name}.dets.npz").is_file():
            detections = _cached_detections(d / f"{seq.name}.dets.npz")
            break
    if runner is not None:
        run_dets, candidates = runner.run(seq, progress)
        detections = detections if detections is not None else run_dets
    events_path = pred_dir / f"{seq.name}.events.csv"
    tracker_events = pd.read_csv(events_path) if events_path.is_file() else None
    return SequenceEvidence(gt_rows=seq.annotations().rows, result_rows=res, detections=detections,
                            candidates=candidates, camera_shift_px=_camera_shift(split_dir, seq.name, seq.num_frames),
                            luminance=_luminance_reader(seq), tracker_events=tracker_events)


def _score(seqs, gts: dict[str, np.ndarray], results: dict[str, np.ndarray], cfg: ErrorAnalysisConfig
           ) -> dict[str, float]:
    from mttjdt.eval.api import evaluate_sequence
    from mttjdt.eval.metrics import Counts, metrics_from_counts

    counts = [evaluate_sequence(gts[s.name], results[s.name], s.width, s.height, cfg.protocol, cfg.classes).counts
              for s in seqs]
    m = metrics_from_counts(Counts.total(counts))
    return {k: float(m[k]) for k in ("MOTA", "IDF1", "FN", "FP", "IDSW")}


def cost_of_causes(seqs, results: dict[str, np.ndarray], errors, cfg: ErrorAnalysisConfig):
    """``(base, table)``: the results' MOTA / IDF1, and per (kind, cause) the count, its share of the kind and what
    fixing those errors alone adds to MOTA and IDF1 (``dMOTA``, ``dIDF1``, fractions), scored by the evaluator;
    then per kind, cause ``(all)``, every error of the kind fixed. Sorted by kind (FN, FP, IDSW), then count."""
    import pandas as pd

    gts = {s.name: s.annotations().rows for s in seqs}  # read once: every cause is scored against them
    base = _score(seqs, gts, results, cfg)
    rows = []
    for kind in ("FN", "FP", "IDSW"):
        ek = errors[errors["kind"] == kind]
        groups = [(c, g) for c, g in ek.groupby("cause", sort=False)]
        groups.sort(key=lambda cg: -len(cg[1]))
        for cause, g in groups + ([("(all)", ek)] if len(ek) else []):
            fixed = {s.name: fix_errors(results[s.name], g[g["sequence"] == s.name]) for s in seqs}
            m = _score(seqs, gts, fixed, cfg)
            rows.append({"kind": kind, "cause": cause, "count": len(g), "share": len(g) / max(len(ek), 1),
                         "dMOTA": m["MOTA"] - base["MOTA"], "dIDF1": m["IDF1"] - base["IDF1"]})
    return base, pd.DataFrame(rows, columns=["kind", "cause", "count", "share", "dMOTA", "dIDF1"])


def format_causes_md(table, base: dict[str, float], title: str) -> str:
    """The per-cause table as markdown: count, share of its kind, dMOTA and dIDF1 in percentage points."""
    lines = [f"# Why each error happened: {title}", "",
             f"MOTA {100 * base['MOTA']:.1f}%, IDF1 {100 * base['IDF1']:.1f}%; FN {int(base['FN'])}, FP "
             f"{int(base['FP'])}, IDSW {int(base['IDSW'])}. dMOTA / dIDF1: what fixing the errors of that cause alone "
             "adds (percentage points, scored by the evaluator; causes of one kind interact, so their sum need not "
             "equal the kind's `(all)` row).", "",
             "| kind | cause | count | share of kind | dMOTA (pp) | dIDF1 (pp) |", "|---|---|---:|---:|---:|---:|"]
    for r in table.itertuples(index=False):
        lines.append(f"| {r.kind} | {r.cause} | {r.count:,} | {100 * r.share:.1f}% | {100 * r.dMOTA:+.2f} | "
                     f"{100 * r.dIDF1:+.2f} |")
    return "\n".join(lines) + "\n"


def write_causes_plot(table, path: Path, title: str) -> Path:
    """Horizontal bars of dMOTA and dIDF1 per (kind, cause), the ``(all)`` rows left out."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mttjdt.fileio import atomic_write_bytes

    t = table[table["cause"] != "(all)"].reset_index(drop=True)
    labels = [f"{k}: {c} ({n:,})" for k, c, n in zip(t["kind"], t["cause"], t["count"])]
    y = np.arange(len(t))
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.32 * max(len(t), 4) + 1.2), sharey=True)
    for ax, col in zip(axes, ("dMOTA", "dIDF1")):
        colours = [{"FN": "tab:blue", "FP": "tab:red", "IDSW": "tab:green"}[k] for k in t["kind"]]
        ax.barh(y, 100 * t[col].to_numpy(float), color=colours)
        ax.set_xlabel(f"{col} if fixed (percentage points)")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y)
    axes[0].set_yticklabels(labels, fontsize=8)
    axes[0].invert_yaxis()
    fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def analyze_errors(data_dir, pred_dir, out_dir, cfg: ErrorAnalysisConfig | None = None, weights=None,
                   det_dir=None, progress: bool = True, engine_line=None) -> ErrorAnalysis:
    """Attribute every error of the results in ``pred_dir`` (one ``<seq>.txt`` per sequence of the split
    ``data_dir``) to a cause, cost each cause, and write the files of the module docstring into ``out_dir``.
    ``weights``: a model (checkpoint or packaged name) to look at its candidates before suppression; ``det_dir``: a
    folder of ``<seq>.dets.npz`` (default: those beside the results). ``engine_line``: called with the engine line
    when a model runs."""
    import pandas as pd

    from mttjdt.data.visdrone import open_split
    from mttjdt.eval import event_log
    from mttjdt.fileio import atomic_write, atomic_write_text

    cfg = cfg or ErrorAnalysisConfig()
    data_dir, pred_dir, out = Path(data_dir), Path(pred_dir), Path(out_dir)
    if not pred_dir.is_dir():
        raise InputError("expected a folder of tracker results (<sequence>.txt)", pred_dir)
    split = open_split(data_dir)
    runner = _CandidateRunner(weights, cfg) if weights is not None else None
    if runner is not None and engine_line is not None:
        engine_line(runner.choice.line())
    all_errors, results = [], {}
    for seq in split.sequences:
        ev = gather_evidence(seq, data_dir, pred_dir, Path(det_dir) if det_dir else None, runner, progress)
        results[seq.name] = ev.result_rows
        log = event_log(ev.gt_rows, ev.result_rows, seq.width, seq.height, cfg.protocol, cfg.classes)
        e = attribute_errors(log, ev, cfg.attribution)
        e.insert(0, "sequence", seq.name)
        all_errors.append(e)
    errors = pd.concat(all_errors, ignore_index=True)
    base, table = cost_of_causes(split.sequences, results, errors, cfg)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "errors.csv", out / "errors_by_cause.csv", out / "errors_by_cause.md", out / "errors_by_cause.png"]
    with atomic_write(files[0]) as fh:
        errors.to_csv(fh, index=False, float_format="%.6g")
    with atomic_write(files[1]) as fh:
        table.to_csv(fh, index=False, float_format="%.6g")
    title = f"{pred_dir} on {data_dir.name} ({cfg.protocol} protocol)"
    atomic_write_text(files[2], format_causes_md(table, base, title))
    write_causes_plot(table, files[3], f"what each cause of error costs: {data_dir.name}")
    atomic_write_text(out / "errors.json", json.dumps({"base": base, "weights": None if weights is None else
                                                       str(weights), "config": dataclasses.asdict(cfg)}, indent=2,
                                                      default=str))
    return ErrorAnalysis(errors=errors, by_cause=table, base=base, files=files)
