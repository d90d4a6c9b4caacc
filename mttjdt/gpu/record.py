"""The wall-clock budget and the JSON record of the GPU run (:mod:`mttjdt.gpu.run`): :class:`Budget`,
:class:`RunRecord` (rewritten atomically after every change), the phase recorder and the console log."""

from __future__ import annotations

import json
import math
import time
import traceback
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

__all__ = ["Budget", "RunRecord"]

class Budget:
    """The run's wall-clock budget, counted from ``t0`` (epoch seconds; the shell script's start)."""

    def __init__(self, total_s: float, t0: float | None = None):
        self.total_s = float(total_s)
        self.t0 = float(t0) if t0 is not None else time.time()

    def elapsed(self) -> float:
        return time.time() - self.t0

    def remaining(self) -> float:
        return self.total_s - self.elapsed()

    def deadline(self, share_end: float) -> float:
        """Epoch time at which a cumulative share ``share_end`` of the budget is used."""
        return self.t0 + self.total_s * share_end

    @staticmethod
    def left(deadline: float) -> float:
        return deadline - time.time()


def _clean(obj):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python, tuples -> lists, Paths -> str."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "item") and callable(obj.item) and getattr(obj, "ndim", 1) == 0:
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    return str(obj)


class RunRecord:
    """The JSON record of the run, rewritten atomically after every change (a kill leaves the last state)."""

    def __init__(self, path: Path, data: dict[str, Any]):
        self.path = Path(path)
        self.data = data
        self.write()

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def update(self, section: str, values: dict[str, Any]) -> None:
        self.data.setdefault(section, {}).update(values)
        self.write()

    def write(self) -> None:
        from mttjdt.fileio import atomic_write_text

        atomic_write_text(self.path, json.dumps(_clean(self.data), indent=2, allow_nan=False) + "\n")


def _log(msg: str) -> None:
    print(f"[gpu_run {time.strftime('%H:%M:%S')}] {msg}", flush=True)


@contextmanager
def _phase(rec: RunRecord, name: str, budget: Budget, deadline: float) -> Iterator[dict[str, Any]]:
    """Record a phase: status running -> ok / failed (with the error), its seconds and its deadline."""
    t0 = time.time()
    info: dict[str, Any] = {"status": "running", "start_s": round(t0 - budget.t0, 2),
                            "deadline_s": round(deadline - budget.t0, 2)}
    rec.data.setdefault("phases", {})[name] = info
    rec.write()
    _log(f"phase {name}: {max(deadline - t0, 0):.0f} s until its deadline")
    try:
        yield info
        if info["status"] == "running":
            info["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - a failed phase is recorded; the run goes on with the next one
        info["status"] = "failed"
        info["error"] = f"{type(exc).__name__}: {exc}"[:1000]
        info["traceback"] = traceback.format_exc()[-3000:]
        _log(f"phase {name} FAILED: {info['error']}")
    finally:
        info["seconds"] = round(time.time() - t0, 2)
        rec.write()
