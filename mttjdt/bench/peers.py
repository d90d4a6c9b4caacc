"""Peer trackers on the same detections as ChainingX: ``mttjdt bench tracker --camera-motion DIR --peers``.

The camera-motion benchmark (:mod:`mttjdt.bench.camera`) makes one synthetic sequence per real camera-motion file
of VisDrone test-dev; this module runs the trackers users pick for moving cameras on exactly those detections:

- **boxmot 25.0.0**: BoT-SORT, OC-SORT, Deep OC-SORT, HybridSort, BoostTrack, ByteTrack, each at its published
  defaults (the ``default`` of every field of its ``configs/trackers/<name>.yaml``), appearance (ReID) off (the
  benchmark has detections, no pixels);
- **roboflow trackers 2.6.1**: SORT, ByteTrack, OC-SORT, BoT-SORT at their constructors' defaults;
- each tracker that has camera-motion compensation twice: off, and **given the true camera motion** through its own
  hook (boxmot's ``cmc.apply``, trackers' ``cmc.estimate`` return the benchmark's affine of the frame): the
  ceiling of any compensation it could estimate itself. The true-motion BoT-SORT is the oracle of issue 24;
- a small grid per tracker: its lost-track buffer at the published value and at 4x (long occlusions of long
  sequences), best per sequence (the favourable reading for the peer, as for ByteTrack in the camera benchmark).

The peers run in a virtual environment of their own (``scripts/peers_venv.sh``; their requirements clash with the
project's) through :mod:`mttjdt.bench.peers_runner`, executed by path with that environment's interpreter; this
package never imports them. Scores: IDF1 as py-motmetrics computes it (:func:`mttjdt.bench.camera.idf1`), and
HOTA, AssA, MOTA, IDSW from :func:`mttjdt.eval.evaluate_sequence` under the MOT protocol; per-frame update time as
the runner measures it (the peer's ``update`` call only).
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["PeerSpec", "default_peers", "find_peers_python", "export_sequence", "run_peers", "read_result",
           "score_rows", "peer_benchmark", "summarize", "PEERS_PYTHON_ENV", "RUNNER", "MAX_MS_PER_FRAME",
           "ORACLE_FAMILIES"]

#: Environment variable naming the peers' interpreter (default: ``.peers-venv/bin/python`` of the checkout).
PEERS_PYTHON_ENV = "MTTJDT_PEERS_PYTHON"
#: The runner executed in the peers' environment.
RUNNER = Path(__file__).with_name("peers_runner.py")
_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class PeerSpec:
    """One peer tracker configuration."""

    name: str  # column name in the table, e.g. boxmot/BotSort+truecmc/b160
    lib: str  # "boxmot" or "trackers"
    cls: str  # class name in the library
    cmc: str = "none"  # "none" or "true" (given the true camera motion)
    kwargs: dict = field(default_factory=dict)  # overrides of the published defaults

    def to_job(self) -> dict:
        return {"name": self.name, "file": self.file, "lib": self.lib, "cls": self.cls, "cmc": self.cmc,
                "kwargs": dict(self.kwargs)}

    @property
    def file(self) -> str:
        """The result files' stem (the name with ``/`` -> ``__``)."""
        return self.name.replace("/", "__")

    @property
    def family(self) -> str:
        """The tracker without its grid setting (the best grid point per sequence is taken within a family)."""
        return self.name.rsplit("/", 1)[0] if self.name.count("/") > 1 else self.name


#: Published lost-track buffers (frames) and the field that holds them, per tracker (boxmot YAML defaults;
#: trackers' constructor defaults). The grid adds 4x the value.
BUFFERS = {
    ("boxmot", "BotSort"): ("track_buffer", 40), ("boxmot", "OcSort"): ("max_age", 30),
    ("boxmot", "DeepOcSort"): ("max_age", 30), ("boxmot", "HybridSort"): ("max_age", 230),
    ("boxmot", "BoostTrack"): ("max_age", 60), ("boxmot", "ByteTrack"): ("track_buffer", 30),
    ("trackers", "SORTTracker"): ("lost_track_buffer", 30), ("trackers", "ByteTrackTracker"): ("lost_track_buffer", 30),
    ("trackers", "OCSORTTracker"): ("lost_track_buffer", 30), ("trackers", "BoTSORTTracker"): ("lost_track_buffer", 30),
}
#: Trackers with a camera-motion compensation hook.
HAS_CMC = {("boxmot", "BotSort"), ("boxmot", "DeepOcSort"), ("boxmot", "HybridSort"), ("boxmot", "BoostTrack"),
           ("trackers", "BoTSORTTracker")}


#: The true-motion tracker of issue 24: BoT-SORT given the true camera motion -- boxmot's, roboflow trackers', or the
#: original (NirAharon/BoT-SORT, where a checkout is given) -- best grid point per sequence (the favourable reading
#: for the oracle).
ORACLE_FAMILIES = ("boxmot/BotSort+truecmc", "trackers/BoTSORTTracker+truecmc", "botsort/BoTSORT+truecmc")
#: The original BoT-SORT's grid (the issue measured it at its best of 6 settings): lost-track buffer x first-stage
#: score threshold (its defaults: 30 frames, 0.6).
BOTSORT_GRID = tuple((b, h) for b in (30, 120) for h in (0.6, 0.5, 0.3))


def default_peers(grid: bool | tuple[str, ...] = True, botsort: bool = False) -> list[PeerSpec]:
    """Every peer at its published defaults, with and (where it has a hook) without the true camera motion;
    ``grid`` adds the 4x lost-track buffer of each (True), of none (False), or of the families named (a tuple of
    :attr:`PeerSpec.family` names, e.g. :data:`ORACLE_FAMILIES`: the full grid costs twice the time). ``botsort``
    adds the original BoT-SORT (needs its checkout, see :func:`run_peers`): at its defaults without motion, and given
    the true motion over :data:`BOTSORT_GRID` where its family is in the grid."""
    out = []
    for (lib, cls), (buf_field, buf) in BUFFERS.items():
        for cmc in (("none", "true") if (lib, cls) in HAS_CMC else ("none",)):
            base = f"{lib}/{cls}" + ("+truecmc" if cmc == "true" else "")
            wide = grid if isinstance(grid, bool) else base in grid
            for b in ((buf, 4 * buf) if wide else (buf,)):
                out.append(PeerSpec(f"{base}/b{b}", lib, cls, cmc, {buf_field: b}))
    if botsort:
        out.append(PeerSpec("botsort/BoTSORT/b30h0.6", "botsort", "BoTSORT", "none", {}))
        family = "botsort/BoTSORT+truecmc"
        wide = grid if isinstance(grid, bool) else family in grid
        for b, h in (BOTSORT_GRID if wide else ((30, 0.6),)):
            out.append(PeerSpec(f"{family}/b{b}h{h}", "botsort", "BoTSORT", "true",
                                {"track_buffer": b, "track_high_thresh": h}))
    return out


def find_peers_python(explicit: str | Path | None = None) -> Path | None:
    """The peers' interpreter: ``explicit``, else ``$MTTJDT_PEERS_PYTHON``, else the checkout's
    ``.peers-venv/bin/python`` once ``scripts/peers_venv.sh`` has finished it (its ``peers-versions.json``, written
    last, exists); None when there is none."""
    for cand in (explicit, os.environ.get(PEERS_PYTHON_ENV)):
        if cand and Path(cand).is_file():
            return Path(cand)
    venv = _ROOT / ".peers-venv"
    if (venv / "bin" / "python").is_file() and (venv / "peers-versions.json").is_file():
        return venv / "bin" / "python"
    return None


def export_sequence(seq, affines: np.ndarray, path: str | Path) -> Path:
    """Write one benchmark sequence's detections (frame t boxes, scores, classes) and true camera motion
    (``affines`` (F, 2, 3)) as the runner reads them."""
    frames, boxes, scores, classes = [], [], [], []
    for t, f in enumerate(seq.frames, start=1):
        frames.append(np.full(len(f.scores), t))
        boxes.append(np.asarray(f.boxes_xyxy, dtype=np.float64).reshape(-1, 4))
        scores.append(np.asarray(f.scores, dtype=np.float64))
        classes.append(np.asarray(f.classes, dtype=np.int64))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, frame=np.concatenate(frames) if frames else np.zeros(0, np.int64),
             boxes_xyxy=np.concatenate(boxes) if boxes else np.zeros((0, 4)),
             scores=np.concatenate(scores) if scores else np.zeros(0),
             classes=np.concatenate(classes) if classes else np.zeros(0, np.int64),
             affines=np.asarray(affines, dtype=np.float64).reshape(-1, 2, 3), num_frames=len(seq.frames),
             width=seq.width, height=seq.height)
    tmp.replace(path)
    return path


#: A peer whose median update time goes over this many milliseconds a frame (checked every 30 frames) is stopped and
#: recorded as too slow, and skipped on the later sequences: a tracker that alone cannot keep ~7 fps is no real-time
#: peer, and the slowest would hold the benchmark for hours (boxmot 25.0's HybridSort with its compensation on warps
#: its whole observation history each frame: ~1 s a frame; Deep OC-SORT with it ~190 ms). Raising it lets slower
#: peers finish; None removes the budget. The budget is wide of the peers that keep it (boxmot's true-motion
#: BoT-SORT: ~25 ms) so that other work on the machine does not stop them.
MAX_MS_PER_FRAME = 150.0


def run_peers(jobs: list[dict], specs: list[PeerSpec], python: str | Path, work: str | Path,
              max_ms_per_frame: float | None = MAX_MS_PER_FRAME, log=print, job_name: str = "peers_job",
              check_after: int = 30, botsort_repo: str | Path | None = None) -> None:
    """Run every spec on every ``{"name", "npz", "out"}`` job in the peers' interpreter (one process; finished
    results are kept, so a rerun resumes; a peer over ``max_ms_per_frame`` -- checked every ``check_after`` frames --
    is recorded as too slow). The job is
    written to ``work/<job_name>.json`` (runs on other seeds in the same ``work`` at once need other names).
    ``botsort_repo``: a checkout of NirAharon/BoT-SORT (its ``tracker/`` folder) for the ``botsort`` specs.
    RuntimeError with the runner's last output when it fails."""
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    job_file = work / f"{job_name}.json"
    job_file.write_text(json.dumps({"sequences": jobs, "trackers": [s.to_job() for s in specs],
                                    "max_ms_per_frame": max_ms_per_frame, "check_after": int(check_after),
                                    "botsort_repo": None if botsort_repo is None else str(botsort_repo)}, indent=1))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.setdefault("OMP_NUM_THREADS", "1")
    proc = subprocess.Popen([str(python), str(RUNNER), str(job_file)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    tail: list[str] = []
    assert proc.stdout is not None
    for line in proc.stdout:
        tail = (tail + [line.rstrip()])[-20:]
        if log is not None:
            log(line.rstrip())
    if proc.wait() != 0:
        raise RuntimeError("the peers' runner failed:\n" + "\n".join(tail))


def read_result(out_dir: Path, spec: PeerSpec) -> tuple[np.ndarray | None, dict]:
    """A finished run's rows (R, 10) and timing (None rows and the error when it failed)."""
    meta = json.loads((out_dir / f"{spec.file}.json").read_text())
    if "error" in meta:
        return None, meta
    txt = out_dir / f"{spec.file}.txt"
    rows = np.loadtxt(txt, delimiter=",", ndmin=2) if txt.stat().st_size else np.zeros((0, 10))
    return rows.reshape(-1, 10), meta


def score_rows(gt: np.ndarray, res: np.ndarray) -> dict[str, float]:
    """IDF1 (py-motmetrics at IoU 0.5, as the camera benchmark scores), HOTA, AssA, MOTA, IDSW (MOT protocol of
    :func:`mttjdt.eval.evaluate_sequence`) of result rows against the benchmark's GT rows (both
    ``frame,id,x,y,w,h,...``)."""
    from mttjdt.bench.camera import idf1
    from mttjdt.eval import evaluate_sequence

    m = evaluate_sequence(gt, res, None, None, protocol="mot", gt_format="motchallenge").metrics
    return {"IDF1": idf1(gt, res), "HOTA": float(m["HOTA"]), "AssA": float(m["AssA"]), "MOTA": float(m["MOTA"]),
            "IDSW": int(m["IDSW"])}


def peer_benchmark(gmc_dir: str | Path, work: str | Path, python: str | Path, names: list[str] | None = None,
                   scene_seeds: tuple[int, ...] = (0, 1), specs: list[PeerSpec] | None = None, ours=None,
                   cfg=None, max_ms_per_frame: float | None = MAX_MS_PER_FRAME, log=print,
                   botsort_repo: str | Path | None = None) -> list[dict]:
    """Every (scene seed, sequence, tracker) scored: ChainingX (``ours``, default the ``mttjdt`` preset, paired
    boxes, no camera motion given) and every peer spec on the same detections. One dict per row: ``seed,
    sequence, frames, tracker, family, cmc, IDF1, HOTA, AssA, MOTA, IDSW, ms_per_frame`` (``error`` for a peer
    that failed). Detections and peer results stay in ``work`` (a rerun resumes). ``botsort_repo``: for the
    original BoT-SORT's specs (:func:`default_peers` with ``botsort=True``)."""
    import dataclasses

    from mttjdt.bench.camera import CameraBenchConfig, camera_files, gt_rows, make_sequence, run_tracker
    from mttjdt.data.camera_motion import read_gmc_file
    from mttjdt.tracking.config import preset

    cfg = cfg or CameraBenchConfig()
    ours = ours if ours is not None else preset("mttjdt")
    specs = specs if specs is not None else default_peers()
    work = Path(work)
    files = camera_files(gmc_dir, names)
    jobs, rows, gts = [], [], {}
    for seed in scene_seeds:
        c = dataclasses.replace(cfg, seed=int(seed))
        for f in files:
            name = f.name[4:-4]
            affines = read_gmc_file(f)
            seq = make_sequence(name, affines, c)
            gt = gt_rows(seq)
            key = (int(seed), name)
            gts[key] = (gt, len(seq))
            npz = export_sequence(seq, affines, work / f"seed{seed}" / f"{name}.npz")
            jobs.append({"name": f"seed{seed}/{name}", "npz": str(npz), "out": str(work / f"seed{seed}" / name)})
            times: list[float] = []
            res = run_tracker(seq, ours, use_pairs=True, times=times)
            rows.append({"seed": int(seed), "sequence": name, "frames": len(seq), "tracker": "mttjdt/ChainingX",
                         "family": "mttjdt/ChainingX", "cmc": "chain", **score_rows(gt, res),
                         "ms_per_frame": 1e3 * float(np.median(times)) if times else 0.0})
            if log is not None:
                log(f"seed {seed} {name}: ChainingX IDF1 {rows[-1]['IDF1']:.4f}")
    run_peers(jobs, specs, python, work, max_ms_per_frame=max_ms_per_frame, log=log,
              job_name="peers_job_seeds" + "-".join(str(int(s)) for s in scene_seeds), botsort_repo=botsort_repo)
    for job in jobs:
        seed_s, name = job["name"].split("/", 1)
        seed = int(seed_s[4:])
        gt, n = gts[(seed, name)]
        for spec in specs:
            res, meta = read_result(Path(job["out"]), spec)
            row = {"seed": seed, "sequence": name, "frames": n, "tracker": spec.name, "family": spec.family,
                   "cmc": spec.cmc}
            if res is None:
                rows.append({**row, "error": meta.get("error", "failed")})
                continue
            rows.append({**row, **score_rows(gt, res), "ms_per_frame": float(meta["median_ms"])})
    return rows


def summarize(rows: list[dict]):
    """Per (seed, sequence): ChainingX, the best peer (every peer's every grid point), the true-motion BoT-SORT
    (:data:`ORACLE_FAMILIES`, best grid point and library) and the gains; a pandas DataFrame."""
    import pandas as pd

    df = pd.DataFrame([r for r in rows if not isinstance(r.get("error"), str)])  # a CSV's rows carry error = NaN
    out = []
    for (seed, seq), g in df.groupby(["seed", "sequence"], sort=False):
        ours = g[g["tracker"] == "mttjdt/ChainingX"].iloc[0]
        peers = g[g["tracker"] != "mttjdt/ChainingX"]
        best = peers.loc[peers["IDF1"].idxmax()]
        oracle = peers[peers["family"].isin(ORACLE_FAMILIES)]
        orc = oracle.loc[oracle["IDF1"].idxmax()] if len(oracle) else None
        out.append({"seed": seed, "sequence": seq, "frames": int(ours["frames"]), "mttjdt_IDF1": ours["IDF1"],
                    "mttjdt_MOTA": ours["MOTA"], "best_peer": best["tracker"], "best_peer_IDF1": best["IDF1"],
                    "oracle": orc["tracker"] if orc is not None else "",
                    "oracle_IDF1": orc["IDF1"] if orc is not None else float("nan"),
                    "oracle_MOTA": orc["MOTA"] if orc is not None else float("nan"),
                    "gain_vs_best_peer": ours["IDF1"] - best["IDF1"],
                    "gain_vs_oracle": ours["IDF1"] - (orc["IDF1"] if orc is not None else float("nan"))})
    return pd.DataFrame(out)
