"""A tiny VisDrone-layout split for tests: coloured rectangles moving over noise (independent of data/synth)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

#: One BGR colour per category 1..10 (distinct, saturated).
COLORS = {1: (0, 0, 255), 2: (0, 255, 0), 3: (255, 0, 0), 4: (0, 255, 255), 5: (255, 0, 255),
          6: (255, 255, 0), 7: (0, 128, 255), 8: (128, 0, 255), 9: (255, 128, 0), 10: (128, 255, 0)}


def make_tiny_split(root: Path, n_seq: int = 1, n_frames: int = 5, width: int = 128, height: int = 96,
                    n_obj: int = 3, seed: int = 0, ignored: bool = False, categories=(1, 4, 9)) -> Path:
    """Write root/sequences/<seq>/0000001.jpg... and root/annotations/<seq>.txt; returns root."""
    rng = np.random.default_rng(seed)
    root = Path(root)
    for s in range(n_seq):
        name = f"seq{s:02d}"
        (root / "sequences" / name).mkdir(parents=True, exist_ok=True)
        (root / "annotations").mkdir(parents=True, exist_ok=True)
        objs = []
        for i in range(n_obj):
            w, h = rng.integers(14, 30, size=2)
            x, y = rng.uniform(4, width - w - 4), rng.uniform(4, height - h - 4)
            vx, vy = rng.uniform(-2, 2, size=2)
            objs.append([i + 1, x, y, float(w), float(h), vx, vy, int(categories[i % len(categories)])])
        rows = []
        bg = rng.integers(60, 120, size=(height, width, 3)).astype(np.uint8)
        for t in range(1, n_frames + 1):
            img = bg.copy()
            for oid, x, y, w, h, vx, vy, cat in objs:
                xt = float(np.clip(x + vx * (t - 1), 0, width - w))
                yt = float(np.clip(y + vy * (t - 1), 0, height - h))
                cv2.rectangle(img, (int(round(xt)), int(round(yt))), (int(round(xt + w)) - 1, int(round(yt + h)) - 1),
                              COLORS[cat], thickness=-1)
                rows.append(f"{t},{oid},{xt:.2f},{yt:.2f},{w:.2f},{h:.2f},1,{cat},0,0")
            if ignored:
                rows.append(f"{t},-1,0,0,10,10,0,0,0,0")
            cv2.imwrite(str(root / "sequences" / name / f"{t:07d}.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
        (root / "annotations" / f"{name}.txt").write_text("\n".join(rows) + "\n")
    return root
