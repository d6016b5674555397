"""Milliseconds per `detect` call of the shipped miniowl (one 128 x 128 image, two cached text
queries, batch 1), measured in one process, interleaved round by round, so the ratios hold on a
busy machine: the network as trained, with each BatchNorm folded into its convolution, and
folded with channels-last weights (what `MiniOwlDetector` runs).

    python recipes/detector_latency.py                  # 2 threads, the CPU's default precision
    python recipes/detector_latency.py --threads 1 --fp32
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from openmoo.detect.miniowl import MiniOwlDetector, fold_batchnorm


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--calls", type=int, default=30, help="detect calls per variant and round")
    ap.add_argument("--fp32", action="store_true", help="no bf16 autocast even where the CPU has it")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    base = MiniOwlDetector.load()  # its .model is the network as trained
    bf16 = False if args.fp32 else base.bf16
    cfg, thr = base.config, base.threshold
    folded = fold_batchnorm(base.model).to(memory_format=torch.contiguous_format)
    variants = {
        "as trained": MiniOwlDetector(base.model, cfg, thr, bf16=bf16, fold=False),
        "BatchNorm folded": MiniOwlDetector(folded, cfg, thr, bf16=bf16, fold=False),
        "folded, channels-last (what MiniOwlDetector runs)": MiniOwlDetector(base.model, cfg, thr, bf16=bf16),
    }
    image = np.random.default_rng(0).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    queries = ["An image of a red soda can", "An image of a blue bowl"]
    for det in variants.values():
        det.detect(image, queries)  # warm-up; caches the text embeddings
    times = {k: [] for k in variants}
    for _ in range(args.rounds):
        for name, det in variants.items():
            t = time.perf_counter()
            for _ in range(args.calls):
                det.detect(image, queries)
            times[name].append((time.perf_counter() - t) / args.calls * 1e3)
    ref = float(np.median(times["as trained"]))
    print(f"miniowl detect, 128x128, 2 queries, batch 1, {args.threads} threads, {'bf16 autocast' if bf16 else 'fp32'}, "
          f"{args.rounds} rounds x {args.calls} calls\n")
    print("| variant | median ms | min ms | speed-up (median) |\n|---|---|---|---|")
    for name, v in times.items():
        med = float(np.median(v))
        print(f"| {name} | {med:.2f} | {min(v):.2f} | {ref / med:.2f}x |")


if __name__ == "__main__":
    main()
