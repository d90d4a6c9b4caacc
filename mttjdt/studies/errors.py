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

Writes ``errors.csv`` (one row per error: sequence, frame, kind, cause, ids, box, detail, repair, pair),
``errors_by_cause.csv`` (one row per (kind, cause): ``kind``, ``cause``, ``count``, ``share`` of its kind, ``dMOTA``,
``dIDF1``, then one row per kind with every error of it fixed, cause ``(all)``), ``repairs.csv`` (the repair table of
:func:`repair_table`: per scope -- all classes, then each class -- what each repair on ground-truth identity gains,
an ``interaction`` row so the rows sum to 100 - MOTA, and ``all``), ``causes_by_class.csv``, ``errors_by_cause.md``
and ``errors_by_cause.png``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mttjdt.errors import InputError
from mttjdt.eval.attribution import AttributionConfig, SequenceEvidence, attribute_errors

__all__ = ["ErrorAnalysisConfig", "ErrorAnalysis", "analyze_errors", "gather_evidence", "cost_of_causes",
           "repair_table", "causes_by_class", "format_causes_md", "write_causes_plot", "REPAIR_ACTIONS"]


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
    repairs: Any = None  # pandas.DataFrame: the repair table (repair_table), scope "all" then each class
    by_class: Any = None  # pandas.DataFrame: causes per class (causes_by_class)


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
           ) -> dict[str, dict[str, float]]:
    """The evaluator's scores of ``results``: scope ``"all"`` (every class, summed as the toolkit does) and one
    scope per class name."""
    from mttjdt.data.categories import category_name
    from mttjdt.eval.api import evaluate_sequence
    from mttjdt.eval.metrics import Counts, metrics_from_counts

    per_class: dict[int, Counts] = {}
    for s in seqs:
        r = evaluate_sequence(gts[s.name], results[s.name], s.width, s.height, cfg.protocol, cfg.classes)
        for c, v in r.counts_per_class.items():
            per_class[c] = per_class.get(c, Counts()) + v
    keys = ("MOTA", "IDF1", "FN", "FP", "IDSW", "num_objects")
    m = metrics_from_counts(Counts.total(per_class.values()))
    out = {"all": {k: float(m[k]) for k in keys}}
    for c in sorted(per_class):
        mc = metrics_from_counts(per_class[c], nan_to_zero=True)
        out[category_name(c)] = {k: float(mc[k]) for k in keys}
    return out


def _per_sequence(seqs, errors, fix) -> dict[str, np.ndarray]:
    return {s.name: fix(s.name, errors[errors["sequence"] == s.name]) for s in seqs}


def _gt_rows(seqs, gts):
    """Each sequence's annotation rows: ``gts`` where given (read once by the caller), else read here."""
    return gts if gts is not None else {s.name: s.annotations().rows for s in seqs}


def cost_of_causes(seqs, results: dict[str, np.ndarray], logs: dict, errors, cfg: ErrorAnalysisConfig,
                   gts: dict[str, np.ndarray] | None = None):
    """``(base, table)``: the results' scores (:func:`_score`'s ``"all"`` scope), and per (kind, cause) the count,
    its share of the kind and what removing those errors alone adds to MOTA and IDF1 (``dMOTA``, ``dIDF1``,
    fractions), scored by the evaluator: a miss gets its ground-truth box under the identity that carries the
    object, a false positive is dropped, a switch's fragments are joined (:func:`mttjdt.eval.repair.repair_errors`
    without pairs, so each row removes only errors of its own kind: exactly count / GT in MOTA where nothing else
    touches those boxes). Then per kind, cause ``(all)``. Sorted by kind (FN, FP, IDSW), then count.
    ``logs``: sequence -> the event log the errors came from; ``gts``: sequence -> annotation rows (read here when
    not given)."""
    import pandas as pd

    from mttjdt.eval.repair import repair_errors

    gts = _gt_rows(seqs, gts)  # read once: every cause is scored against them
    base = _score(seqs, gts, results, cfg)["all"]
    rows = []
    for kind in ("FN", "FP", "IDSW"):
        ek = errors[errors["kind"] == kind]
        groups = [(c, g) for c, g in ek.groupby("cause", sort=False)]
        groups.sort(key=lambda cg: -len(cg[1]))
        for cause, g in groups + ([("(all)", ek)] if len(ek) else []):
            fixed = _per_sequence(seqs, g, lambda n, e: repair_errors(results[n], logs[n], e, use_pairs=False))
            m = _score(seqs, gts, fixed, cfg)["all"]
            rows.append({"kind": kind, "cause": cause, "count": len(g), "share": len(g) / max(len(ek), 1),
                         "dMOTA": m["MOTA"] - base["MOTA"], "dIDF1": m["IDF1"] - base["IDF1"]})
    return base, pd.DataFrame(rows, columns=["kind", "cause", "count", "share", "dMOTA", "dIDF1"])


#: What each row of the repair table does (mttjdt.eval.repair).
REPAIR_ACTIONS: dict[str, str] = {
    "id_switch": "one identity per ground-truth object",
    "missed": "ground-truth box inserted under the identity carrying the object",
    "wrong_class": "FP relabelled to the class of the miss it covers (unpaired: dropped)",
    "mislocalised": "FP moved onto the miss it overlaps (unpaired: dropped)",
    "duplicate": "dropped",
    "background": "dropped",
    "interaction": "100 - MOTA minus the rows above: errors a repair removed or created beyond its own",
    "all": "every repair, until the evaluator finds no error",
}
REPAIR_COLUMNS = ("scope", "GT", "repair", "FN", "FP", "IDSW", "count", "count_over_gt", "dMOTA", "dIDF1", "MOTA",
                  "IDF1", "action")


def repair_table(seqs, results: dict[str, np.ndarray], logs: dict, errors, cfg: ErrorAnalysisConfig,
                 gts: dict[str, np.ndarray] | None = None):
    """The repair table: per scope (``all``, then each class) one row per repair family
    (:data:`mttjdt.eval.repair.REPAIR_FAMILIES`) with the errors it covers (``FN``, ``FP``, ``IDSW``, ``count``),
    ``count_over_gt`` (what the repair must gain in MOTA if it removes exactly its errors), the measured
    ``dMOTA`` / ``dIDF1`` and the scores after it; a row ``interaction`` = (1 - MOTA) - the sum of the rows'
    dMOTA (and the same for IDF1), so the rows sum exactly to 1 - MOTA; a row ``all`` with every error repaired
    (MOTA and IDF1 1 by construction of the repairs). A scope's rows count the errors of its class (a pair's FP
    and FN can be of two classes)."""
    import pandas as pd

    from mttjdt.data.categories import category_name
    from mttjdt.eval.repair import REPAIR_FAMILIES, one_identity_per_object, repair_all, repair_errors, \
        repair_family

    gts = _gt_rows(seqs, gts)
    base = _score(seqs, gts, results, cfg)
    fam = repair_family(errors) if len(errors) else pd.Series([], dtype=object)
    scope_of = errors["category"].map(lambda c: category_name(int(c))) if len(errors) else pd.Series([], dtype=object)
    scores = {}
    for f in REPAIR_FAMILIES:
        sel = errors[fam == f] if len(errors) else errors
        if f == "id_switch":
            fixed = {s.name: one_identity_per_object(results[s.name], logs[s.name]) for s in seqs}
        else:
            fixed = _per_sequence(seqs, sel, lambda n, e: repair_errors(results[n], logs[n], e))
        scores[f] = _score(seqs, gts, fixed, cfg)
    every = {s.name: repair_all(gts[s.name], results[s.name], s.width, s.height, cfg.protocol, cfg.classes,
                                cfg.attribution) for s in seqs}
    scores["all"] = _score(seqs, gts, every, cfg)
    rows = []
    for scope, b in base.items():
        in_scope = (scope_of == scope) if scope != "all" else pd.Series(True, index=errors.index)
        gt_n = max(b["num_objects"], 1.0)
        total_m = total_i = 0.0
        for f in REPAIR_FAMILIES + ("interaction", "all"):
            if f == "interaction":
                n = {"FN": 0, "FP": 0, "IDSW": 0}
                dm, di = (1.0 - b["MOTA"]) - total_m, (1.0 - b["IDF1"]) - total_i
                after = {"MOTA": float("nan"), "IDF1": float("nan")}
            else:
                e = errors[in_scope & (fam == f)] if f != "all" else errors[in_scope]
                n = {k: int((e["kind"] == k).sum()) for k in ("FN", "FP", "IDSW")}
                after = scores[f].get(scope, b)
                dm, di = after["MOTA"] - b["MOTA"], after["IDF1"] - b["IDF1"]
                if f != "all":
                    total_m, total_i = total_m + dm, total_i + di
            count = sum(n.values())
            rows.append({"scope": scope, "GT": int(b["num_objects"]), "repair": f, **n, "count": count,
                         "count_over_gt": count / gt_n,
                         "dMOTA": dm, "dIDF1": di, "MOTA": after["MOTA"], "IDF1": after["IDF1"],
                         "action": REPAIR_ACTIONS[f]})
    return base, pd.DataFrame(rows, columns=list(REPAIR_COLUMNS))


def causes_by_class(errors):
    """Per class, kind and cause: the count and its share of the class's errors of that kind."""
    import pandas as pd

    from mttjdt.data.categories import category_name

    cols = ["class", "kind", "cause", "count", "share"]
    if len(errors) == 0:
        return pd.DataFrame(columns=cols)
    t = (errors.assign(**{"class": errors["category"].map(lambda c: category_name(int(c)))})
         .groupby(["class", "kind", "cause"]).size().rename("count").reset_index())
    t["share"] = t["count"] / t.groupby(["class", "kind"])["count"].transform("sum")
    return t.sort_values(["class", "kind", "count"], ascending=[True, True, False]).reset_index(drop=True)[cols]


def format_causes_md(table, base: dict[str, float], title: str, repairs=None) -> str:
    """The repair table (scope ``all``; with ``repairs``) and the per-cause table as markdown, in percentage
    points; then one line per class."""
    lines = [f"# Why each error happened: {title}", "",
             f"MOTA {100 * base['MOTA']:.1f}%, IDF1 {100 * base['IDF1']:.1f}%; FN {int(base['FN'])}, FP "
             f"{int(base['FP'])}, IDSW {int(base['IDSW'])}.", ""]
    if repairs is not None and len(repairs):
        r_all = repairs[repairs["scope"] == "all"]
        lines += ["## What each repair gains", "",
                  "Each row repairs its errors alone on ground-truth identity (`mttjdt.eval.repair`); `count / GT` is "
                  "what it gains in MOTA if it removes exactly its errors. The rows down to `interaction` sum to "
                  f"100 - MOTA = {100 * (1 - base['MOTA']):.2f} points.", "",
                  "| repair | FN | FP | IDSW | count / GT (pp) | dMOTA (pp) | dIDF1 (pp) | what it does |",
                  "|---|---:|---:|---:|---:|---:|---:|---|"]
        for r in r_all.itertuples(index=False):
            cnt = "" if r.repair == "interaction" else f"{100 * r.count_over_gt:.2f}"
            lines.append(f"| {r.repair} | {r.FN:,} | {r.FP:,} | {r.IDSW:,} | {cnt} | {100 * r.dMOTA:+.2f} | "
                         f"{100 * r.dIDF1:+.2f} | {r.action} |")
        lines += ["", "## Per class", "", "| class | MOTA | IDF1 | FN | FP | IDSW | largest repair (dMOTA pp) | "
                  "interaction (pp) |", "|---|---:|---:|---:|---:|---:|---|---:|"]
        for scope, g in repairs[repairs["scope"] != "all"].groupby("scope", sort=False):
            fam = g[~g["repair"].isin(["interaction", "all"])]
            top = fam.loc[fam["dMOTA"].idxmax()] if len(fam) else None
            inter = g[g["repair"] == "interaction"]["dMOTA"].iloc[0]
            allr = g[g["repair"] == "all"].iloc[0]
            mota, idf1 = allr["MOTA"] - allr["dMOTA"], allr["IDF1"] - allr["dIDF1"]
            lines.append(f"| {scope} | {100 * mota:.1f}% | {100 * idf1:.1f}% | {allr['FN']:,} | {allr['FP']:,} | "
                         f"{allr['IDSW']:,} | " + (f"{top['repair']} ({100 * top['dMOTA']:+.2f})" if top is not None
                                                 else "") + f" | {100 * inter:+.2f} |")
        lines.append("")
    lines += ["## Causes", "", "dMOTA / dIDF1: what removing the errors of that cause alone adds (a miss inserted, a "
              "false positive dropped, a switch joined; scored by the evaluator).", "",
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
    all_errors, results, logs, gts = [], {}, {}, {}
    for seq in split.sequences:
        ev = gather_evidence(seq, data_dir, pred_dir, Path(det_dir) if det_dir else None, runner, progress)
        results[seq.name], gts[seq.name] = ev.result_rows, ev.gt_rows
        log = event_log(ev.gt_rows, ev.result_rows, seq.width, seq.height, cfg.protocol, cfg.classes)
        logs[seq.name] = log
        e = attribute_errors(log, ev, cfg.attribution)
        e.insert(0, "sequence", seq.name)
        all_errors.append(e)
    errors = pd.concat(all_errors, ignore_index=True)
    base, table = cost_of_causes(split.sequences, results, logs, errors, cfg, gts)
    _, repairs = repair_table(split.sequences, results, logs, errors, cfg, gts)
    by_class = causes_by_class(errors)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "errors.csv", out / "errors_by_cause.csv", out / "repairs.csv", out / "causes_by_class.csv",
             out / "errors_by_cause.md", out / "errors_by_cause.png"]
    for path, frame in zip(files[:4], (errors, table, repairs, by_class)):
        with atomic_write(path) as fh:
            frame.to_csv(fh, index=False, float_format="%.6g")
    title = f"{pred_dir} on {data_dir.name} ({cfg.protocol} protocol)"
    atomic_write_text(files[4], format_causes_md(table, base, title, repairs))
    write_causes_plot(table, files[5], f"what each cause of error costs: {data_dir.name}")
    atomic_write_text(out / "errors.json", json.dumps({"base": base, "weights": None if weights is None else
                                                       str(weights), "config": dataclasses.asdict(cfg)}, indent=2,
                                                      default=str))
    return ErrorAnalysis(errors=errors, by_cause=table, base=base, files=files, repairs=repairs, by_class=by_class)
