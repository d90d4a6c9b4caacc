"""The peers on a model's own detections: ``mttjdt bench tracker --peers --detections RESULTS --data SPLIT``.

The camera-motion benchmark (:mod:`mttjdt.bench.peers`) gives every tracker synthetic detections; this gives them
what a packaged model really detects: the detection caches ``<seq>.dets.npz`` that ``mttjdt track`` writes beside
its results (the boxes at t, their scores and categories; the paired boxes are ChainingX's alone). The peers run on
exactly those boxes (:mod:`mttjdt.bench.peers_runner`, in their own environment), each at its published defaults,
with and without the true camera motion where the split has it (``camera_motion/GMC-<seq>.txt``, as
``mttjdt synth`` writes it); ChainingX's row is ``mttjdt track``'s own result files (the packaged model's tracker
thresholds). Every row is scored like the model's card: the official VisDrone protocol over the whole split
(:func:`mttjdt.eval.evaluate`: the ten categories, ignored regions), MOTA, IDF1, HOTA, AssA, IDSW, plus the peer's
median per-frame update time.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from mttjdt.bench.peers import MAX_MS_PER_FRAME, PeerSpec, default_peers, read_result, run_peers
from mttjdt.errors import InputError

__all__ = ["export_cache", "peers_on_detections"]

CHAINX = "mttjdt/ChainingX"


def export_cache(cache_path: str | Path, affines: np.ndarray, num_frames: int, width: int, height: int,
                 path: str | Path) -> Path:
    """Write one sequence's cached detections (the boxes at t of the paired boxes (D, 2, 4), scores, categories)
    and its camera motion ``affines`` (F, 2, 3) as the peers' runner reads them."""
    try:
        z = np.load(cache_path)
        frame, boxes, scores, classes = z["frame"], z["boxes_xyxy"], z["scores"], z["classes"]
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"not a detection cache written by mttjdt track: {exc}", cache_path) from None
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 2, 4)[:, 1]  # (D, 4): the box at t
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, frame=np.asarray(frame, np.int64), boxes_xyxy=boxes, scores=np.asarray(scores, np.float64),
             classes=np.asarray(classes, np.int64), affines=np.asarray(affines, np.float64).reshape(-1, 2, 3),
             num_frames=int(num_frames), width=int(width), height=int(height))
    tmp.replace(path)
    return path


def _scores(split_dir: Path, results: Path) -> dict:
    from mttjdt.eval import evaluate

    m = evaluate(split_dir, results, protocol="visdrone").overall
    return {"MOTA": float(m["MOTA"]), "IDF1": float(m["IDF1"]), "HOTA": float(m["HOTA"]), "AssA": float(m["AssA"]),
            "IDSW": int(m["IDSW"])}


def _tracker_ms(results_dir: Path) -> float:
    """ChainingX's per-frame time as ``mttjdt track`` measured it (its manifest: the median of the sequences'
    median tracker times); NaN when the manifest lacks it."""
    import json

    try:
        done = json.loads((results_dir / "manifest.json").read_text())["done"]
        return float(np.median([float(v["median_ms"]["tracker"]) for v in done.values()]))
    except (OSError, ValueError, KeyError, TypeError):
        return float("nan")


def peers_on_detections(split_dir: str | Path, results_dir: str | Path, work: str | Path, python: str | Path,
                        specs: list[PeerSpec] | None = None, max_ms_per_frame: float | None = MAX_MS_PER_FRAME,
                        log=print, botsort_repo: str | Path | None = None) -> list[dict]:
    """ChainingX (``results_dir``'s ``<seq>.txt``) and every peer spec on ``results_dir``'s ``<seq>.dets.npz``,
    scored on the split. One dict per tracker: ``tracker, family, cmc, MOTA, IDF1, HOTA, AssA`` (fractions),
    ``IDSW, ms_per_frame`` (ChainingX's: the tracker time ``mttjdt track`` measured, in its manifest), ``error``
    for a peer that failed on a sequence. Peer results stay in ``work``."""
    from mttjdt.data.camera_motion import read_gmc_file
    from mttjdt.data.visdrone import open_split

    split_dir, results_dir, work = Path(split_dir), Path(results_dir), Path(work)
    split = open_split(split_dir)
    specs = specs if specs is not None else default_peers(grid=False)
    jobs, have_motion = [], True
    for seq in split.sequences:
        cache = results_dir / f"{seq.name}.dets.npz"
        if not cache.is_file() or not (results_dir / f"{seq.name}.txt").is_file():
            raise InputError(f"no {seq.name}.txt / {seq.name}.dets.npz (run mttjdt track --data {split_dir} --out "
                             f"{results_dir} first)", results_dir)
        gmc = split_dir / "camera_motion" / f"GMC-{seq.name}.txt"
        if gmc.is_file():
            affines = read_gmc_file(gmc)
        else:
            have_motion = False
            affines = np.tile(np.eye(2, 3), (seq.num_frames, 1, 1))
        npz = export_cache(cache, affines, seq.num_frames, seq.width, seq.height, work / f"{seq.name}.npz")
        jobs.append({"name": seq.name, "npz": str(npz), "out": str(work / seq.name)})
    if not have_motion:  # no true camera motion to give: the true-motion variants are left out
        specs = [s for s in specs if s.cmc != "true"]
    run_peers(jobs, specs, python, work, max_ms_per_frame=max_ms_per_frame, log=log, job_name="peers_job_detections",
              botsort_repo=botsort_repo)
    rows = [{"tracker": CHAINX, "family": CHAINX, "cmc": "chain", **_scores(split_dir, results_dir),
             "ms_per_frame": _tracker_ms(results_dir)}]
    for spec in specs:
        folder = work / "results" / spec.file
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        times, error = [], None
        for job in jobs:
            res, meta = read_result(Path(job["out"]), spec)
            if res is None:
                error = meta.get("error", "failed")
                break
            shutil.copyfile(Path(job["out"]) / f"{spec.file}.txt", folder / f"{job['name']}.txt")
            times.append(float(meta["median_ms"]))
        row = {"tracker": spec.name, "family": spec.family, "cmc": spec.cmc}
        if error is not None:
            rows.append({**row, "error": error})
            continue
        rows.append({**row, **_scores(split_dir, folder), "ms_per_frame": float(np.median(times))})
    return rows
