"""Benchmark: detector frames/s through the model server, batch 8 vs one at a time, per backend.

For each backend (the tiny random-weight models of scripts/make_tiny_detectors.py, or --models
DIR holding ``mask2former/`` and ``owlv2/``), each round runs in rotating order (a)
one-at-a-time: one caller sending single ``detect`` frames and waiting for each (server
``detection.max_batch_size`` 1), and (b) for each batch size b in --batch-sizes: b concurrent
callers sending single frames to a server with ``max_batch_size`` b, so the server forms the
batches (as environments of several workers do). Frames are rgb u8 160x120 with a depth image;
the threshold is 0, so every query of the random models is a detection (post-processing runs).
Prints (and with --json writes) medians over the rounds, the ratio of medians to one-at-a-time
and the median of the per-round ratios.

    HF_HUB_OFFLINE=1 .venv/bin/python scripts/bench_detector.py --json results/bench_detector.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

from objnav_jax.config import load_config
from objnav_jax.models import GroundTruthCaptioner, ModelServer, load_target_descriptions
from objnav_jax.models.detectors import make_detector

BACKENDS = ("mask2former", "owlv2")


def _frames(n: int, h: int = 120, w: int = 160, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(rng.integers(0, 256, (h, w, 3), dtype=np.uint8), rng.uniform(0.5, 5.0, (h, w)).astype(np.float32))
            for _ in range(n)]


def _run(detector, frames: list, batch: int, callers: int, max_wait_ms: float) -> dict:
    """frames/s of ``len(frames)`` single-frame calls from ``callers`` threads."""
    todo = list(range(len(frames)))
    lock = threading.Lock()
    server = ModelServer(embedder=lambda: None, captioner=GroundTruthCaptioner(), vlm=None,
                         offline_targets=load_target_descriptions(), cache_dir=None, max_wait_ms=max_wait_ms,
                         timeout_s=3600.0, detector=detector, detect_batch_size=batch)

    def caller() -> None:
        while True:
            with lock:
                if not todo:
                    return
                i = todo.pop()
            server.detect([frames[i][0]], [frames[i][1]])

    with server:
        threads = [threading.Thread(target=caller) for _ in range(callers)]
        t0, c0 = time.perf_counter(), time.process_time()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        st = server.stats()["detect"]
    return {"fps": len(frames) / wall, "per_cpu_s": len(frames) / cpu, "mean_batch_size": st["mean_batch_size"]}


def _bench(detector, frames: list, sizes: list[int], rounds: int, max_wait_ms: float) -> dict:
    configs = {"one_at_a_time": (1, 1)} | {f"batch_{b}": (b, b) for b in sizes}
    _run(detector, frames[:8], 8, 8, max_wait_ms)  # warm-up
    runs: dict[str, list[dict]] = {name: [] for name in configs}
    names = list(configs)
    for r in range(rounds):
        for name in names[r % len(names):] + names[: r % len(names)]:  # rotate the order
            batch, callers = configs[name]
            runs[name].append(_run(detector, frames, batch, callers, max_wait_ms))
    base = statistics.median(x["fps"] for x in runs["one_at_a_time"])
    return {
        name: {
            "median_frames_per_s": statistics.median(x["fps"] for x in rs),
            "speedup_vs_one_at_a_time": statistics.median(x["fps"] for x in rs) / base,
            "speedup_median_of_rounds": statistics.median(x["fps"] / b["fps"] for x, b in zip(rs, runs["one_at_a_time"])),
            "median_frames_per_cpu_s": statistics.median(x["per_cpu_s"] for x in rs),
            "mean_batch_size": statistics.median(x["mean_batch_size"] for x in rs),
            "frames_per_s_runs": [round(x["fps"], 2) for x in rs],
        }
        for name, rs in runs.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="", help="folder with mask2former/ and owlv2/ (default: build the tiny ones)")
    parser.add_argument("--backends", default=",".join(BACKENDS))
    parser.add_argument("--batch-sizes", default="8")
    parser.add_argument("--frames", type=int, default=48, help="frames per measurement")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--max-wait-ms", type=float, default=20.0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch intra-op threads (0: torch's default)")
    parser.add_argument("--json", default="", help="write the results here")
    args = parser.parse_args()

    import torch

    if args.torch_threads:
        torch.set_num_threads(args.torch_threads)
    models = args.models
    if not models:
        sys.path.insert(0, str(REPO / "scripts"))
        from make_tiny_detectors import build_tiny_detectors

        models = str(Path(tempfile.mkdtemp(prefix="tiny_detectors_")))
        build_tiny_detectors(models)
    frames = _frames(args.frames)
    sizes = [int(b) for b in args.batch_sizes.split(",")]
    load_before = os.getloadavg()[0]
    results = {}
    for backend in args.backends.split(","):
        cfg = load_config(None, ["detection.mode=model", f"detection.backend={backend}",
                                 f"detection.model={Path(models) / backend}", "detection.threshold=0",
                                 f"detection.device={args.device}"])
        results[backend] = _bench(make_detector(cfg.detection), frames, sizes, args.rounds, args.max_wait_ms)
    report = {
        "benchmark": "bench_detector",
        "models": "tiny random-weight models (scripts/make_tiny_detectors.py)" if not args.models else args.models,
        "device": args.device,
        "cpu": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        # 1-minute load average before and after: other processes on the machine skew absolute figures
        "load_average": [round(load_before, 2), round(os.getloadavg()[0], 2)],
        "torch_threads": torch.get_num_threads(),
        "frames_per_measurement": args.frames,
        "frame_size": [120, 160],
        "rounds": args.rounds,
        "max_wait_ms": args.max_wait_ms,
        "results": results,
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
