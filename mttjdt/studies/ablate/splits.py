"""What the ablation reads of its data splits: a cheap content fingerprint, and a first-frames subset."""

from __future__ import annotations

import hashlib
from pathlib import Path

from mttjdt.fileio import atomic_write_text

__all__ = ["first_frames_split", "split_fingerprint"]


def first_frames_split(src: str | Path, dst: str | Path, num_frames: int) -> Path:
    """A split with the first ``num_frames`` frames of every sequence of ``src``: frames symlinked (copied where
    links are not possible), annotation lines of later frames dropped. Rebuilt from scratch each time (cheap)."""
    import os
    import shutil

    src, dst = Path(src), Path(dst)
    if dst.exists():
        shutil.rmtree(dst)
    (dst / "annotations").mkdir(parents=True)
    for seq_dir in sorted(p for p in (src / "sequences").iterdir() if p.is_dir()):
        images = sorted(p for p in seq_dir.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))[:num_frames]
        out_seq = dst / "sequences" / seq_dir.name
        out_seq.mkdir(parents=True)
        for img in images:
            try:
                os.symlink(img.resolve(), out_seq / img.name)
            except OSError:
                shutil.copy2(img, out_seq / img.name)
        ann = src / "annotations" / f"{seq_dir.name}.txt"
        if ann.is_file():
            keep = [ln for ln in ann.read_text().splitlines(keepends=True)
                    if ln.strip() and int(float(ln.split(",", 1)[0])) <= num_frames]
            atomic_write_text(dst / "annotations" / ann.name, "".join(keep))
    return dst


def split_fingerprint(root: str | Path) -> str:
    """Hash of a VisDrone split's content that matters here: every annotation file's bytes and every sequence's
    name and frame count (images are not read, so this is cheap)."""
    root = Path(root)
    h = hashlib.sha256()
    ann = root / "annotations"
    if ann.is_dir():
        for p in sorted(ann.glob("*.txt")):
            h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    seqs = root / "sequences"
    if seqs.is_dir():
        for d in sorted(p for p in seqs.iterdir() if p.is_dir()):
            n = sum(1 for q in d.iterdir() if q.suffix.lower() in (".jpg", ".jpeg", ".png"))
            h.update(f"{d.name}:{n}\0".encode())
    return h.hexdigest()[:16]
