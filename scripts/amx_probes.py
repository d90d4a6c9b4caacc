"""Micro-probes behind docs/speed.md's "Batching two frames" paragraph (issue 23): where an AMX CPU's time could
still be cut without training.

    python scripts/amx_probes.py batch [--weights mttjdt-synth-w16-fast-v1]   # 1 frame vs 2 frames a call
    python scripts/amx_probes.py ops                                          # stem and FPN upsampling alone

``batch``: the packaged model through ``TorchBackend`` (its engine choice: bf16 on AMX), a 960x540 frame at the
model's input scale; the backbone (``extract``) and the head on one frame and on a batch of two, median and best of
12 calls, ``--rounds`` rounds. ``ops``: the fast model's stem (7x7/2 conv 3 -> 16 channels + ReLU + 3x3/2 max-pool, input
1248x704) in bf16 autocast and in fp32, and the FPN's top-down nearest upsampling + add at its three levels (48
channels) three exact ways. 2 threads. Timings move by 15-30% on a shared machine: run it on an idle one.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def timed(fn, n: int = 12, warm: int = 2) -> tuple[float, float]:
    """(median, best) ms of ``n`` calls after ``warm`` untimed ones."""
    for _ in range(warm):
        fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts)), float(min(ts))


def probe_batch(weights: str, rounds: int) -> None:
    import torch

    from mttjdt.infer.stream import TorchBackend
    from mttjdt.model import load_checkpoint
    from mttjdt.model.zoo import resolve_weights

    model, model_cfg, _ = load_checkpoint(resolve_weights(weights))
    be = TorchBackend(model, model_cfg, threads=2)
    print(be.choice.line())
    img = (np.random.default_rng(0).random((540, 960, 3)) * 255).astype(np.uint8)
    x, _ = be.prepare(img)
    x2 = torch.cat([x, x]).contiguous(memory_format=torch.channels_last)  # (2, 3, H, W)
    f1, f2 = be.extract(x), be.extract(x2)

    def head(f):
        with torch.inference_mode(), be._ctx():
            return {k: v.float().numpy() for k, v in be.model.head(f, f).items() if v is not None}

    for r in range(rounds):
        e1, e2 = timed(lambda: be.extract(x)), timed(lambda: be.extract(x2))
        h1, h2 = timed(lambda: head(f1)), timed(lambda: head(f2))
        print(f"round {r}: backbone 1 frame {e1[0]:.1f} ms (best {e1[1]:.1f}), 2 frames {e2[0]:.1f} (best {e2[1]:.1f})"
              f" = {e2[1] / 2:.1f} a frame; head 1 pair {h1[0]:.1f} (best {h1[1]:.1f}), 2 pairs {h2[0]:.1f} "
              f"(best {h2[1]:.1f}) = {h2[1] / 2:.1f} a pair", flush=True)


def probe_ops() -> None:
    import torch
    import torch.nn.functional as F
    from torch import nn

    torch.set_num_threads(2)
    cl = torch.channels_last
    x = torch.randn(1, 3, 704, 1248).contiguous(memory_format=cl)
    conv = nn.Conv2d(3, 16, 7, 2, 3).eval().to(memory_format=cl)
    pool = nn.MaxPool2d(3, 2, 1)
    with torch.inference_mode():
        def stem_bf16():
            with torch.autocast("cpu", dtype=torch.bfloat16):
                return pool(F.relu(conv(x)))

        def stem_fp32():
            return pool(F.relu(conv(x))).to(torch.bfloat16)  # what the bf16 layers after it would read

        for r in range(2):
            a, b = timed(stem_bf16, 30), timed(stem_fp32, 30)
            print(f"round {r}: stem bf16 {a[0]:.2f} ms (best {a[1]:.2f}), fp32 {b[0]:.2f} (best {b[1]:.2f})")
        for dt in (torch.bfloat16, torch.float32):
            p5, p4, p3 = (torch.randn(1, 48, h, w).to(dt).contiguous(memory_format=cl)
                          for h, w in ((22, 39), (44, 78), (88, 156)))

            def interp():
                t = p4 + F.interpolate(p5, size=p4.shape[-2:], mode="nearest")
                return p3 + F.interpolate(t, size=p3.shape[-2:], mode="nearest")

            def up2(t):  # (B, C, H, W) -> (B, C, 2H, 2W) through an expanded view
                b, c, h, w = t.shape
                return t[:, :, :, None, :, None].expand(b, c, h, 2, w, 2).reshape(b, c, 2 * h, 2 * w)

            def expand():
                return p3 + up2(p4 + up2(p5))

            def add_into(big, small):  # big + up2(small), added in place through a 2x2 view of the NHWC buffer
                out = big.clone(memory_format=cl)
                b, c, h, w = small.shape
                out.permute(0, 2, 3, 1).view(b, h, 2, w, 2, c).add_(small.permute(0, 2, 3, 1)[:, :, None, :, None, :])
                return out

            def view_add():
                return add_into(p3, add_into(p4, p5))

            ref = interp()
            assert torch.equal(ref, expand()) and torch.equal(ref, view_add())
            t = [timed(f, 30) for f in (interp, expand, view_add)]
            print(f"{dt}: FPN upsample + add: interpolate {t[0][0]:.3f} ms, expanded view {t[1][0]:.3f}, "
                  f"in-place view add {t[2][0]:.3f} (all three equal)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("probe", choices=("batch", "ops"))
    ap.add_argument("--weights", default="mttjdt-synth-w16-fast-v1")
    ap.add_argument("--rounds", type=int, default=4, help="batch: rounds of the four timings")
    a = ap.parse_args()
    probe_batch(a.weights, a.rounds) if a.probe == "batch" else probe_ops()


if __name__ == "__main__":
    main()
