"""The ``training_stages`` report block: how each packaged model was trained, stage by stage, from the model cards
(``mttjdt/model/weights/*.json`` and the superseded ones): what each stage started from, its steps, step time,
threads and CPU-hours, the machine, the command that resumes or repeats it, and what the same steps take on the
AVX2 kind, from a step time measured there (docs/training.md)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from mttjdt.errors import InputError
from mttjdt.studies.report_io import read_csv

__all__ = ["training_stages_block", "read_cards"]


def read_cards(folders) -> dict[str, dict]:
    """Every model card (``*.json`` with ``name`` and ``training``) in ``folders``, by model name."""
    cards = {}
    for folder in folders:
        for path in sorted(Path(folder).glob("*.json")):
            try:
                card = json.loads(path.read_text())
            except ValueError as exc:
                raise InputError(f"not a model card: {exc}", path) from None
            if isinstance(card, dict) and "name" in card and "training" in card:
                cards[card["name"]] = card
    return cards


def _lineage_order(cards: dict[str, dict]) -> list[str]:
    """Parents before children (a card's ``training.init_weights`` names its parent), then by name."""
    order: list[str] = []

    def visit(name: str, seen: tuple = ()) -> None:
        if name in order or name not in cards or name in seen:
            return
        parent = cards[name]["training"].get("init_weights")
        if parent:
            visit(parent, seen + (name,))
        order.append(name)

    for name in sorted(cards):
        visit(name)
    return order


_SCRIPT = re.compile(r"^(\w+=\S+\s+)*scripts/")


def _train_command(card: dict) -> str:
    cmds = card.get("command") or []
    cmds = [cmds] if isinstance(cmds, str) else cmds
    # a training command: `mttjdt train ...`, or a script, perhaps after environment settings (`A=b scripts/...`)
    train = [c for c in cmds if "mttjdt train" in c or _SCRIPT.match(c)]
    return train[-1] if train else ""


def _avx2_step_s(folder: Path) -> float | None:
    """Median seconds per step of the timed trainings in a ``costs.csv`` from the AVX2 kind."""
    costs = read_csv(folder / "costs.csv")
    t = costs[(costs["stage"] == "train") & costs["wall_s"].notna() & (costs["cpu_kind"] == "AVX2")]
    if t.empty:
        return None
    return float((t["wall_s"] / t["steps"]).median())


def training_stages_block(sources: dict[str, Path]) -> str:
    """``sources``: folders of model cards (any labels), and optionally ``avx2=FOLDER`` with a ``costs.csv`` whose
    timed trainings ran on the AVX2 kind (their architecture: the default model's width, 2 threads, fp32)."""
    avx2 = sources.get("avx2")
    cards = read_cards(p for k, p in sources.items() if k != "avx2")
    if not cards:
        raise InputError("training_stages: no model card (*.json with name and training) in the folders given")
    step_avx2 = _avx2_step_s(avx2) if avx2 is not None else None
    out = ["| stage (model) | starts from | steps | step time | threads | CPU-h | machine | the same steps on the "
           "AVX2 kind | command |", "|---|---|---:|---:|---:|---:|---|---:|---|"]
    for name in _lineage_order(cards):
        c = cards[name]
        t = c["training"]
        cfg = t.get("config") or {}
        steps, secs = int(t.get("steps") or 0), float(t.get("elapsed_s") or 0.0)
        threads = int(cfg.get("num_threads") or 0)
        cpu_h = f"{secs * threads / 3600:.1f}" if threads else "?"
        machine = (c.get("compute") or "").split(";")[0].split(":")[0].strip()
        width = (cfg.get("model") or {}).get("backbone_width")
        same = ""
        if step_avx2 is not None and width == 32:
            same = f"{steps * step_avx2 / 3600:.1f} h at 2 threads"
        parent = t.get("init_weights") or "scratch"
        out.append(f"| `{name}` | {parent} | {steps:,} | {secs / 60:.0f} min | {threads or '?'} | {cpu_h} | "
                   f"{machine} | {same or '—'} | `{_train_command(c)}` |")
    out += ["", "Step time is the training loop's own clock (what `time_budget_s` budgets), CPU-h = step time x "
            "threads. Each stage is one `mttjdt train` run: it writes `last.pt` every `checkpoint_every` steps and "
            "`--resume` continues it exactly; the next stage starts from its `model.pt` (`--init-weights`, or "
            "`--prune` for a narrower model)."]
    if step_avx2 is not None:
        out.append(f"The AVX2 column: the stage's steps at {step_avx2:.2f} s a step, the median of the default "
                   "model's width trained with 2 threads in fp32 on the AVX2 kind (Table 2's AVX2 seeds, "
                   "`costs.csv`); other widths were not timed there.")
    return "\n".join(out) + "\n"
