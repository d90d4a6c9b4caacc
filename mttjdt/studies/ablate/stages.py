"""The network-facing steps of a run (train, detect, track, evaluate): the :class:`AblationStages` protocol and
:class:`TorchStages`, the real implementation; tests hand in a fake to check the bookkeeping alone."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Protocol, Sequence

from mttjdt.studies.ablate.manifests import jsonable
from mttjdt.studies.ablate.plan import AblationConfig, Budget, RunSpec
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_text

__all__ = ["CHECKPOINT_NAME", "AblationStages", "TorchStages", "retrack_caches", "retrack_dir", "track_and_score"]

#: The final model file a training stage leaves in its folder (what ``mttjdt.train.loop.train`` writes).
CHECKPOINT_NAME = "model.pt"


class AblationStages(Protocol):
    """The three expensive steps of a run. Implementations must write their outputs atomically."""

    def base_configs(self) -> tuple[Any, Any]:
        """``(ModelConfig, training config)`` the module switches and overrides are applied to."""

    def train(self, train_dir: Path, run_dir: Path, spec: RunSpec, budget: Budget, resume: bool,
              progress: bool) -> dict[str, Any]:
        """Train ``spec.model_cfg`` with ``spec.train_cfg`` and ``spec.seed`` on ``train_dir`` within ``budget``;
        write ``run_dir / CHECKPOINT_NAME``; return facts for the manifest (e.g. steps, seconds). ``resume``: a
        previous attempt with the same fingerprint was interrupted; continue from its last checkpoint if possible."""

    def detect(self, checkpoint: Path, eval_dir: Path, model_cfg: Any, jobs: Sequence[tuple[Path, Any]],
               progress: bool) -> None:
        """Run the network of ``checkpoint`` once over every sequence of ``eval_dir`` and, for each ``(out_dir,
        post_cfg)`` of ``jobs``, write ``out_dir/<seq>.dets.npz``: the paired detections decoded and suppressed
        with that post-processing config (:func:`mttjdt.infer.stream.save_detection_cache` format). A sequence
        whose caches all exist already is skipped (the caller guarantees they are current)."""

    def track(self, det_dir: Path, out_dir: Path, tracker_cfg: Any, use_chain: bool, frame_rate: int) -> None:
        """Re-run a tracker over the detection caches of ``det_dir``, writing ``out_dir/<seq>.txt``."""

    def evaluate(self, gt_root: Path, pred_dir: Path, protocol: str, classes: str) -> dict[str, Any]:
        """Overall metrics of the results in ``pred_dir`` (rates as fractions) plus ``"per_sequence"``:
        ``{sequence: {metric: value}}``."""


class _RecordingBackend:
    """Wraps a backend and keeps the last frame's meta, raw head outputs and locations, so one network pass can be
    decoded with several post-processing configs."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.meta = self.raw = self.loc = None

    def prepare(self, image_rgb):
        x, self.meta = self.inner.prepare(image_rgb)
        return x, self.meta

    def extract(self, x):
        return self.inner.extract(x)

    def head(self, feats_prev, feats_cur):
        self.raw = self.inner.head(feats_prev, feats_cur)
        return self.raw

    def locations(self, x):
        self.loc = self.inner.locations(x)
        return self.loc


class TorchStages:
    """The real stages: :func:`mttjdt.train.loop.train`, :func:`mttjdt.infer.stream.track_sources`,
    :func:`mttjdt.infer.stream.retrack_cache` and :func:`mttjdt.eval.evaluate`.

    ``base_train``: the training config every configuration starts from (default: the ``cpu`` named config).
    ``precision``: of detection (``auto``, ``fp32``, ``bf16``; :mod:`mttjdt.precision`).
    """

    def __init__(self, device: str = "cpu", frame_rate: int = 30, base_train: Any | None = None, threads: int = 0,
                 backbone_weights: str | Path | None = None, precision: str = "auto"):
        self.backbone_weights = backbone_weights
        self.precision = precision
        self.device = device
        self.frame_rate = frame_rate
        self.threads = threads
        self._base_train = base_train

    def base_configs(self):
        from mttjdt.train.config import named_config

        base = self._base_train if self._base_train is not None else named_config("cpu")
        return base.model, base

    def train(self, train_dir, run_dir, spec, budget, resume, progress):
        from mttjdt.train.loop import train

        train_cfg = dataclasses.replace(spec.train_cfg, num_threads=self.threads) if self.threads else spec.train_cfg
        t0 = time.perf_counter()
        info = train(train_dir, run_dir, train_cfg, resume=resume, progress_bar=progress,
                     backbone_weights=self.backbone_weights)
        if info.get("interrupted"):
            raise RuntimeError(f"training in {run_dir} stopped before its budget")
        facts = {k: v for k, v in info.items() if isinstance(v, (int, float, str, bool))}
        facts["wall_s"] = time.perf_counter() - t0
        facts.update(machine_facts(train_cfg))  # what a study's cost table says each training ran on
        return facts

    def detect(self, checkpoint, eval_dir, model_cfg, jobs, progress):
        from tqdm.auto import tqdm

        from mttjdt.data.visdrone import open_split
        from mttjdt.infer.stream import OnlineTracker, TorchBackend, save_detection_cache
        from mttjdt.model import load_checkpoint
        from mttjdt.model.postprocess import decode_paired
        from mttjdt.tracking.config import preset

        model, model_cfg, _ = load_checkpoint(checkpoint, expected_config=model_cfg)
        tee = _RecordingBackend(TorchBackend(model, model_cfg, device=self.device, precision=self.precision,
                                             threads=self.threads or None))
        (_, first_post), rest = jobs[0], list(jobs[1:])
        # OnlineTracker.detect does the pairing with the cached previous frame; its tracker is not used
        online = OnlineTracker(tee, first_post, preset("mttjdt"), frame_rate=self.frame_rate)
        split = open_split(eval_dir, require_annotations=False)
        for seq in split.sequences:
            outs = [Path(d) / f"{seq.name}.dets.npz" for d, _ in jobs]
            if all(p.is_file() for p in outs):
                continue
            online.reset()
            frames, dets = [], [[] for _ in jobs]
            for t in tqdm(range(1, seq.num_frames + 1), desc=seq.name, disable=not progress, leave=False):
                d0, _ = online.detect(seq.image(t))
                frames.append(t)
                dets[0].append(d0)
                for k, (_, post) in enumerate(rest, start=1):
                    dets[k].append(decode_paired(tee.raw, *tee.loc, post, tee.meta))
            for path, d in zip(outs, dets):
                save_detection_cache(path, frames, d)

    def track(self, det_dir, out_dir, tracker_cfg, use_chain, frame_rate):
        retrack_dir(det_dir, out_dir, tracker_cfg, use_chain, frame_rate=frame_rate)

    def evaluate(self, gt_root, pred_dir, protocol, classes):
        from mttjdt.eval import evaluate

        res = evaluate(gt_root, pred_dir, protocol=protocol, classes=classes)
        out = dict(res.overall)
        out["per_sequence"] = {str(k): dict(v) for k, v in res.per_sequence.items()}
        return out


def machine_facts(train_cfg=None) -> dict[str, Any]:
    """The CPU (model name and kind) and torch threads of the process, and a training's precision, for a stage
    manifest (what a study's cost table says each stage ran on)."""
    import torch

    from mttjdt.precision import detect_capabilities

    caps = detect_capabilities()
    threads = int(getattr(train_cfg, "num_threads", 0) or 0) or int(torch.get_num_threads())  # what training set
    return {"cpu_name": caps.cpu_name, "cpu_kind": caps.kind, "threads": threads,
            **({"train_precision": str(getattr(train_cfg, "precision", ""))} if train_cfg is not None else {})}


def retrack_dir(det_dir: Path, out_dir: Path, tracker_cfg, use_chain: bool, frame_rate: int = 30) -> list[str]:
    """Re-run a tracker over every ``<seq>.dets.npz`` of ``det_dir``, writing ``out_dir/<seq>.txt``."""
    from mttjdt.infer.stream import load_detection_cache

    caches = sorted(Path(det_dir).glob("*.dets.npz"))
    if not caches:
        raise InputError("no detection caches (<seq>.dets.npz) to re-track", det_dir)
    loaded = {p.name[: -len(".dets.npz")]: load_detection_cache(p) for p in caches}
    return retrack_caches(loaded, out_dir, tracker_cfg, use_chain, frame_rate)


def retrack_caches(caches: dict[str, list], out_dir: Path, tracker_cfg, use_chain: bool, frame_rate: int = 30,
                   class_by_track: bool = False) -> list[str]:
    """Re-run a tracker over detection caches already read (sequence name -> :func:`load_detection_cache`'s list),
    writing ``out_dir/<seq>.txt``; ``class_by_track``: every row labelled with its track's vote, as ``mttjdt track``
    writes (:func:`~mttjdt.tracking.relabel.relabel_by_track`)."""
    from mttjdt.data.visdrone import write_results
    from mttjdt.infer.stream import retrack_cache
    from mttjdt.tracking.relabel import relabel_by_track

    for name, cache in caches.items():
        rows, _ = retrack_cache(cache, tracker_cfg, use_chain=use_chain, frame_rate=frame_rate)
        # rows (M, 8): frame, id, x1, y1, x2, y2, score, category
        classes = relabel_by_track(rows[:, 1], rows[:, 7], rows[:, 6]) if class_by_track else rows[:, 7]
        write_results(Path(out_dir) / f"{name}.txt", rows[:, 0], rows[:, 1], rows[:, 2:6], rows[:, 6], classes)
    return list(caches)


def track_and_score(stages, det_dir: Path, run_dir: Path, eval_dir: Path, tracker_cfg, use_chain: bool,
                     cfg: AblationConfig) -> dict[str, Any]:
    res_dir = run_dir / "results"
    res_dir.mkdir(parents=True, exist_ok=True)
    for stale in res_dir.glob("*.txt"):  # from an earlier attempt with other settings
        stale.unlink()
    stages.track(det_dir, res_dir, tracker_cfg, use_chain, cfg.frame_rate)
    metrics = stages.evaluate(eval_dir, res_dir, cfg.protocol, cfg.classes)
    atomic_write_text(run_dir / "metrics.json", json.dumps(jsonable(metrics), indent=2))
    return metrics
